"""How a run used its shadow maps (numpy only): texel utilisation per map, and the error
in the seams between cascades.

- `texel_utilisation`: for each map (cascade, cube face), the fraction of its texels that
  some receiver pixel the raster evaluated looks up (the texel of its nearest compare,
  `ShadowRaster.texel` in its map `ShadowRaster.map_index`; a filter's wider footprint is
  not counted). "The map is underused" becomes a number: a uniform directional map on a
  long view spends most texels on ground nobody sees at that density.
- `seam_metrics`: the misclassified fraction of the evaluated pixels in the bands before
  each inner cascade split: the blend bands (`cascades.blend_bands`) when the run blends,
  else bands of `SEAM_BAND` of each cascade's depth range (so a run without blending is
  measured where a blended one would blend).
"""

from __future__ import annotations

import numpy as np

from shadowcheck.model.buffers import LIT, SHADOWED, GBuffer, LightTruth, ShadowRaster
from shadowcheck.model.scene import View
from shadowcheck.shadowmaps.cascades import blend_bands, cascade_of

#: The record metrics `map_use_metrics` adds beside `metrics.shadow.shadow_metrics`.
MAP_USE_METRICS = ("texel_utilisation", "texel_utilisation_max", "seam_pixels", "seam_misclassified_fraction")

#: Width of the seam bands of a run without cascade blending, as a fraction of each
#: cascade's depth range before its far split.
SEAM_BAND = 0.1


def texel_utilisation(raster: ShadowRaster, count: int, resolution: int) -> list[float]:
    """Per map, used texels / resolution^2 (see the module docstring)."""
    ev = (raster.state == LIT) | (raster.state == SHADOWED)
    ev &= raster.map_index >= 0
    texel = raster.texel[ev]
    ok = np.all(np.isfinite(texel), axis=1)
    k = raster.map_index[ev][ok].astype(np.int64)
    ij = np.clip(np.floor(texel[ok]).astype(np.int64), 0, resolution - 1)
    flat = (k * resolution + ij[:, 1]) * resolution + ij[:, 0]
    used = np.bincount(np.unique(flat) // (resolution * resolution), minlength=count)[:count]
    return [float(u) / float(resolution * resolution) for u in used]


def seam_mask(view: View, maps, positions: np.ndarray) -> np.ndarray:
    """(H, W) bool: pixels whose view-axis depth lies in a seam band (module docstring);
    all False for maps that are not cascades (or one cascade)."""
    h, w = positions.shape[:2]
    if maps.select != "cascade" or len(maps.spaces) < 2:
        return np.zeros((h, w), bool)
    p = positions.reshape(-1, 3).astype(np.float64)
    finite = np.all(np.isfinite(p), axis=1)
    depth = np.full(len(p), np.nan)
    depth[finite] = (p[finite] - view.eye) @ view.forward
    band = maps.blend if maps.blend > 0 else SEAM_BAND
    widths = blend_bands(maps.splits, band)
    k = cascade_of(maps.splits, np.nan_to_num(depth, nan=-np.inf))
    end = np.asarray(maps.splits, np.float64)[k + 1]
    inside = finite & (widths[k] > 0) & (depth >= end - widths[k]) & (depth < end)
    return inside.reshape(h, w)


def seam_metrics(view: View, maps, truth_gb: GBuffer, truth_light: LightTruth, raster: ShadowRaster,
                 evaluated: np.ndarray) -> dict:
    """seam_pixels (evaluated pixels in the seam bands) and seam_misclassified_fraction
    (wrong / seam_pixels; None when there are none: no cascades, or no pixel there)."""
    seam = seam_mask(view, maps, truth_gb.position) & evaluated
    n = int(seam.sum())
    truth_lit = truth_light.state[seam] == LIT
    raster_lit = raster.visibility[seam] >= 0.5
    wrong = int(np.sum(truth_lit != raster_lit))
    return {"seam_pixels": n, "seam_misclassified_fraction": wrong / n if n else None}


def map_use_metrics(view: View, maps, truth_gb: GBuffer, truth_light: LightTruth, raster: ShadowRaster,
                    evaluated: np.ndarray, resolution: int) -> tuple[dict, list[float]]:
    """The record's map-use metrics (texel_utilisation: used texels over all maps' texels;
    texel_utilisation_max: the best-used map's fraction; the seam metrics) and the
    per-map utilisation list (empty, and the two values None, when no pixel looked up a
    map: nothing evaluated, or a technique that draws no map)."""
    # no pixel looked a map up (none evaluated, or a technique without maps): no value, not 0
    per_map = texel_utilisation(raster, len(maps.spaces), resolution) if np.any(raster.map_index >= 0) else []
    metrics = {
        "texel_utilisation": float(np.mean(per_map)) if per_map else None,
        "texel_utilisation_max": float(np.max(per_map)) if per_map else None,
        **seam_metrics(view, maps, truth_gb, truth_light, raster, evaluated),
    }
    return metrics, per_map
