"""Parallel-split shadow maps (PSSM) for directional lights (numpy only).

`pssm_splits`: the practical split scheme (a lambda blend of logarithmic and
uniform splits) over the visible depth range; `cascade_light_spaces`: one
orthographic fit (`ortho.fit_slice`: tight or bounding sphere) per slice, in a fixed or
view-aligned light space, with blend bands (`blend_bands`, `blend_weight`: where the
next cascade blends in; dithered with `dither_threshold` or linear); `cascade_of`: which cascade
serves a receiver (its view-axis depth against the splits; twin of the GLSL
`map_of` with CASCADES). LiSPSM inside each cascade is `lispsm.lispsm_cascade_light_spaces`.
"""

from __future__ import annotations

import numpy as np

from shadowcheck.errors import InputError
from shadowcheck.model.scene import Light, View
from shadowcheck.shadowmaps.body import turn_invariant_depth_range, visible_depth_range
from shadowcheck.shadowmaps.frames import LightSpace
from shadowcheck.shadowmaps.ortho import fit_slice, rotated_directional_view


def pssm_splits(near: float, far: float, count: int, split_lambda: float) -> np.ndarray:
    """Parallel-split distances C_0..C_m (m = count), float64 (m + 1,):
    C_i = lambda * n * (f / n)^(i / m) + (1 - lambda) * (n + (f - n) * i / m).
    C_0 = near and C_m = far exactly."""
    if not (0 < near < far) or count < 1 or not 0.0 <= split_lambda <= 1.0:
        raise InputError(f"pssm splits need 0 < near < far, count >= 1, lambda in [0, 1] (got {near}, {far}, {count}, {split_lambda})")
    i = np.arange(count + 1, dtype=np.float64) / count
    c = split_lambda * near * (far / near) ** i + (1.0 - split_lambda) * (near + (far - near) * i)
    c[0], c[-1] = near, far
    return c


def cascade_light_spaces(
    light: Light, view: View, bounds: tuple[np.ndarray, np.ndarray], count: int, split_lambda: float,
    *, snap_resolution: int | None = None, fit: str = "tight", rotation: str = "fixed", blend: float = 0.0,
    depth_range: tuple[float, float] | None = None,
) -> tuple[list[LightSpace], np.ndarray]:
    """One orthographic map per PSSM split of the visible depth range (or of
    `depth_range`: SDSM passes the G-buffer's), each fitted to its slice of the view
    volume as `fit` says (`ortho.fit_slice`: 'tight', the slice's body clipped to the
    scene bounds; 'sphere', its bounding sphere; z over the whole scene, so every
    caster), in the light space `rotation` names. blend: the fraction of each cascade's
    depth range, before its far split, where the next cascade blends in
    (`blend_bands`); the next cascade's fit then reaches back over that band. Returns
    the light spaces and the split distances (view-axis depths, (count + 1,))."""
    if light.kind != "directional":
        raise InputError(f"light {light.index} ({light.name}): cascades need a directional light, got {light.kind}")
    d = np.asarray(light.direction, np.float64)
    d = d / np.linalg.norm(d)
    v = rotated_directional_view(d, bounds, view, rotation)
    if depth_range is None and fit == "sphere":
        depth_range = turn_invariant_depth_range(view, bounds)
    rng = depth_range or visible_depth_range(view, bounds) or (view.near, view.far)
    splits = pssm_splits(rng[0], rng[1], count, split_lambda)
    starts = splits[:-1].copy()
    starts[1:] -= blend_bands(splits, blend)[:-1]  # cascade i also serves the band before its near split
    spaces = []
    for a, b in zip(starts, splits[1:]):
        proj, near, far = fit_slice(v, view, bounds, a, b, fit, snap_resolution=snap_resolution)
        spaces.append(LightSpace("orthographic", v, proj, near, far, np.linalg.inv(v)[:3, 3], d))
    return spaces, splits


def blend_bands(splits: np.ndarray, blend: float) -> np.ndarray:
    """Width (view-axis depth) of the blend band before each inner split, (count,) with
    the last one 0: blend * (splits[i + 1] - splits[i]) for cascade i < count - 1."""
    widths = float(blend) * np.diff(np.asarray(splits, np.float64))
    widths[-1] = 0.0
    return widths


#: `blend_mode` values: how a receiver in a blend band mixes its two cascades.
BLEND_MODES = ("dither", "linear")

#: The 4 x 4 ordered-dither (Bayer) matrix, row = GL pixel y % 4, column = x % 4 (twin of
#: resolve_fs.glsl `BAYER4`).
BAYER4 = np.array([[0, 8, 2, 10], [12, 4, 14, 6], [3, 11, 1, 9], [15, 7, 13, 5]], np.float64)


def dither_threshold(gl_x: np.ndarray, gl_y: np.ndarray) -> np.ndarray:
    """Per GL pixel (x right, y up from the bottom row) the dither threshold in (0, 1)."""
    return (BAYER4[np.asarray(gl_y) % 4, np.asarray(gl_x) % 4] + 0.5) / 16.0


def blend_weight(splits: np.ndarray, blend: float, depths: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(cascade index (...,) int64, weight of the next cascade (...,) in [0, 1)) of
    view-axis depths: 0 outside the bands, rising linearly from 0 at a band's start to
    1 at its split."""
    depths = np.asarray(depths, np.float64)
    k = cascade_of(splits, depths)
    widths = blend_bands(splits, blend)
    end = np.asarray(splits, np.float64)[k + 1]
    w = widths[k]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(w > 0, (depths - (end - w)) / np.where(w > 0, w, 1.0), 0.0)
    return k, np.clip(t, 0.0, 1.0)


def cascade_of(splits: np.ndarray, depths: np.ndarray) -> np.ndarray:
    """Cascade index of view-axis depths (twin of the GLSL `map_of` with CASCADES):
    the number of inner splits <= depth, (...,) int64."""
    inner = np.asarray(splits, np.float64)[1:-1]
    return np.sum(np.asarray(depths, np.float64)[..., None] >= inner, axis=-1).astype(np.int64)
