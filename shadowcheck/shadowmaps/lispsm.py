"""Light-space perspective shadow maps (LiSPSM, Wimmer, Scherzer, Purgathofer 2004),
for directional and spot lights, alone or inside each PSSM cascade (numpy only).

`lispsm_light_space` (`lispsm_directional`, `lispsm_spot`; `LISPSM_BY_KIND` says
which light kinds have one), `lispsm_cascade_light_spaces`; the parameter
(`lispsm_n_opt`, `lispsm_k_opt`) and the warp (`lispsm_warp`). The construction is
described below.
"""

from __future__ import annotations

import numpy as np

from shadowcheck.errors import InputError
from shadowcheck.model.camera import look_at, orthographic
from shadowcheck.model.scene import Light, View
from shadowcheck.shadowmaps.body import clip_planes, view_body, view_frustum_corners, visible_depth_range
from shadowcheck.shadowmaps.cascades import blend_bands, pssm_splits
from shadowcheck.shadowmaps.frames import LightSpace, box_corners, grow_range, project, stable_up, transform_points
from shadowcheck.shadowmaps.spot import spot_light_space

# --- the construction -------------------------------------------------------------------------
#
# All in float64. A light is first brought into a *directional space* Q in which it
# travels along one fixed direction l: the scene frame itself for a directional light;
# the spot's own clip space (after its perspective divide) for a spot light, where the
# spot becomes a directional light along +z (its post-perspective space, Wimmer et al.
# sec. 6). In Q:
#
# 1. frame R: light eye frame looking along l whose +y axis is the view direction
#    projected onto the plane perpendicular to l (the shadow plane);
# 2. body B = view volume (clipped to the scene's depth range, or one cascade's slice)
#    intersected with the scene bounds (and the spot's frustum); extruded towards the
#    light: every body vertex also at the caster range's end nearest to the light (the
#    bounds' for a directional light, the spot's near plane for a spot) - the convex
#    hull of those points holds every caster that can shadow a receiver in B;
# 3. the warp W: a perspective projection along +y with its centre n in front of the
#    body's near face y_min, written in k = 1/n so that k = 0 is exactly the
#    orthographic (uniform) map:  t = y - y_min,  w = 1 + k t,  s = t (k + 1/d) / w,
#    x' = (x - x_c) / w,  z' = z / w   (d = the body's extent along y; s in [0, 1]);
# 4. an orthographic fit of the warped points to the unit cube (x' -> u, s -> v,
#    z' -> depth).
#
# The light stays a parallel light through W (its direction is parallel to W's near
# plane), so the map's depth is ordered along every light ray and polygon offset keeps
# its meaning. n_opt = (z_n + sqrt(z_n (z_n + d sin gamma))) / sin gamma (Wimmer et al.
# eq. 7 with z_f = z_n + d sin gamma), i.e. k = sin gamma / (z_n + sqrt(...)): k -> 0
# continuously as the view turns parallel to the light, where the warp is uniform.

#: |view direction projected onto the shadow plane| below which the projection is
#: taken as zero (view parallel to the light): the frame's up then comes from the
#: camera's own up vector.
PARALLEL_EPS = 1e-12


def lispsm_n_opt(z_n: float, d: float, sin_gamma: float) -> float:
    """Wimmer et al.'s optimal warp parameter n (inf when sin_gamma == 0)."""
    k = lispsm_k_opt(z_n, d, sin_gamma)
    return float("inf") if k == 0.0 else 1.0 / k


def lispsm_k_opt(z_n: float, d: float, sin_gamma: float) -> float:
    """1 / n_opt = sin(gamma) / (z_n + sqrt(z_n (z_n + d sin gamma))); 0 at sin(gamma) = 0.
    Finite and continuous for every sin_gamma >= 0."""
    sg = max(float(sin_gamma), 0.0)
    return sg / (z_n + np.sqrt(z_n * (z_n + max(d, 0.0) * sg)))


def lispsm_warp(y_min: float, d: float, x_c: float, k: float) -> np.ndarray:
    """The warp W of a LiSPSM map as a 4x4 projective matrix acting on light-frame
    points (x, y, z, 1): x_h = x - x_c, s_h = (y - y_min)(k + 1/d), z_h = z,
    w = 1 + k (y - y_min). k = 1/n (0: the identity up to the s scaling)."""
    d = max(float(d), 1e-300)
    c = k + 1.0 / d
    return np.array(
        [
            [1.0, 0.0, 0.0, -x_c],
            [0.0, c, 0.0, -c * y_min],
            [0.0, 0.0, 1.0, 0.0],
            [0.0, k, 0.0, 1.0 - k * y_min],
        ]
    )


def _projective_jacobian(m: np.ndarray, point: np.ndarray, direction: np.ndarray) -> np.ndarray:
    """d/dt of project(m, point + t direction) at t = 0, (3,)."""
    c = transform_points(m, point)
    dc = np.asarray(direction, np.float64) @ m[:, :3].T
    return (dc[:3] * c[3] - c[:3] * dc[3]) / c[3] ** 2


def _camera_up(view: View) -> np.ndarray:
    up = view.to_world[:3, 1].astype(np.float64)
    return up / np.linalg.norm(up)


def _lispsm_fit(
    pre: np.ndarray, l: np.ndarray, body_q: np.ndarray, top_q: np.ndarray, ref_q: np.ndarray, v_q: np.ndarray,
    fallback_up_q: np.ndarray, z_n: float, n_override: float | None,
) -> tuple[np.ndarray, np.ndarray, float, float, dict]:
    """Steps 1-4 in directional space Q. pre: scene -> Q (4x4); l: unit light direction
    in Q; body_q: body vertices in Q; top_q: (3,) a point on the caster range's end
    nearest to the light (a plane perpendicular to l); ref_q: the reference point (the
    view's near-plane centre) in Q; v_q: the view direction's image in Q at ref_q
    (unnormalised; its length is the local scale of Q, scene units -> Q units); z_n:
    the near distance of the view volume (scene units). n_override: n in scene units.
    Returns (R, F @ W, near, far, params): the clip matrix is F @ W @ R @ pre, R the
    rigid light frame in Q, F the orthographic fit; near/far are F's depth planes."""
    scale_q = float(np.linalg.norm(v_q))
    v_u = v_q / np.linalg.norm(v_q)
    perp = v_u - np.dot(v_u, l) * l
    sin_gamma = float(np.linalg.norm(perp))
    if sin_gamma > PARALLEL_EPS:
        up = perp / sin_gamma
    else:  # view parallel to the light: no warp, any up in the shadow plane; the camera's
        sin_gamma = 0.0
        up = fallback_up_q - np.dot(fallback_up_q, l) * l
        if np.linalg.norm(up) < PARALLEL_EPS:
            up = stable_up(l) - np.dot(stable_up(l), l) * l
        up /= np.linalg.norm(up)
    sin_gamma = min(sin_gamma, 1.0)
    r = look_at(ref_q, ref_q + l, up)  # rows: x, y = up, z = -l; origin at the reference point
    b = transform_points(r, body_q)[:, :3]
    z_top = float(transform_points(r, top_q)[2])
    y_min, y_max = float(b[:, 1].min()), float(b[:, 1].max())
    d = max(y_max - y_min, 1e-12 * max(1.0, abs(y_min)))
    z_n_q = z_n * scale_q
    k_opt = lispsm_k_opt(z_n_q, d, sin_gamma)
    k = k_opt if n_override is None else 1.0 / (n_override * scale_q)
    warp = lispsm_warp(y_min, d, 0.0, k)  # x_c = 0: the reference point's x (the view axis)
    prism = np.concatenate([b, np.column_stack([b[:, :2], np.full(len(b), max(z_top, float(b[:, 2].max())))])])
    wp = project(warp, prism)
    lo, hi = wp.min(axis=0), wp.max(axis=0)
    x0, x1 = grow_range(lo[0], hi[0])
    y0, y1 = grow_range(lo[1], hi[1])
    near, far = grow_range(-hi[2], -lo[2])
    fit_warp = orthographic(x0, x1, y0, y1, near, far) @ warp
    gamma = float(np.degrees(np.arcsin(sin_gamma)))
    params = {
        "n": (float("inf") if k == 0.0 else 1.0 / (k * scale_q)),
        "n_opt": (float("inf") if k_opt == 0.0 else 1.0 / (k_opt * scale_q)),
        "gamma_deg": gamma, "z_n": float(z_n), "d": float(d / scale_q),
    }
    return r, fit_warp, near, far, params


def lispsm_directional(
    light: Light, view: View, bounds: tuple[np.ndarray, np.ndarray], near: float | None = None, far: float | None = None,
    *, n: float | None = None,
) -> LightSpace:
    """LiSPSM map of a directional light for the view between eye depths near..far
    (default: the visible depth range; a cascade passes its slice). n: override of the
    warp parameter (scene units). The light view is the frame R (scene -> light eye,
    +y = projected view direction); proj = fit @ W (its w = 1 + k t)."""
    if light.kind != "directional":
        raise InputError(f"light {light.index} ({light.name}): expected a directional light, got {light.kind}")
    l = np.asarray(light.direction, np.float64)
    l = l / np.linalg.norm(l)
    rng = visible_depth_range(view, bounds) or (view.near, view.far)
    near = rng[0] if near is None else near
    far = rng[1] if far is None else far
    body = view_body(view, bounds, near, far)
    if len(body) == 0:
        body = view_frustum_corners(view, near, far)
    corners = box_corners(*bounds)
    top = corners[int(np.argmin(corners @ l))]  # the bounds corner nearest to the light
    ref = view.eye + near * view.forward
    r, fit_warp, zn, zf, params = _lispsm_fit(np.eye(4), l, body, top, ref, view.forward, _camera_up(view), near, n)
    return LightSpace("lispsm", r, fit_warp, zn, zf, ref, l, params=params)


def lispsm_spot(
    light: Light, view: View, bounds: tuple[np.ndarray, np.ndarray], near: float | None = None, far: float | None = None,
    *, n: float | None = None,
) -> LightSpace:
    """LiSPSM map of a spot light, in the spot's post-perspective space Q (its clip space
    after the divide, where the light travels along +z). The body is clipped to the
    spot's frustum as well; the view direction's image in Q is the projective map's
    derivative at the view's near-plane centre (or, when that point is not in front of
    the spot, at the body vertex nearest to the eye), and its length converts z_n and
    n from scene units to Q units there (a local linearisation: Q is not metric). The
    shadow pass keeps only casters in front of the spot (`clip_plane`)."""
    base = spot_light_space(light, bounds)
    pre = base.proj @ base.view
    rng = visible_depth_range(view, bounds) or (view.near, view.far)
    near = rng[0] if near is None else near
    far = rng[1] if far is None else far
    body = view_body(view, bounds, near, far, extra_planes=clip_planes(pre))
    if len(body) == 0:  # the spot does not reach the visible body: an empty map is fine
        return base
    ref = view.eye + near * view.forward
    w_ref = transform_points(pre, ref)[3]
    if not w_ref > base.near * 1e-3 or np.any(np.abs(project(pre, ref)[:2]) > 1.0):
        depth = (body - view.eye) @ view.forward
        ref = body[int(np.argmin(depth))]
    v_q = _projective_jacobian(pre, ref, view.forward)
    ref_q = project(pre, ref)
    body_q = project(pre, body)
    l = np.array([0.0, 0.0, 1.0])
    up_q = _projective_jacobian(pre, ref, _camera_up(view))
    r, fit_warp, _, _, params = _lispsm_fit(pre, l, body_q, np.array([0.0, 0.0, -1.0]), ref_q, v_q, up_q, near, n)
    proj = fit_warp @ r @ base.proj
    plane = base.view[2] * -1.0  # -z_eye >= 0: in front of the spot
    return LightSpace("lispsm", base.view, proj, base.near, base.far, base.origin, base.direction, base.cutoff_deg,
                      clip_plane=plane, params=params)


#: The LiSPSM map of each light kind that has one.
LISPSM_BY_KIND = {"directional": lispsm_directional, "spot": lispsm_spot}


def lispsm_light_space(light: Light, view: View, bounds: tuple[np.ndarray, np.ndarray], near: float | None = None,
                       far: float | None = None, *, n: float | None = None) -> LightSpace:
    """LiSPSM map of a directional or spot light (`LISPSM_BY_KIND`: `lispsm_directional`,
    `lispsm_spot`)."""
    fit = LISPSM_BY_KIND.get(light.kind)
    if fit is None:
        raise InputError(f"light {light.index} ({light.name}): LiSPSM needs a directional or spot light, got {light.kind}")
    return fit(light, view, bounds, near, far, n=n)


def lispsm_cascade_light_spaces(
    light: Light, view: View, bounds: tuple[np.ndarray, np.ndarray], count: int, split_lambda: float, *, n: float | None = None,
    blend: float = 0.0, depth_range: tuple[float, float] | None = None,
) -> tuple[list[LightSpace], np.ndarray]:
    """LiSPSM inside each PSSM split: one warped map per slice, each with its own z_n
    (the slice's near distance), body and n_opt. n: one override for every slice.
    blend: a slice also covers the blend band before its near split
    (`cascades.blend_bands`); depth_range: split this range (SDSM: the G-buffer's)."""
    if light.kind != "directional":
        raise InputError(f"light {light.index} ({light.name}): cascades need a directional light, got {light.kind}")
    rng = depth_range or visible_depth_range(view, bounds) or (view.near, view.far)
    splits = pssm_splits(rng[0], rng[1], count, split_lambda)
    starts = splits[:-1].copy()
    starts[1:] -= blend_bands(splits, blend)[:-1]
    return [lispsm_directional(light, view, bounds, a, b, n=n) for a, b in zip(starts, splits[1:])], splits
