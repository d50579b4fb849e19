"""Every metric a record can carry, in one table: name, unit, direction, meaning.

A name is a key of the record's "metrics" object (`shadow_metrics` for the shadow
kind, `ao_metrics` for the ao kind) or a dotted path into the record
(`alignment.mismatch_fraction`, `timing.raster_s`, `truth.mean_stderr`). The
regression gate accepts exactly these names in thresholds; the sweep summary
tables, the report and docs/metrics.md take their labels, units and meanings
from here. Tests pin the table to the keys of a real run of each kind and
docs/metrics.md to `markdown_table()` (rewrite it with
`python -m shadowcheck.metrics.names docs/metrics.md`).
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from pathlib import Path

from shadowcheck.metrics.ssim import SSIM_WINDOW, ssim_undefined

LOWER = "lower is better"
HIGHER = "higher is better"
NEITHER = "neither"
DIRECTIONS = (LOWER, HIGHER, NEITHER)
KINDS = ("shadow", "ao", "soft", "path", "volumes")  # soft: metrics.soft (area lights); path: compare --path (pipeline.path)
# volumes: the shadow runs of --method shadow-volume (their record's "cost", raster/techniques/volumes.py)

SHADOW, AO, BOTH = ("shadow",), ("ao",), ("shadow", "ao")


@dataclass(frozen=True)
class Metric:
    """One metric of a record.

    name: key of record["metrics"], or a dotted path into the record.
    kinds: the run kinds whose records carry it ("shadow", "ao").
    unit: what the value is measured in (as shown beside values).
    direction: LOWER, HIGHER or NEITHER (counts of pixels that only say how many
        were looked at, parameters, signed biases whose best value is 0).
    description: one line.
    label: short name for table headers and chart axes.
    over_evaluated: measured over the evaluated pixels. With none evaluated it has no
        value (None; a count stays 0), and a check threshold on it fails.
    """

    name: str
    kinds: tuple[str, ...]
    unit: str
    direction: str
    description: str
    label: str = ""
    over_evaluated: bool = False

    @property
    def in_metrics(self) -> bool:
        """Whether it is a key of record["metrics"] (not a dotted path into the record)."""
        return "." not in self.name

    @property
    def short(self) -> str:
        return self.label or self.name


_PX = "pixels"
_M = "screen pixels per texel"
_AO = "AO (0..1)"
_AO_SIGNED = "AO (0..1), raster - truth"
_AO_SE = "AO (0..1), Monte-Carlo standard error"

METRICS: tuple[Metric, ...] = (
    # ---- shadow kind: metrics.shadow.shadow_metrics
    Metric("evaluated_pixels", BOTH, _PX, NEITHER,
           "pixels compared: shadow, truth lit or shadowed and the same shape on both sides; ao, covered on both "
           "sides by the same shape with finite AO", "evaluated pixels"),
    Metric("misclassified_fraction", SHADOW, "fraction of evaluated pixels", LOWER,
           "(false shadow + false light) / evaluated pixels", "misclassified", over_evaluated=True),
    Metric("false_lit", SHADOW, _PX, LOWER, "false light: truth shadowed, raster lit", "false lit",
           over_evaluated=True),
    Metric("false_shadow", SHADOW, _PX, LOWER, "false shadow: truth lit, raster shadowed", "false shadow",
           over_evaluated=True),
    Metric("acne", SHADOW, _PX, LOWER,
           "false shadow where the receiving surface shadowed itself (shadow acne)", "acne", over_evaluated=True),
    Metric("peter_panning", SHADOW, _PX, LOWER,
           "false light where the true occluder is within the bias plus a texel (peter-panning)", "peter-panning",
           over_evaluated=True),
    Metric("aliasing", SHADOW, _PX, LOWER,
           "the other wrong pixels: sampling error at shadow boundaries", "aliasing", over_evaluated=True),
    Metric("ssim", BOTH, "1 = identical", HIGHER,
           "SSIM of raster against truth (shadow: visibility images; ao: AO images), data range 1; no value on a film "
           f"smaller than its {SSIM_WINDOW}-pixel window", "SSIM", over_evaluated=True),
    Metric("visibility_mae", SHADOW, "visibility (0..1)", LOWER,
           "mean |raster visibility - truth visibility| over evaluated pixels (fractional with PCF)", "vis MAE",
           over_evaluated=True),
    Metric("aliasing_factor_max", SHADOW, _M, LOWER,
           "largest perspective aliasing factor m over evaluated pixels (m > 1: undersampled)", "m max",
           over_evaluated=True),
    Metric("aliasing_factor_mean", SHADOW, _M, LOWER, "mean perspective aliasing factor m over evaluated pixels",
           "m mean", over_evaluated=True),
    Metric("aliasing_factor_p95", SHADOW, _M, LOWER,
           "95th percentile of the perspective aliasing factor m over evaluated pixels", "m p95", over_evaluated=True),
    Metric("truth_lit_pixels", SHADOW, _PX, NEITHER, "evaluated pixels the truth calls lit", "truth lit",
           over_evaluated=True),
    Metric("truth_shadowed_pixels", SHADOW, _PX, NEITHER, "evaluated pixels the truth calls shadowed",
           "truth shadowed", over_evaluated=True),
    Metric("excluded_shape_mismatch", SHADOW, _PX, LOWER,
           "truth lit or shadowed pixels left out because the raster sees another shape there", "excluded"),
    # ---- shadow kind: metrics.map_use (issue 19)
    Metric("texel_utilisation", SHADOW, "fraction of texels", HIGHER,
           "mean over the maps (cascades, cube faces) of the fraction of a map's texels that some evaluated "
           "receiver pixel looks up (nearest compare texel); per map in shadow_maps.texel_utilisation",
           "texel use"),
    Metric("texel_utilisation_max", SHADOW, "fraction of texels", HIGHER,
           "the best-used map's texel utilisation", "texel use max"),
    Metric("seam_pixels", SHADOW, _PX, NEITHER,
           "evaluated pixels in the seam bands before each inner cascade split (the blend bands, or 10 % of each "
           "cascade's depth range without blending); 0 without cascades", "seam px"),
    Metric("seam_misclassified_fraction", SHADOW, "fraction of seam pixels", LOWER,
           "misclassified fraction over the seam pixels (null when there are none)", "seam misclassified"),
    # ---- ao kind: metrics.ao.ao_metrics
    Metric("rmse", AO, _AO, LOWER, "RMSE of raster AO against truth AO over evaluated pixels", "RMSE",
           over_evaluated=True),
    Metric("mean_bias", AO, _AO_SIGNED, NEITHER,
           "mean raster - truth (best at 0; + raster lighter, misses occlusion; - darker, halos)", "mean bias",
           over_evaluated=True),
    Metric("mae", AO, _AO, LOWER, "mean |raster - truth| over evaluated pixels", "MAE", over_evaluated=True),
    Metric("rmse_edges", AO, _AO, LOWER, "RMSE on edge pixels (near depth discontinuities)", "RMSE edges",
           over_evaluated=True),
    Metric("rmse_interior", AO, _AO, LOWER, "RMSE on interior pixels (away from depth discontinuities)",
           "RMSE interior", over_evaluated=True),
    Metric("mean_bias_edges", AO, _AO_SIGNED, NEITHER, "mean raster - truth on edge pixels (best at 0)",
           "bias edges", over_evaluated=True),
    Metric("mean_bias_interior", AO, _AO_SIGNED, NEITHER, "mean raster - truth on interior pixels (best at 0)",
           "bias interior", over_evaluated=True),
    Metric("edge_pixels", AO, _PX, NEITHER, "evaluated pixels within halo_pixels of a depth discontinuity",
           "edge px", over_evaluated=True),
    Metric("interior_pixels", AO, _PX, NEITHER, "evaluated pixels that are not edge pixels", "interior px",
           over_evaluated=True),
    Metric("truth_mean", AO, _AO, NEITHER, "mean truth AO over evaluated pixels", "truth mean",
           over_evaluated=True),
    Metric("raster_mean", AO, _AO, NEITHER, "mean raster AO over evaluated pixels", "raster mean",
           over_evaluated=True),
    Metric("halo_pixels", AO, "pixels (edge band half-width)", NEITHER,
           "parameter: half-width of the edge band around depth discontinuities", "halo"),
    Metric("depth_jump_rel", AO, "relative depth jump", NEITHER,
           "parameter: a 4-neighbour depth step above this fraction of the nearer depth is a discontinuity",
           "depth jump"),
    Metric("truth_mean_stderr", AO, _AO_SE, LOWER, "mean standard error of the truth AO over evaluated pixels",
           "truth stderr", over_evaluated=True),
    Metric("truth_noise_rmse", AO, _AO_SE, LOWER,
           "the RMSE that the truth's Monte-Carlo noise alone would explain (noise floor of rmse)", "noise floor",
           over_evaluated=True),
    # ---- dotted paths into the record (both kinds)
    Metric("alignment.mismatched_pixels", BOTH, _PX, LOWER,
           "pixels where truth and raster see different shape ids (background is id -1)", "id mismatch"),
    Metric("alignment.mismatch_fraction", BOTH, "fraction of all pixels", LOWER,
           "alignment.mismatched_pixels / all pixels (design invariant 2: at most 0.001)", "id mismatch"),
    Metric("alignment.depth_rel_error_max", BOTH, "relative depth", LOWER,
           "largest |raster depth - truth depth| / truth depth where the shape ids agree", "depth err max"),
    Metric("alignment.depth_rel_error_p99", BOTH, "relative depth", LOWER,
           "99th percentile of the relative depth error where the shape ids agree", "depth err p99"),
    Metric("timing.raster_s", BOTH, "seconds", LOWER,
           "raster time of the run, every pass including the G-buffer (GL timer or wall clock after glFinish): the "
           "median of timing.frames frames after one untimed warm-up frame (pipeline/frames.py)", "raster time"),
    Metric("timing.raster_s_min", BOTH, "seconds", LOWER, "fastest of the timed raster frames", "raster min"),
    Metric("timing.raster_s_max", BOTH, "seconds", LOWER, "slowest of the timed raster frames", "raster max"),
    Metric("timing.frames", BOTH, "frames", NEITHER,
           "raster frames timed (the timing_frames option, default 5; raster_passes / _min / _max per pass)", "frames"),
    Metric("timing.truth_s", BOTH, "seconds", NEITHER,
           "seconds spent computing truth in this run (0 when read from the reference store)", "truth time"),
    Metric("timing.ssao_s", AO, "seconds", LOWER, "raster time of the SSAO passes (and blur), without the G-buffer",
           "SSAO time"),
    Metric("truth.mean_stderr", AO, _AO_SE, LOWER, "mean standard error of the AO truth over covered pixels",
           "truth stderr"),
    Metric("truth.max_stderr", AO, _AO_SE, LOWER, "largest standard error of the AO truth over covered pixels",
           "truth stderr max"),
    Metric("truth.rms_stderr", AO, _AO_SE, LOWER,
           "root mean square standard error of the AO truth over covered pixels (what the default sample count "
           "is chosen for: truth.target_stderr)", "truth rms stderr"),
    # noise floors (docs/metrics.md "Noise floors"): the metric of a second truth estimate against the first
    Metric("truth.noise_floor.ssim", AO, "1 = identical", HIGHER,
           "noise floor of ssim: SSIM of two independent truth estimates (a technique's ssim above it is noise)",
           "SSIM floor"),
    Metric("truth.noise_floor.rmse", AO, _AO, LOWER,
           "noise floor of rmse: RMSE between two truth estimates (about sqrt(2) x the truth's RMS stderr)",
           "RMSE floor"),
    Metric("truth.noise_floor.mae", AO, _AO, LOWER, "noise floor of mae", "MAE floor"),
    Metric("truth.noise_floor.mean_bias", AO, "AO (0..1), second truth - first", NEITHER,
           "noise floor of mean_bias (second truth - first)", "bias floor"),
    Metric("truth.noise_floor.rmse_edges", AO, _AO, LOWER, "noise floor of rmse_edges", "RMSE edges floor"),
    Metric("truth.noise_floor.rmse_interior", AO, _AO, LOWER, "noise floor of rmse_interior", "RMSE int. floor"),
    # ---- volumes kind: a shadow-volume run's own cost (record "cost", raster/techniques/volumes.py)
    Metric("cost.silhouette_edges", ("volumes",), "edges", NEITHER,
           "edges extruded into side faces: silhouette edges of closed meshes, open and folded edges of the others",
           "silhouette edges"),
    Metric("cost.extruded_triangles", ("volumes",), "triangles", LOWER,
           "side triangles drawn (two per edge for a light at a point, one for a directional light)", "extruded tris"),
    Metric("cost.cap_triangles", ("volumes",), "triangles", LOWER, "near and far cap triangles drawn", "cap tris"),
    Metric("cost.fill_fragments", ("volumes",), "fragments", LOWER,
           "fragments the counting pass drew (every volume face, front and back: the fill rate volumes cost)", "fill"),
    Metric("cost.counted_fragments", ("volumes",), "fragments", NEITHER,
           "fragments that changed a pixel's count (behind its receiver: the z-fail stencil updates)", "counted"),
    Metric("cost.negative_count_pixels", ("volumes",), _PX, LOWER,
           "evaluated pixels whose z-fail count is below 0: cracks in the rasterized volumes (0 when watertight)",
           "negative counts"),
    Metric("timing.raster_passes.silhouette", ("volumes",), "seconds", LOWER,
           "silhouette edges and volume faces from the edge adjacency, and their upload (CPU, wall clock)",
           "silhouette time"),
    Metric("timing.raster_passes.volumes", ("volumes",), "seconds", LOWER,
           "the counting pass over every volume face (GL timer or wall clock after glFinish)", "volume pass time"),
    # ---- soft kind: metrics.soft.soft_metrics (area lights, soft techniques). Every name is prefixed soft_ so a
    # record can carry them beside the hard metrics; *_floor: the same metric of a second truth estimate (another
    # seed) against the first, i.e. what Monte-Carlo noise alone scores (docs/metrics.md "Soft shadows").
    Metric("soft_evaluated_pixels", ("soft",), "pixels", NEITHER,
           "pixels compared: truth lit, umbra or penumbra, the same shape on both sides, finite truth and raster",
           "soft evaluated"),
    Metric("soft_rmse", ("soft",), "visibility (0..1)", LOWER,
           "RMSE of raster visibility against truth visibility over evaluated pixels", "vis RMSE"),
    Metric("soft_mae", ("soft",), "visibility (0..1)", LOWER, "mean |raster - truth| visibility over evaluated pixels",
           "vis MAE"),
    Metric("soft_mean_bias", ("soft",), "visibility (0..1), raster - truth", NEITHER,
           "mean raster - truth visibility (best at 0; + raster lighter, leaks; - darker)", "vis bias"),
    Metric("soft_ssim", ("soft",), "1 = identical", HIGHER,
           "SSIM of the visibility images, data range 1 (non-evaluated pixels equal on both sides)", "vis SSIM"),
    Metric("soft_rmse_umbra", ("soft",), "visibility (0..1)", LOWER, "visibility RMSE on truth umbra pixels",
           "RMSE umbra"),
    Metric("soft_rmse_penumbra", ("soft",), "visibility (0..1)", LOWER, "visibility RMSE on truth penumbra pixels",
           "RMSE penumbra"),
    Metric("soft_rmse_lit", ("soft",), "visibility (0..1)", LOWER, "visibility RMSE on truth lit pixels", "RMSE lit"),
    Metric("soft_umbra_pixels", ("soft",), "pixels", NEITHER, "evaluated pixels the truth calls umbra (none visible)",
           "umbra px"),
    Metric("soft_penumbra_pixels", ("soft",), "pixels", NEITHER, "evaluated pixels the truth calls penumbra",
           "penumbra px"),
    Metric("soft_lit_pixels", ("soft",), "pixels", NEITHER, "evaluated pixels the truth calls lit (all visible)",
           "lit px"),
    Metric("soft_light_leak_rate", ("soft",), "fraction of truth umbra pixels", LOWER,
           "truth umbra pixels with raster visibility > 0.25 (LEAK_VISIBILITY) / truth umbra pixels", "leak rate"),
    Metric("soft_light_leak_pixels", ("soft",), "pixels", LOWER,
           "truth umbra pixels with raster visibility > 0.25 (light leaks)", "leak px"),
    Metric("soft_over_darkening_rate", ("soft",), "fraction of truth lit pixels", LOWER,
           "truth lit pixels with raster visibility < 0.75 (OVER_DARK_VISIBILITY) / truth lit pixels",
           "over-dark rate"),
    Metric("soft_over_darkening_pixels", ("soft",), "pixels", LOWER,
           "truth lit pixels with raster visibility < 0.75 (over-darkened)", "over-dark px"),
    Metric("soft_penumbra_width_error", ("soft",), "relative width, raster / truth - 1", NEITHER,
           "median over measured penumbra bands of the raster's 10-90 % width / the truth's - 1 (best at 0)",
           "penumbra width err"),
    Metric("soft_penumbra_width_abs_error", ("soft",), "relative width, |raster / truth - 1|", LOWER,
           "median over measured penumbra bands of |raster 10-90 % width / truth's - 1|", "penumbra width |err|"),
    Metric("soft_penumbra_bands", ("soft",), "bands", NEITHER,
           "truth penumbra bands (8-connected) wide enough to enter the width error", "penumbra bands"),
    Metric("soft_truth_mean_stderr", ("soft",), "visibility (0..1), Monte-Carlo standard error", LOWER,
           "mean standard error of the truth visibility over evaluated pixels", "truth stderr"),
    Metric("soft_truth_noise_rmse", ("soft",), "visibility (0..1), Monte-Carlo standard error", LOWER,
           "sqrt(mean truth stderr^2): the part of soft_rmse that truth noise alone explains", "truth noise"),
    Metric("soft_rmse_debiased", ("soft",), "visibility (0..1)", LOWER,
           "sqrt(max(0, soft_rmse^2 - soft_truth_noise_rmse^2)): RMSE against the exact visibility", "RMSE debiased"),
    Metric("soft_floor_pixels", ("soft",), "pixels", NEITHER,
           "evaluated pixels where the second truth estimate is finite (0: no noise floor computed)", "floor px"),
    Metric("soft_rmse_floor", ("soft",), "visibility (0..1)", LOWER,
           "noise floor of soft_rmse: RMSE between two truth estimates (about sqrt(2) x the truth's noise)",
           "RMSE floor"),
    Metric("soft_mae_floor", ("soft",), "visibility (0..1)", LOWER, "noise floor of soft_mae", "MAE floor"),
    Metric("soft_mean_bias_floor", ("soft",), "visibility (0..1), raster - truth", NEITHER,
           "noise floor of soft_mean_bias (second truth - first)", "bias floor"),
    Metric("soft_ssim_floor", ("soft",), "1 = identical", HIGHER,
           "noise floor of soft_ssim: SSIM of two truth estimates", "SSIM floor"),
    Metric("soft_rmse_umbra_floor", ("soft",), "visibility (0..1)", LOWER, "noise floor of soft_rmse_umbra",
           "RMSE umbra floor"),
    Metric("soft_rmse_penumbra_floor", ("soft",), "visibility (0..1)", LOWER, "noise floor of soft_rmse_penumbra",
           "RMSE penumbra floor"),
    Metric("soft_rmse_lit_floor", ("soft",), "visibility (0..1)", LOWER, "noise floor of soft_rmse_lit",
           "RMSE lit floor"),
    Metric("soft_light_leak_rate_floor", ("soft",), "fraction of truth umbra pixels", LOWER,
           "noise floor of soft_light_leak_rate", "leak floor"),
    Metric("soft_over_darkening_rate_floor", ("soft",), "fraction of truth lit pixels", LOWER,
           "noise floor of soft_over_darkening_rate", "over-dark floor"),
    Metric("soft_penumbra_width_error_floor", ("soft",), "relative width, raster / truth - 1", NEITHER,
           "noise floor of soft_penumbra_width_error", "width err floor"),
    Metric("soft_penumbra_width_abs_error_floor", ("soft",), "relative width, |raster / truth - 1|", LOWER,
           "noise floor of soft_penumbra_width_abs_error", "width |err| floor"),
    # ---- path kind: pipeline.path.run_path (compare --path), metrics.flicker (issue 19)
    Metric("flicker_toggle_rate", ("path",), "toggles per point per frame", LOWER,
           "lit <-> shadowed changes of the technique at fixed world points (the reference frame's visible surface "
           "points) per pair of consecutive frames in which the point is visible; the truth's value is 0",
           "toggle rate"),
    Metric("flicker_mean_abs_delta", ("path",), "visibility (0..1) per frame", LOWER,
           "mean |V(frame) - V(frame - 1)| of the technique at the fixed points over the same pairs "
           "(a filtered method's shimmer)", "mean |dV|"),
    Metric("flicker_temporal_std", ("path",), "visibility (0..1)", LOWER,
           "per-point standard deviation of the visibility over the frames that see the point, mean over points "
           "seen at least twice", "temporal std"),
    Metric("flicker_points", ("path",), "points", NEITHER,
           "fixed world points: reference-frame pixels the truth calls lit or shadowed", "points"),
    Metric("flicker_pairs", ("path",), "point-frame pairs", NEITHER,
           "pairs of consecutive frames in which a point is visible and evaluated (the toggle rate's denominator)",
           "pairs"),
    Metric("flicker_hidden_fraction", ("path",), "fraction of point-frames", NEITHER,
           "point-frames skipped because the frame does not see the point (occluded, off the film)", "hidden"),
    Metric("frame_misclassified_fraction_mean", ("path",), "fraction of evaluated pixels", LOWER,
           "mean over the frames of each frame's misclassified_fraction (stability bought with blur shows here)",
           "misclassified mean"),
    Metric("frame_misclassified_fraction_max", ("path",), "fraction of evaluated pixels", LOWER,
           "worst frame's misclassified_fraction", "misclassified max"),
    Metric("frame_visibility_mae_mean", ("path",), "visibility (0..1)", LOWER,
           "mean over the frames of each frame's visibility_mae", "visibility MAE mean"),
    Metric("frame_texel_utilisation_mean", ("path",), "fraction of texels", HIGHER,
           "mean over the frames of each frame's texel_utilisation", "texel use mean"),
)

BY_NAME: dict[str, Metric] = {m.name: m for m in METRICS}


def metric(name: str) -> Metric:
    """The table row of `name` (KeyError when there is none)."""
    return BY_NAME[name]


def names(kind: str, *, dotted: bool = True) -> tuple[str, ...]:
    """The metric names of a kind's records in table order (dotted=False: only keys of record["metrics"])."""
    if kind not in KINDS:
        raise ValueError(f"unknown run kind {kind!r} (known: {', '.join(KINDS)})")
    return tuple(m.name for m in METRICS if kind in m.kinds and (dotted or m.in_metrics))


def unit(name: str, default: str = "") -> str:
    m = BY_NAME.get(name)
    return m.unit if m else default


def label(name: str) -> str:
    m = BY_NAME.get(name)
    return m.short if m else name


def value(record: dict, name: str):
    """The value of metric `name` in a record (None when absent): record["metrics"][name],
    or the dotted path into the record."""
    if "." not in name:
        return (record.get("metrics") or {}).get(name)
    v = record
    for part in name.split("."):
        if not isinstance(v, dict) or part not in v:
            return None
        v = v[part]
    return v


def _present(record: dict, name: str) -> bool:
    """Whether the record has the key of metric `name` at all (its value may be None)."""
    v = record
    for part in (("metrics", name) if "." not in name else name.split(".")):
        if not isinstance(v, dict) or part not in v:
            return False
        v = v[part]
    return True


def unevaluated(record: dict) -> bool:
    """Whether a record compared no pixel at all (metrics.evaluated_pixels == 0). Its
    metrics measured over evaluated pixels have no value; it is never on a Pareto front
    nor "best"; a check threshold on such a metric fails (`no_value_reason`)."""
    n = (record.get("metrics") or {}).get("evaluated_pixels")
    return isinstance(n, (int, float)) and not isinstance(n, bool) and n == 0


def no_value_reason(record: dict, name: str) -> str | None:
    """Why metric `name` of a record has no score, in a few words, or None when it has one:
    "not in the result", "no evaluated pixels" (for every metric measured over them, a
    count of 0 included: nothing was compared), SSIM's window not fitting the film, or
    "no value" (e.g. an RMSE over an empty edge set)."""
    m = BY_NAME.get(name)
    if m is not None and m.over_evaluated and unevaluated(record):
        return "no evaluated pixels"
    if not _present(record, name):
        return "not in the result"
    v = value(record, name)
    if v is not None and not (isinstance(v, float) and math.isnan(v)):
        return None
    width, height = record.get("width"), record.get("height")
    if name == "ssim" and isinstance(width, int) and isinstance(height, int) and ssim_undefined(width, height):
        return "undefined: " + ssim_undefined(width, height)
    return "no value"


# ---------------------------------------------------------------- docs/metrics.md

DOC_BEGIN = "<!-- metric table: generated by shadowcheck.metrics.names.markdown_table(); do not edit by hand -->"
DOC_END = "<!-- end of metric table -->"


def markdown_table() -> str:
    """The table as Markdown (the generated part of docs/metrics.md)."""

    def esc(s: str) -> str:
        return s.replace("|", "\\|")

    lines = ["| metric | kinds | unit | direction | no pixel evaluated | meaning |",
             "| --- | --- | --- | --- | --- | --- |"]
    for m in METRICS:
        over = ("0, fails" if m.unit == _PX else "null, fails") if m.over_evaluated else ""
        lines.append(f"| `{m.name}` | {', '.join(m.kinds)} | {esc(m.unit)} | {m.direction} | {over} "
                     f"| {esc(m.description)} |")
    return "\n".join(lines) + "\n"


def render_doc(text: str) -> str:
    """`text` (docs/metrics.md) with the part between DOC_BEGIN and DOC_END replaced by `markdown_table()`."""
    start, end = text.find(DOC_BEGIN), text.find(DOC_END)
    if start < 0 or end < start:
        raise ValueError(f"no {DOC_BEGIN!r} ... {DOC_END!r} section")
    return text[:start + len(DOC_BEGIN)] + "\n" + markdown_table() + text[end:]


def main(argv: list[str]) -> int:
    """python -m shadowcheck.metrics.names DOC.md: rewrite the generated table in DOC.md."""
    if len(argv) != 1:
        print("usage: python -m shadowcheck.metrics.names docs/metrics.md", file=sys.stderr)
        return 2
    path = Path(argv[0])
    text = path.read_text()
    new = render_doc(text)
    if new != text:
        path.write_text(new)
        print(f"updated {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
