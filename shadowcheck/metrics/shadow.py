"""Shadow-map error against the truth: classification, taxonomy, SSIM.

Every pixel the truth calls LIT or SHADOWED and on which both renderers see the
same shape is *evaluated* (design invariant 3). A wrong pixel is a false shadow
(truth lit, raster shadowed) or a false light (truth shadowed, raster lit), and
each wrong pixel is exactly one of acne, peter-panning or aliasing:

- acne: a false shadow whose shadow-map sample belongs to the receiving shape
  itself and lies within the receiver's own depth extent over the texel;
- peter-panning: a false light whose true occluder is within the effective bias
  plus a texel footprint of the receiver (light leaking through a contact);
- aliasing: every other wrong pixel (sampling at shadow boundaries).
"""

from __future__ import annotations

import numpy as np

from shadowcheck.lights import light_kind
from shadowcheck.model.buffers import LIT, SHADOWED, GBuffer, LightTruth, ShadowRaster
from shadowcheck.metrics import tolerances as tol
from shadowcheck.metrics.ssim import ssim

NAN = float("nan")  # a metric with no value (no pixel it is measured over)

# Per-pixel class image codes (also used by the report's legend).
CLASS_NOT_EVALUATED, CLASS_CORRECT, CLASS_ACNE, CLASS_PETER_PAN, CLASS_ALIAS_SHADOW, CLASS_ALIAS_LIGHT = range(6)
CLASS_NAMES = {
    CLASS_NOT_EVALUATED: "not evaluated",
    CLASS_CORRECT: "correct",
    CLASS_ACNE: "shadow acne (false shadow)",
    CLASS_PETER_PAN: "peter-panning (false light)",
    CLASS_ALIAS_SHADOW: "aliasing, false shadow",
    CLASS_ALIAS_LIGHT: "aliasing, false light",
}


def light_vectors(positions: np.ndarray, light) -> np.ndarray:
    """Unit vectors from each position towards the light, (..., 3) float64 (its light
    kind's `to_light`; a position on the light gets a zero vector)."""
    return light_kind(light).to_light(light, positions.astype(np.float64), floor=1e-300)[0]


def evaluation_mask(truth_gb: GBuffer, truth_light: LightTruth, raster: ShadowRaster) -> np.ndarray:
    """Pixels where shadow-map error is measured: truth lit or shadowed, same shape
    on both sides, and a raster visibility exists."""
    truth_has_light = (truth_light.state == LIT) | (truth_light.state == SHADOWED)
    same_shape = truth_gb.shape_id == raster.gbuffer.shape_id
    return truth_has_light & same_shape & np.isfinite(raster.visibility)


def classify(truth_gb: GBuffer, truth_light: LightTruth, raster: ShadowRaster, light, *,
             threshold: float = tol.LIT_THRESHOLD) -> np.ndarray:
    """(H, W) uint8 class image (CLASS_* codes); a pixel is lit in the raster when its
    visibility >= threshold (`score --threshold`)."""
    mask = evaluation_mask(truth_gb, truth_light, raster)
    truth_lit = truth_light.state == LIT
    raster_lit = np.nan_to_num(raster.visibility, nan=0.0) >= threshold
    false_shadow = mask & truth_lit & ~raster_lit
    false_light = mask & ~truth_lit & raster_lit

    # Receiver's own depth extent over a texel: texel width * tan(angle to light), in depth units.
    n = truth_gb.normal.astype(np.float64)
    cos_t = np.clip(np.abs(np.sum(n * light_vectors(truth_gb.position, light), axis=-1)), 0.0, 1.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        tan_t = np.minimum(np.sqrt(np.maximum(1.0 - cos_t**2, 0.0)) / cos_t, tol.MAX_SLOPE)
    extent = (
        np.abs(raster.depth_per_world) * raster.texel_world * tan_t * tol.ACNE_TEXELS
        + np.abs(raster.bias)
        + tol.DEPTH_SLACK * np.abs(raster.receiver_depth)
    )
    gap = raster.receiver_depth.astype(np.float64) - raster.occluder_depth
    acne = false_shadow & (raster.occluder_shape == truth_gb.shape_id) & (gap <= extent)

    reach = raster.bias_world.astype(np.float64) + tol.PETER_PAN_TEXELS * raster.texel_world
    peter = false_light & (truth_light.occluder_distance <= reach)

    classes = np.full(mask.shape, CLASS_NOT_EVALUATED, np.uint8)
    classes[mask] = CLASS_CORRECT
    classes[false_shadow] = CLASS_ALIAS_SHADOW
    classes[false_light] = CLASS_ALIAS_LIGHT
    classes[acne] = CLASS_ACNE
    classes[peter] = CLASS_PETER_PAN
    return classes


def aliasing_factor(raster: ShadowRaster) -> np.ndarray:
    """Perspective aliasing factor m per pixel (Lloyd et al. 2006), nan where undefined.

    J = d(texel)/d(pixel) by central differences of the continuous texel
    coordinates (one-sided at borders and where a neighbour lies on another shape
    or map); m = largest singular value of J^-1 = 1 / smallest singular value of J:
    screen pixels covered by one texel along its longest direction.
    """
    t = raster.texel.astype(np.float64)
    key = raster.gbuffer.shape_id.astype(np.int64) * 64 + raster.map_index.astype(np.int64)
    valid = np.all(np.isfinite(t), axis=-1) & (raster.map_index >= 0)

    def derivative(axis: int) -> np.ndarray:
        fwd = np.full(t.shape, np.nan)
        bwd = np.full(t.shape, np.nan)
        sl_a = [slice(None)] * 2
        sl_b = [slice(None)] * 2
        sl_a[axis], sl_b[axis] = slice(1, None), slice(None, -1)
        ok = valid[tuple(sl_a)] & valid[tuple(sl_b)] & (key[tuple(sl_a)] == key[tuple(sl_b)])
        diff = np.where(ok[..., None], t[tuple(sl_a)] - t[tuple(sl_b)], np.nan)
        fwd[tuple(sl_b)] = diff
        bwd[tuple(sl_a)] = diff
        return np.where(np.isfinite(fwd) & np.isfinite(bwd), 0.5 * (fwd + bwd), np.where(np.isfinite(fwd), fwd, bwd))

    dx, dy = derivative(1), derivative(0)  # (H, W, 2): d(u, v)/d(column), d(u, v)/d(row)
    a, b, c, d = dx[..., 0], dy[..., 0], dx[..., 1], dy[..., 1]
    # Smallest singular value of [[a, b], [c, d]] in closed form.
    s1 = a * a + b * b + c * c + d * d
    det = np.abs(a * d - b * c)
    disc = np.sqrt(np.maximum(s1 * s1 - 4.0 * det * det, 0.0))
    sigma_min = np.sqrt(np.maximum(0.5 * (s1 - disc), 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        m = 1.0 / sigma_min
    m[~valid | ~np.isfinite(m)] = np.nan
    return m


def visibility_images(truth_light: LightTruth, raster: ShadowRaster, mask: np.ndarray):
    """Float visibility images for SSIM: truth 1/0, raster fraction, on evaluated
    pixels; elsewhere both take the truth's value so only evaluated pixels differ."""
    truth_vis = (truth_light.state == LIT).astype(np.float64)
    raster_vis = np.where(mask, np.nan_to_num(raster.visibility, nan=0.0), truth_vis)
    return truth_vis, raster_vis


def shadow_metrics(truth_gb: GBuffer, truth_light: LightTruth, raster: ShadowRaster, light, *,
                   threshold: float = tol.LIT_THRESHOLD) -> tuple[dict, dict]:
    """The metric values of design.md, and the per-pixel images behind them (threshold:
    the visibility from which a raster pixel counts as lit).

    Returns (metrics, images) where images holds 'classes' (uint8 CLASS_*),
    'aliasing_factor' (float, nan where undefined) and 'mask' (evaluated pixels).
    With no evaluated pixel every metric measured over them is nan (the counts are 0):
    nothing was compared, so nothing may read as a perfect score.
    """
    mask = evaluation_mask(truth_gb, truth_light, raster)
    classes = classify(truth_gb, truth_light, raster, light, threshold=threshold)
    evaluated = int(mask.sum())
    counts = {code: int((classes == code).sum()) for code in CLASS_NAMES}
    false_shadow = counts[CLASS_ACNE] + counts[CLASS_ALIAS_SHADOW]
    false_lit = counts[CLASS_PETER_PAN] + counts[CLASS_ALIAS_LIGHT]
    m = aliasing_factor(raster)
    m_eval = m[mask & np.isfinite(m)]
    truth_vis, raster_vis = visibility_images(truth_light, raster, mask)
    truth_state = truth_light.state
    metrics = {
        "evaluated_pixels": evaluated,
        "misclassified_fraction": (false_shadow + false_lit) / evaluated if evaluated else NAN,
        "false_lit": false_lit,
        "false_shadow": false_shadow,
        "acne": counts[CLASS_ACNE],
        "peter_panning": counts[CLASS_PETER_PAN],
        "aliasing": counts[CLASS_ALIAS_SHADOW] + counts[CLASS_ALIAS_LIGHT],
        "ssim": ssim(truth_vis, raster_vis, data_range=1.0) if evaluated else NAN,
        "visibility_mae": float(np.abs(raster_vis - truth_vis)[mask].mean()) if evaluated else NAN,
        "aliasing_factor_max": float(m_eval.max()) if m_eval.size else NAN,
        "aliasing_factor_mean": float(m_eval.mean()) if m_eval.size else NAN,
        "aliasing_factor_p95": float(np.percentile(m_eval, 95)) if m_eval.size else NAN,
        "truth_lit_pixels": int((mask & (truth_state == LIT)).sum()),
        "truth_shadowed_pixels": int((mask & (truth_state == SHADOWED)).sum()),
        "excluded_shape_mismatch": int(
            (((truth_state == LIT) | (truth_state == SHADOWED)) & (truth_gb.shape_id != raster.gbuffer.shape_id)).sum()
        ),
    }
    return metrics, {"classes": classes, "aliasing_factor": m, "mask": mask}
