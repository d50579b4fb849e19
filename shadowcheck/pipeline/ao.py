"""One AO comparison: scene -> AO truth (cached) + SSAO(config) -> metrics -> record.

`run_ao` is the one composition of the ao kind: the `ao` command, sweeps
(`sweep.run_kinds`) and the regression gate (`check.gate`) call it and write its
outputs with `pipeline.outputs.write_run`. It holds no rendering code itself.
The truth is looked up in the reference store under
`entry_key(scene_hash, view, None, ao=AOTruthConfig.as_dict())` and traced
(G-buffer + AO) only when missing or when the caller asks for a fresh one
(`pipeline.truth_cache.ao_truth`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from shadowcheck.errors import InputError
from shadowcheck.jsonio import finite
from shadowcheck.metrics.alignment import alignment
from shadowcheck.metrics.ao import ao_metrics
from shadowcheck.metrics.ssim import ssim_undefined
from shadowcheck.model.buffers import AOTruth, GBuffer, rms_stderr
from shadowcheck.model.options import AO_TRUTH_TARGET_STDERR, TIMING_FRAMES, AOTruthConfig, SSAOConfig
from shadowcheck.model.scene import Scene, View
from shadowcheck.pipeline.frames import timed_frames
from shadowcheck.pipeline.images import BACKGROUND_RGB, save_heatmap, save_png
from shadowcheck.pipeline.reference_store import ReferenceStore
from shadowcheck.pipeline.shadow import run_provenance, second_seed
from shadowcheck.pipeline.truth_cache import TruthInfo, ao_truth, join_warnings  # noqa: F401  (ao_truth: part of this API)

# The AO metrics that get a noise floor (`noise_floor`), and how it is measured.
NOISE_FLOOR_KEYS = ("ssim", "rmse", "mae", "mean_bias", "rmse_edges", "rmse_interior")
NOISE_FLOOR_RULE = "each metric of a second truth estimate (seed noise_floor_seed, the same samples) against the first"

# Diverging colour map of the signed difference image, fixed symmetric range (AO units).
DIFF_CMAP = "RdBu_r"
DIFF_RANGE = 0.5


@dataclass
class AORaster:
    """The raster side of one run: its G-buffer, the SSAO result and per-pass timings
    (frame_times: over several frames, `pipeline.frames`; timings then the medians)."""

    gbuffer: GBuffer
    ao: np.ndarray
    raw: np.ndarray
    taps: int
    timings: dict
    timer: str
    device: str
    frame_times: object = None


def ao_raster(scene: Scene, view: View, config: SSAOConfig, gl=None, *, timing_frames: int = TIMING_FRAMES) -> AORaster:
    """Raster G-buffer + SSAO of one view (creates a GL context unless given one), its
    passes timed over `timing_frames` frames after a warm-up (`pipeline.frames`)."""
    from shadowcheck.raster.context import gl_context  # moderngl: only where a raster is drawn
    from shadowcheck.raster.gbuffer import RasterScene  # moderngl
    from shadowcheck.raster.ssao import SSAORenderer  # moderngl

    if gl is None:
        with gl_context() as own:
            return ao_raster(scene, view, config, own, timing_frames=timing_frames)
    with RasterScene(gl, scene) as rs, SSAORenderer(gl) as ssao:
        def frame():
            gb = rs.gbuffer(view)
            res = ssao.render(gb, view, config)
            timings = {"gbuffer": rs.timings.get("gbuffer", 0.0), **res.timings}
            return AORaster(gbuffer=gb, ao=res.ao, raw=res.raw, taps=res.taps, timings=timings, timer=res.timer,
                            device=res.device)

        return timed_frames(frame, timing_frames)


def noise_floor(truth_gb: GBuffer, truth: AOTruth, truth_b: AOTruth, raster_gb: GBuffer, scored: np.ndarray) -> dict:
    """The noise floor of each AO metric of NOISE_FLOOR_KEYS: the metric of a second,
    independent truth estimate (`truth_b`: another seed, the same sample count) against
    the first, on the pixels the technique is scored on (where `raster_gb` sees the truth's
    surface and the technique's AO image `scored` has a value). A technique's score cannot
    be told apart from the truth's own noise within its floor (docs/metrics.md, "Noise
    floors"). The `ao` command's SSAO and `score --ao`'s engine image both use it."""
    second = np.where(np.isfinite(scored), truth_b.ao, np.nan)
    floor, _ = ao_metrics(truth.ao, second, truth_gb, raster_gb=raster_gb)
    return {k: floor[k] for k in NOISE_FLOOR_KEYS}


def result_record(scene: Scene, sensor: int, view: View, ssao: SSAOConfig, truth_cfg: AOTruthConfig,
                  truth_gb: GBuffer, truth: AOTruth, raster: AORaster, info: TruthInfo,
                  truth_b: AOTruth | None = None) -> tuple[dict, dict]:
    """The `ao --json` object of design.md (and the per-pixel metric images). Values with
    no score are None, as in the JSON files (nan only inside numpy). truth_b: the second
    truth estimate of the noise floors (None: no `truth.noise_floor`)."""
    metrics, pixel_images = ao_metrics(truth.ao, raster.ao, truth_gb, raster_gb=raster.gbuffer, truth_stderr=truth.stderr)
    cov = truth_gb.covered
    se = truth.stderr[cov]
    record = {
        "scene": scene.path,
        "scene_hash": scene.content_hash,
        **scene.params.as_record(),  # scene_defines / scene_search_path, when given
        "sensor": sensor,
        "width": view.width,
        "height": view.height,
        "config": {**ssao.as_dict(), "truth_samples": truth_cfg.samples, "seed": truth_cfg.seed},
        "metrics": metrics,
        "truth": {
            "radius": truth.radius,
            "samples": truth.samples,
            # the seed of the store entry's key: exact, where a truth file keeps it as a float64
            "seed": truth_cfg.seed,
            "mean_stderr": float(se.mean()) if se.size else float("nan"),
            "max_stderr": float(se.max()) if se.size else float("nan"),
            "estimator": "cosine-weighted; mean of replicate rotated-Hammersley means",
            "stderr": "std of independent replicate means / sqrt(replicates)",
            # samples chosen for this RMS standard error over covered pixels (None: a fixed count)
            "target_stderr": AO_TRUTH_TARGET_STDERR if truth_cfg.samples is None else None,
            "rms_stderr": rms_stderr(truth),
        },
        "raster": {"method": ssao.method, "taps_per_pixel": raster.taps},
        "alignment": alignment(truth_gb, raster.gbuffer),
        **run_provenance(info, raster),
    }
    if truth_b is not None:
        record["truth"]["noise_floor"] = noise_floor(truth_gb, truth, truth_b, raster.gbuffer, raster.ao)
        record["truth"]["noise_floor_seed"] = int(truth_b.seed)
        record["truth"]["noise_floor_rule"] = NOISE_FLOOR_RULE
    record["timing"]["ssao_s"] = float(sum(v for k, v in raster.timings.items() if k != "gbuffer"))
    return finite(record), pixel_images


def score_warnings(scene: Scene, view: View, truth_gb: GBuffer, evaluated: int) -> list[str]:
    """One-line warnings when a metric has no score: no pixel evaluated (and why), or a
    film too small for SSIM."""
    if evaluated == 0:
        why = ("the view sees no geometry" if not truth_gb.covered.any()
               else "no covered pixel where both renderers see the same shape with a finite AO")
        return [f"{scene.path}: no pixel evaluated ({why}); its AO metrics are null and check thresholds on them fail"]
    small = ssim_undefined(view.width, view.height)
    return [f"{scene.path}: ssim is null: {small}"] if small else []


# --------------------------------------------------------------------------- images
def ao_png(ao: np.ndarray, covered: np.ndarray) -> np.ndarray:
    """(H, W, 3) uint8 grey AO image (white = unoccluded), background in the project colour."""
    grey = np.clip(np.nan_to_num(ao, nan=0.0) * 255.0 + 0.5, 0, 255).astype(np.uint8)
    img = np.repeat(grey[..., None], 3, axis=-1)
    img[~covered] = BACKGROUND_RGB
    return img


def save_diff_heatmap(path: Path, diff: np.ndarray, *, vrange: float = DIFF_RANGE,
                      label: str = "raster - truth AO (+: raster lighter)") -> None:
    """Signed difference with a diverging colour map centred on 0, a colour bar and units;
    pixels outside the evaluated set are grey."""
    save_heatmap(path, diff, label=label, cmap=DIFF_CMAP, symmetric=vrange)


def draw_images(out_dir: Path, truth_gb: GBuffer, truth: AOTruth, raster: AORaster, pixel_images: dict) -> list[Path]:
    """The PNGs of an AO run in out_dir: ao_truth.png, ao_raster.png, ao_diff.png."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    save_png(out_dir / "ao_truth.png", ao_png(truth.ao, truth_gb.covered))
    save_png(out_dir / "ao_raster.png", ao_png(raster.ao, raster.gbuffer.covered))
    save_diff_heatmap(out_dir / "ao_diff.png", pixel_images["diff"])
    return [out_dir / "ao_truth.png", out_dir / "ao_raster.png", out_dir / "ao_diff.png"]


# --------------------------------------------------------------------------- the run
@dataclass
class AORun:
    """One AO comparison: its record (the `ao --json` object), the buffers and per-pixel
    images behind it ('diff', 'mask', 'edges' of `ao_metrics`), and its warnings."""

    scene: Scene
    view: View
    ssao: SSAOConfig
    truth_config: AOTruthConfig
    truth_gb: GBuffer
    truth: AOTruth
    raster: AORaster
    info: TruthInfo
    record: dict
    pixel_images: dict
    warnings: list[str] = field(default_factory=list)

    def draw(self, out_dir: Path) -> list[Path]:
        return draw_images(out_dir, self.truth_gb, self.truth, self.raster, self.pixel_images)


def run_ao(scene: Scene, view: View, ssao: SSAOConfig, truth: AOTruthConfig, *, sensor: int,
           store: ReferenceStore | None, use_cache: bool = True, gl=None, timing_frames: int = TIMING_FRAMES) -> AORun:
    """The ao kind's composition: AO truth from the store (traced and stored on a miss,
    or always when use_cache is False), SSAO (in `gl`, else a context of its own),
    metrics and the record. `view`: from `pipeline.shadow.select`. The SSAO and truth
    radii must agree (InputError otherwise). warnings (also the record's "warnings"):
    why a stored truth was not used or a traced one not stored, and the `score_warnings`."""
    if abs(ssao.radius - truth.radius) > 1e-12 * max(ssao.radius, truth.radius):
        raise InputError(f"--radius: SSAO radius {ssao.radius} and truth radius {truth.radius} differ")
    truth_gb, t, info = ao_truth(scene, view, truth, store=store, use_cache=use_cache)
    # the noise floors' second estimate: another seed, the first's sample count (its own store entry)
    _, t_b, info_b = ao_truth(scene, view, truth.replace(seed=second_seed(truth.seed), samples=t.samples), store=store,
                              use_cache=use_cache)
    info = TruthInfo(info.cached and info_b.cached, info.seconds + info_b.seconds, info.key,
                     join_warnings(info.warning, info_b.warning))
    raster = ao_raster(scene, view, ssao, gl, timing_frames=timing_frames)
    record, pixel_images = result_record(scene, sensor, view, ssao, truth, truth_gb, t, raster, info, truth_b=t_b)
    record["truth_key_noise_floor"] = info_b.key
    warnings = ([info.warning] if info.warning else []) + score_warnings(scene, view, truth_gb,
                                                                         record["metrics"]["evaluated_pixels"])
    record["warnings"] = list(warnings)
    return AORun(scene, view, ssao, truth, truth_gb, t, raster, info, record, pixel_images, warnings)
