"""Directional lights: an orthographic map fitted to what the view sees (numpy only).

- `directional_view`: the light's view matrix, from outside the scene bounds;
- `fit_ortho`: an orthographic light frustum around a set of points (the view
  body), intersected with the scene bounds in light x/y, with a z range covering
  the whole scene (so every caster that can shadow a visible receiver is inside);
- `snap_to_texels`: optional alignment of the x/y range to a quantized texel grid
  (no shimmering when the camera moves; `--snap-texels`);
- `slice_sphere`, `fit_sphere`: the bounding-sphere fit (Valient 2008): a map whose
  size depends only on the slice's depths and field of view, so that with snapping
  and a fixed light rotation (`rotated_directional_view`) its texels stay put;
- `fit_slice`: the fit `cascade_fit` names ('tight' or 'sphere') for one slice;
- `directional_light_space`: that fit applied to the whole view.
Cascades (`cascades.py`) apply the same fit to each slice.
"""

from __future__ import annotations

import numpy as np

from shadowcheck.errors import InputError
from shadowcheck.model.camera import look_at, orthographic
from shadowcheck.model.scene import Light, View
from shadowcheck.shadowmaps.body import turn_invariant_depth_range, view_body, view_frustum_corners, visible_depth_range
from shadowcheck.shadowmaps.frames import LightSpace, box_corners, grow_range, light_look_at, transform_points


def directional_view(direction, bounds: tuple[np.ndarray, np.ndarray], up=None) -> np.ndarray:
    """Light view matrix of a directional light: looking along `direction` from
    outside the scene bounds (the origin only sets where eye z = 0). up: the light
    space's +y (`light_rotation` 'view': the view direction; None: `stable_up`, a
    rotation that does not follow the camera)."""
    lo, hi = (np.asarray(b, np.float64) for b in bounds)
    d = np.asarray(direction, np.float64)
    d = d / np.linalg.norm(d)
    centre = 0.5 * (lo + hi)
    radius = 0.5 * float(np.linalg.norm(hi - lo))
    origin = centre - d * (radius + 1.0)
    if up is not None and np.linalg.norm(np.cross(d, up)) > 1e-6 * np.linalg.norm(up):
        return look_at(origin, origin + d, up)
    return light_look_at(origin, d)


#: `light_rotation` values: how the light space turns about the light direction.
LIGHT_ROTATIONS = ("fixed", "view")


def rotated_directional_view(direction, bounds, view: View, rotation: str) -> np.ndarray:
    """`directional_view` with the roll `rotation` names: 'fixed' (`stable_up`: the same
    light space whatever the camera does, so snapped texel grids stay put) or 'view'
    (+y along the view direction projected on the map plane: the usual tighter fit,
    which turns with the camera)."""
    if rotation not in LIGHT_ROTATIONS:
        raise InputError(f"light_rotation {rotation}: choose from {', '.join(LIGHT_ROTATIONS)}")
    return directional_view(direction, bounds, view.forward if rotation == "view" else None)


#: Texel sizes of snapped maps are quantized to powers of 2^(1/SNAP_STEPS_PER_OCTAVE).
SNAP_STEPS_PER_OCTAVE = 8


def snap_to_texels(lo: float, hi: float, resolution: int) -> tuple[float, float]:
    """Grow [lo, hi] (a light-space x or y range) to `resolution` texels of a quantized
    size (the next power of 2^(1/8) >= (hi - lo) / (resolution - 1): at most 9 % larger)
    whose edges sit on integer multiples of that size. The texel grid then stays put
    while the fitted range moves or changes size a little (no shadow-edge
    shimmering); it still covers [lo, hi]."""
    raw = (hi - lo) / (resolution - 1)
    texel = 2.0 ** (np.ceil(np.log2(raw) * SNAP_STEPS_PER_OCTAVE) / SNAP_STEPS_PER_OCTAVE)
    start = np.floor(lo / texel) * texel
    return float(start), float(start + texel * resolution)


def fit_ortho(
    light_view: np.ndarray, points: np.ndarray, bounds: tuple[np.ndarray, np.ndarray], *, snap_resolution: int | None = None
) -> tuple[np.ndarray, float, float]:
    """Orthographic clip matrix for `light_view` around `points` (e.g. a view frustum),
    intersected with the scene bounds in light x/y; the z range covers the whole
    scene bounds so that every caster between the light and a receiver is inside.
    Returns (proj, near, far). Falls back to the bounds alone when the two x/y
    ranges do not overlap. snap_resolution: align x/y to that many texels
    (`snap_to_texels`)."""
    pts = transform_points(light_view, points)[:, :3]
    box = transform_points(light_view, box_corners(*bounds))[:, :3]
    lo_b, hi_b = box.min(axis=0), box.max(axis=0)
    lo = np.maximum(pts.min(axis=0), lo_b)
    hi = np.minimum(pts.max(axis=0), hi_b)
    if np.any(hi[:2] <= lo[:2]):
        lo, hi = lo_b, hi_b
    x0, x1 = grow_range(lo[0], hi[0])
    y0, y1 = grow_range(lo[1], hi[1])
    if snap_resolution:
        x0, x1 = snap_to_texels(x0, x1, snap_resolution)
        y0, y1 = snap_to_texels(y0, y1, snap_resolution)
    near, far = grow_range(-hi_b[2], -lo_b[2])  # eye looks along -z
    return orthographic(x0, x1, y0, y1, near, far), near, far


def slice_sphere(view: View, near: float, far: float) -> tuple[np.ndarray, float]:
    """The smallest sphere around the view volume between eye depths near..far, (centre
    (3,), radius): its centre lies on the view axis where the near and far corners are
    equally far (clamped into the slice), so it depends on the slice's depths and the
    field of view only, never on where the camera looks (Valient 2008)."""
    corners = view_frustum_corners(view, near, far)
    depth = (corners - view.eye) @ view.forward
    lateral = corners - view.eye - depth[:, None] * view.forward
    ln = float(np.max(np.sum(lateral[:4] ** 2, axis=1)))  # squared half-diagonal at the near depth
    lf = float(np.max(np.sum(lateral[4:] ** 2, axis=1)))
    a, b = float(near), float(far)
    z = (b * b + lf - a * a - ln) / (2.0 * (b - a)) if b > a else a
    z = min(max(z, a), b)
    centre = view.eye + z * view.forward
    # the radius from the corners themselves (an off-centre principal point: the farthest one)
    return centre, float(np.max(np.linalg.norm(corners - centre, axis=1)))


def fit_sphere(
    light_view: np.ndarray, centre: np.ndarray, radius: float, bounds: tuple[np.ndarray, np.ndarray], *,
    snap_resolution: int | None = None,
) -> tuple[np.ndarray, float, float]:
    """Orthographic clip matrix whose x/y square is the sphere's (centre +- radius in
    light x/y; not clipped to the bounds, so its size never changes), z over the whole
    scene bounds (every caster). snap_resolution: whole texels of a quantized size
    (`snap_to_texels`): with a fixed light rotation the texel grid then stays put as
    the camera moves. Returns (proj, near, far)."""
    c = transform_points(light_view, np.asarray(centre, np.float64)[None])[0, :3]
    box = transform_points(light_view, box_corners(*bounds))[:, :3]
    lo_b, hi_b = box.min(axis=0), box.max(axis=0)
    x0, x1, y0, y1 = c[0] - radius, c[0] + radius, c[1] - radius, c[1] + radius
    if snap_resolution:
        x0, x1 = snap_to_texels(x0, x1, snap_resolution)
        y0, y1 = snap_to_texels(y0, y1, snap_resolution)
    near, far = grow_range(-hi_b[2], -lo_b[2])  # eye looks along -z
    return orthographic(x0, x1, y0, y1, near, far), near, far


#: `cascade_fit` values: how a directional map (or cascade) is fitted to its slice of the view.
CASCADE_FITS = ("tight", "sphere")


def fit_slice(light_view: np.ndarray, view: View, bounds, near: float, far: float, fit: str, *,
              snap_resolution: int | None = None) -> tuple[np.ndarray, float, float]:
    """The orthographic fit `fit` names for the view between eye depths near..far:
    'tight' (`view_body` then `fit_ortho`) or 'sphere' (`slice_sphere` then `fit_sphere`)."""
    if fit == "sphere":
        centre, radius = slice_sphere(view, near, far)
        return fit_sphere(light_view, centre, radius, bounds, snap_resolution=snap_resolution)
    if fit != "tight":
        raise InputError(f"cascade_fit {fit}: choose from {', '.join(CASCADE_FITS)}")
    pts = view_body(view, bounds, near, far)
    if len(pts) == 0:  # a slice that misses the bounds (cannot hold a visible receiver)
        pts = view_frustum_corners(view, near, far)
    return fit_ortho(light_view, pts, bounds, snap_resolution=snap_resolution)


def directional_light_space(
    light: Light, view: View, bounds: tuple[np.ndarray, np.ndarray], *, snap_resolution: int | None = None,
    fit: str = "tight", rotation: str = "fixed",
) -> LightSpace:
    """One orthographic map of a directional light fitted to the camera's view
    volume (clipped to the scene's depth range): `fit` 'tight' intersects it with the
    scene bounds (`view_body`, then `fit_ortho`), 'sphere' takes its bounding sphere
    (`fit_sphere`); z covers the whole scene, so every caster. rotation: the light
    space's roll (`rotated_directional_view`)."""
    if light.kind != "directional":
        raise InputError(f"light {light.index} ({light.name}): expected a directional light, got {light.kind}")
    d = np.asarray(light.direction, np.float64)
    d = d / np.linalg.norm(d)
    v = rotated_directional_view(d, bounds, view, rotation)
    rng = visible_depth_range(view, bounds)
    if fit == "sphere":  # a range that does not change as the camera turns
        rng = turn_invariant_depth_range(view, bounds)
    if rng is None and fit == "tight":
        proj, near, far = fit_ortho(v, box_corners(*bounds), bounds, snap_resolution=snap_resolution)
    else:
        proj, near, far = fit_slice(v, view, bounds, *(rng or (view.near, view.far)), fit,
                                    snap_resolution=snap_resolution)
    return LightSpace("orthographic", v, proj, near, far, np.linalg.inv(v)[:3, 3], d)
