"""Sample distribution shadow maps (Lauritzen, Salvi, Lefohn 2011), numpy only.

PSSM splits the view's depth range as the scene's bounds allow it; SDSM splits the
range the receivers actually occupy: a min/max reduction of the G-buffer's view-axis
depths (`receiver_depth_range`). With `sdsm_tight_xy` every cascade is then fitted to
the light-space x/y bounds of the receivers that fall into its slice (the paper's
"tight" partition bounds) instead of the slice's frustum. `lispsm-sdsm` puts LiSPSM
inside the SDSM cascades.

The renderer hands the receivers' positions to the method (`methods.map_set(...,
receivers=)`): the view's own raster G-buffer, so the maps of a frame are the same
whatever receivers a technique then shades.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from shadowcheck.model.scene import Light, View
from shadowcheck.shadowmaps.cascades import blend_bands, cascade_light_spaces
from shadowcheck.shadowmaps.lispsm import lispsm_cascade_light_spaces
from shadowcheck.shadowmaps.ortho import fit_ortho

#: The reduced range is widened by this fraction of its far end when it is (nearly) empty
#: (a view that sees one flat wall head-on): splits need far > near.
MIN_RANGE_REL = 1e-3


def receiver_depths(view: View, positions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(points (N, 3) float64, their view-axis depths (N,)) of the covered pixels of a
    G-buffer's (H, W, 3) positions (nan on background)."""
    p = np.asarray(positions, np.float64).reshape(-1, 3)
    p = p[np.all(np.isfinite(p), axis=1)]
    return p, (p - view.eye) @ view.forward


def receiver_depth_range(view: View, positions: np.ndarray) -> tuple[float, float] | None:
    """The min/max reduction of the receivers' view-axis depths, inside the clip planes;
    None when the G-buffer covers nothing."""
    _, z = receiver_depths(view, positions)
    if len(z) == 0:
        return None
    lo, hi = max(float(z.min()), view.near), min(float(z.max()), view.far)
    if hi <= lo * (1.0 + MIN_RANGE_REL):
        hi = min(lo * (1.0 + MIN_RANGE_REL) + MIN_RANGE_REL, max(view.far, lo * (1.0 + 2 * MIN_RANGE_REL)))
    return lo, hi


def tighten_to_receivers(spaces, splits, view: View, bounds, points: np.ndarray, depths: np.ndarray, blend: float,
                         snap_resolution: int | None):
    """Each orthographic cascade refitted (`ortho.fit_ortho`) to the receivers in its
    slice (its blend band included); a slice with no receiver keeps its frustum fit."""
    starts = np.asarray(splits[:-1], np.float64).copy()
    starts[1:] -= blend_bands(splits, blend)[:-1]
    out = []
    last = len(spaces) - 1
    for k, space in enumerate(spaces):
        inside = (depths >= starts[k] if k else depths >= -np.inf) & (depths <= splits[k + 1] if k < last else True)
        if not inside.any():
            out.append(space)
            continue
        proj, near, far = fit_ortho(space.view, points[inside], bounds, snap_resolution=snap_resolution)
        out.append(replace(space, proj=proj, near=near, far=far))
    return out


def sdsm_light_spaces(light: Light, view: View, bounds, config, positions: np.ndarray, *, warp: bool = False,
                      snap_resolution: int | None = None):
    """(light spaces, splits) of SDSM: `config.cascades` PSSM splits (`split_lambda`) of
    the receivers' depth range, each slice fitted as pssm fits it (`cascade_fit`,
    `light_rotation`, blend bands) or, with warp, LiSPSM's; with `sdsm_tight_xy` (not
    with warp) every cascade refitted to its receivers' x/y."""
    rng = receiver_depth_range(view, positions)
    if warp:
        return lispsm_cascade_light_spaces(light, view, bounds, config.cascades, config.split_lambda, n=config.lispsm_n,
                                           blend=config.blend_width, depth_range=rng)
    spaces, splits = cascade_light_spaces(light, view, bounds, config.cascades, config.split_lambda,
                                          snap_resolution=snap_resolution, fit=config.cascade_fit,
                                          rotation=config.light_rotation, blend=config.blend_width, depth_range=rng)
    if config.sdsm_tight_xy and rng is not None:
        points, depths = receiver_depths(view, positions)
        spaces = tighten_to_receivers(spaces, splits, view, bounds, points, depths, config.blend_width, snap_resolution)
    return spaces, splits
