"""Scoring an engine's shadows: scene -> truth (cached) + the engine's image -> registration
-> metrics -> record (`shadowcheck score`, engine checks of `shadowcheck check`).

The engine's image takes the place of the raster: `engine_raster` wraps its visibility
in a `ShadowRaster` (the truth's G-buffer, so both sides see the same shapes; pixels
where the engine's depth disagrees with the truth's count as another shape and are left
out) whose shadow-map internals are nan. The metrics are then `compare`'s own
(`metrics.shadow.shadow_metrics`, the soft metrics of `pipeline.shadow`), except those
that need the shadow map's internals (MAP_INTERNAL_METRICS: the acne / peter-panning /
aliasing taxonomy and the aliasing factor), which are null.

Registration first (`metrics.registration`): with the engine's depth, an image whose
depth agrees with the truth's on fewer than 99 % of the pixels is not scored (InputError
naming the likely cause: exit 2); without depth, a shadow-edge cross-correlation warns
when the engine's shadows match best shifted or flipped.
"""

from __future__ import annotations

import shlex
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from shadowcheck.errors import InputError
from shadowcheck.jsonio import finite
from shadowcheck.metrics import registration as reg
from shadowcheck.metrics.ao import ao_metrics
from shadowcheck.metrics.shadow import shadow_metrics
from shadowcheck.metrics.tolerances import LIT_THRESHOLD
from shadowcheck.model.buffers import LIT, SHADOWED, GBuffer, ShadowRaster
from shadowcheck.model.camera import primary_rays
from shadowcheck.model.options import AOTruthConfig, AreaTruthConfig
from shadowcheck.model.scene import Light, Scene, View
from shadowcheck.pipeline import images
from shadowcheck.pipeline.engine_image import EngineImage, check_image, read_image
from shadowcheck.pipeline.reference_store import ReferenceStore
from shadowcheck.pipeline.shadow import (HARD_SOFT_REFERENCE, SOFT_STATE_NAMES, hard_soft_metrics, raster_light,
                                         run_header, score_warnings, soft_images, soft_truth, truth_summary)
from shadowcheck.pipeline.truth_cache import TruthInfo, ao_truth, join_warnings, shadow_truth
from shadowcheck.pipeline.views import camera_matrices
from shadowcheck.provenance import machine, package_versions

#: Metrics of `compare` that need the shadow map's internals (which texel, its depth, the
#: bias): an engine's image has none, so they are null in a score record.
MAP_INTERNAL_METRICS = ("acne", "peter_panning", "aliasing", "aliasing_factor_max", "aliasing_factor_mean",
                        "aliasing_factor_p95")
#: What the record's timing says (no raster was drawn here).
ENGINE_TIMER = "none: the engine's image was read from a file"


@dataclass(frozen=True)
class EngineInputs:
    """What a `score` run (or an engine check) reads: the shadow image and how to read it,
    optionally the engine's depth (kind, convention, channel) and AO buffer."""

    image: str
    channel: str | None = None
    invert: bool = False
    flip_y: bool = False
    threshold: float = LIT_THRESHOLD
    depth: str | None = None
    depth_kind: str = "linear"
    depth_convention: str = "gl"
    depth_channel: str | None = None
    ao: str | None = None
    ao_channel: str | None = None

    def as_dict(self) -> dict:
        return {"image": self.image, "channel": self.channel, "invert": self.invert, "flip_y": self.flip_y,
                "threshold": self.threshold, "depth": self.depth,
                "depth_kind": self.depth_kind if self.depth else None,
                "depth_convention": self.depth_convention if self.depth and self.depth_kind == "window" else None,
                "depth_channel": self.depth_channel, "ao": self.ao, "ao_channel": self.ao_channel}


def _oriented(values: np.ndarray, inputs: EngineInputs) -> np.ndarray:
    return values[::-1].copy() if inputs.flip_y else values


def engine_visibility(inputs: EngineInputs, view: View, flag: str = "--image") -> tuple[np.ndarray, EngineImage]:
    """The engine's visibility (H, W) float64 in [0, 1], lit = 1, row 0 the top (after
    --invert / --flip-y)."""
    image = read_image(inputs.image, channel=inputs.channel)
    v = check_image(image, (view.height, view.width), flag=flag)
    v = 1.0 - v if inputs.invert else v
    return _oriented(v, inputs), image


def camera_of(scene: Scene, view: View) -> reg.Camera:
    """The registration's camera: world near/far and what the depth conversions need."""
    cam = camera_matrices(view, scene.origin)
    _, directions, _, _ = primary_rays(view)
    exported_pp = (view.width * (0.5 - view.principal_point[0]), view.height * (0.5 - view.principal_point[1])) \
        if view.kind == "perspective" else (view.width / 2.0, view.height / 2.0)
    return reg.Camera(perspective=view.kind == "perspective", near=cam["near"], far=cam["far"], width=view.width,
                      height=view.height, principal_px=exported_pp, fov_x_deg=float(view.fov_x_deg),
                      ray_cos=np.abs(directions @ view.forward))


def truth_axis_depth(view: View, gb: GBuffer) -> np.ndarray:
    """The truth's view-axis depth (H, W) float64 in world units, nan on background."""
    z = (gb.position.astype(np.float64) - view.eye) @ view.forward
    return np.where(gb.covered, z, np.nan)


def _encoding_step(image: EngineImage) -> np.ndarray | float:
    """The resolution of the stored depth values: one integer step, or the float spacing."""
    if image.integer:
        return 1.0 / (2.0 ** image.bits - 1.0)
    dtype = {16: np.float16, 32: np.float32}.get(image.bits, np.float64)
    with np.errstate(invalid="ignore", over="ignore"):
        return np.abs(np.spacing(np.nan_to_num(image.values, posinf=0.0).astype(dtype))).astype(np.float64)


def register(scene: Scene, view: View, truth_gb: GBuffer, inputs: EngineInputs) -> dict:
    """The registration of the engine's depth against the truth's (`metrics.registration.explain`);
    InputError (exit 2) below MIN_DEPTH_AGREEMENT naming the likely cause."""
    if inputs.depth_kind not in reg.DEPTH_KINDS:
        raise InputError(f"--depth-kind {inputs.depth_kind}: choose from {', '.join(reg.DEPTH_KINDS)}")
    if inputs.depth_convention not in reg.DEPTH_CONVENTIONS:
        raise InputError(f"--depth-convention {inputs.depth_convention}: choose from {', '.join(reg.DEPTH_CONVENTIONS)}")
    image = read_image(inputs.depth, channel=inputs.depth_channel, flag="--depth-channel")
    window = inputs.depth_kind == "window"
    raw = check_image(image, (view.height, view.width), flag="--depth", lo=0.0, hi=1.0 if window else None,
                      allow_inf=not window)
    raw = _oriented(raw, inputs)
    step = _oriented(np.broadcast_to(_encoding_step(image), raw.shape), inputs)
    result = reg.explain(raw, inputs.depth_kind, inputs.depth_convention, truth_axis_depth(view, truth_gb),
                         truth_gb.shape_id, camera_of(scene, view), step)
    if not result["compared_pixels"]:
        raise InputError(f"--depth {inputs.depth}: neither the engine nor the truth sees any geometry; nothing to register")
    if not result["registered"]:
        said = (f"likely cause: {result['cause']} (that agrees on {100 * result['cause_agreement']:.1f} %); "
                f"{result['hint']}" if result["cause"] else
                "no simple cause fits (flipped rows, half-pixel offset, other fov, other depth encoding): check the "
                "camera position and orientation, near/far and the film size against `shadowcheck views`")
        raise InputError(f"--depth {inputs.depth}: the engine's depth agrees with the truth's on only "
                         f"{100 * result['depth_agreement']:.2f} % of {result['compared_pixels']} pixels (needs "
                         f"{100 * reg.MIN_DEPTH_AGREEMENT:g} %): the image is misregistered, not scored; {said}")
    return result


def engine_raster(truth_gb: GBuffer, visibility: np.ndarray, threshold: float, excluded=None) -> ShadowRaster:
    """A `ShadowRaster` of the engine's visibility: the truth's G-buffer (pixels in
    `excluded`, where the engine's depth disagrees, get shape id -2: another surface),
    states from `threshold`, nan / -1 for every shadow-map internal."""
    shape = truth_gb.shape
    gb = truth_gb
    if excluded is not None and excluded.any():
        gb = replace(truth_gb, shape_id=np.where(excluded, -2, truth_gb.shape_id).astype(np.int32))
    vis = np.where(truth_gb.covered, visibility, np.nan).astype(np.float32)
    state = np.where(np.isfinite(vis), np.where(vis >= threshold, LIT, SHADOWED), 0).astype(np.uint8)
    nan = np.full(shape, np.nan, np.float32)
    return ShadowRaster(gbuffer=gb, visibility=vis, state=state, receiver_depth=nan, occluder_depth=nan,
                        occluder_shape=np.full(shape, -1, np.int32), texel=np.full(shape + (2,), np.nan, np.float32),
                        map_index=np.full(shape, -1, np.int16), bias=nan, depth_per_world=nan, bias_world=nan,
                        texel_world=nan, timings={}, timer=ENGINE_TIMER, device="engine")


def edge_warning(scene: Scene, inputs: EngineInputs, state: np.ndarray, visibility: np.ndarray) -> tuple[dict, list[str]]:
    """Without depth: the shadow-edge cross-correlation and its warning (one line) when the
    engine's shadows match the truth's best shifted or flipped."""
    tv = np.where(state == LIT, 1.0, np.where(state == SHADOWED, 0.0, np.nan))
    test = reg.edge_shift(tv, (visibility >= inputs.threshold).astype(np.float64))
    test["engine_offset_px"] = [-test["best_shift_px"][0], -test["best_shift_px"][1]]
    if not test["shifted"]:
        return test, []
    where = ("with its rows flipped" if test["best_flipped_rows"] else
             f"moved by ({test['best_shift_px'][0]:+d}, {test['best_shift_px'][1]:+d}) px")
    return test, [f"{inputs.image}: the engine's shadow edges match the truth's best {where} "
                  f"({100 * test['best_edge_mismatch']:.1f} % wrong near the edges instead of "
                  f"{100 * test['edge_mismatch']:.1f} %): misregistered? pass --depth to check the camera"]


def _provenance(info: TruthInfo) -> dict:
    return {"timing": {"truth_s": info.seconds, "truth_cached": info.cached, "raster_s": None, "raster_passes": {},
                       "timer": ENGINE_TIMER, "device": "engine"},
            "truth_key": info.key, "machine": machine(), "versions": package_versions()}


def score_command(scene_path: str, sensor: int, light_index: int, width: int | None, height: int | None,
                  inputs: EngineInputs, *, extra: tuple[str, ...] = ()) -> str:
    """The `shadowcheck score` command line that reproduces a run (extra: more flags, e.g.
    the truth options or the scene's -D / -a)."""
    args = ["shadowcheck", "score", str(scene_path), "--sensor", str(sensor), "--light", str(light_index)]
    if width:
        args += ["--width", str(width)]
    if height:
        args += ["--height", str(height)]
    args += ["--image", str(inputs.image)]
    for flag, value in (("--channel", inputs.channel), ("--depth", inputs.depth), ("--depth-channel", inputs.depth_channel),
                        ("--ao", inputs.ao), ("--ao-channel", inputs.ao_channel)):
        if value is not None:
            args += [flag, str(value)]
    if inputs.depth:
        args += ["--depth-kind", inputs.depth_kind, "--depth-convention", inputs.depth_convention]
    args += ["--invert"] * inputs.invert + ["--flip-y"] * inputs.flip_y + ["--threshold", repr(float(inputs.threshold))]
    return shlex.join([*args, *extra])


@dataclass
class ScoreRun:
    """One engine image scored: its record, the buffers behind it and its warnings (the
    `pipeline.outputs.Run` protocol, so `write_outputs` writes it like a compare run)."""

    scene: Scene
    view: View
    light: Light
    inputs: EngineInputs
    truth_gb: GBuffer
    truth_light: object
    raster: ShadowRaster
    record: dict
    pixel_images: dict
    soft: bool
    draw_light: Light
    info: TruthInfo
    ao: dict | None = None
    warnings: list[str] = field(default_factory=list)

    def draw(self, out_dir: Path) -> list[Path]:
        out_dir = Path(out_dir)
        out_dir.mkdir(parents=True, exist_ok=True)
        if self.soft:
            written = images.draw_soft_images(out_dir, self.truth_gb, self.truth_light, self.raster, self.pixel_images,
                                              light=self.draw_light, emitter_shape=self.light.emitter.shape_id)
        else:
            written = []
            hard = np.where(np.isfinite(self.raster.visibility), (self.raster.visibility >= self.inputs.threshold) * 1.0,
                            np.nan)
            for name, rgb in (
                    ("truth.png", images.shaded(self.truth_gb, images.truth_visibility(self.truth_light.state),
                                                self.light)),
                    ("raster.png", images.shaded(self.raster.gbuffer, self.raster.visibility, self.light)),
                    ("error.png", images.error_overlay(self.truth_gb, self.truth_light.state, hard,
                                                       self.pixel_images["mask"], self.light))):
                images.save_png(out_dir / name, rgb)
                written.append(out_dir / name)
        if self.ao is not None:
            from shadowcheck.pipeline.ao import ao_png, save_diff_heatmap  # the AO run's own pictures

            images.save_png(out_dir / "ao_truth.png", ao_png(self.ao["truth"].ao, self.truth_gb.covered))
            images.save_png(out_dir / "ao_raster.png", ao_png(self.ao["engine"], self.truth_gb.covered))
            save_diff_heatmap(out_dir / "ao_diff.png", self.ao["pixel_images"]["diff"],
                              label="engine - truth AO (+: engine lighter)")
            written += [out_dir / "ao_truth.png", out_dir / "ao_raster.png", out_dir / "ao_diff.png"]
        return written


def _engine_ao(scene, view, truth_gb, inputs, ao_config, store, use_cache, excluded) -> tuple[dict, dict]:
    """The AO metrics of the engine's AO buffer against the AO truth (`ao_metrics`)."""
    image = read_image(inputs.ao, channel=inputs.ao_channel, flag="--ao-channel")
    engine = _oriented(check_image(image, (view.height, view.width), flag="--ao"), inputs)
    from shadowcheck.model.buffers import rms_stderr
    from shadowcheck.model.options import AO_TRUTH_TARGET_STDERR
    from shadowcheck.pipeline.ao import NOISE_FLOOR_RULE, noise_floor
    from shadowcheck.pipeline.shadow import second_seed

    ao_gb, truth, info = ao_truth(scene, view, ao_config, store=store, use_cache=use_cache)
    # the noise floors' second estimate, as the `ao` command makes it (its own store entry)
    _, truth_b, info_b = ao_truth(scene, view, ao_config.replace(seed=second_seed(ao_config.seed), samples=truth.samples),
                                  store=store, use_cache=use_cache)
    engine = np.where(ao_gb.covered, engine, np.nan)
    raster_gb = ao_gb if excluded is None else replace(ao_gb, shape_id=np.where(excluded, -2, ao_gb.shape_id).astype(np.int32))
    metrics, pixel_images = ao_metrics(truth.ao, engine, ao_gb, raster_gb=raster_gb, truth_stderr=truth.stderr)
    se = truth.stderr[ao_gb.covered]
    record = {"image": image.describe(), "config": ao_config.as_dict(), "metrics": metrics,
              "truth": {"radius": truth.radius, "samples": truth.samples, "seed": ao_config.seed,
                        "mean_stderr": float(se.mean()) if se.size else float("nan"),
                        "max_stderr": float(se.max()) if se.size else float("nan"),
                        "target_stderr": AO_TRUTH_TARGET_STDERR if ao_config.samples is None else None,
                        "rms_stderr": rms_stderr(truth),
                        "noise_floor": noise_floor(ao_gb, truth, truth_b, raster_gb, engine),
                        "noise_floor_seed": int(truth_b.seed), "noise_floor_rule": NOISE_FLOOR_RULE},
              "truth_key": info.key, "truth_key_noise_floor": info_b.key, "truth_cached": info.cached and info_b.cached,
              "truth_s": info.seconds + info_b.seconds}
    return record, {"truth": truth, "engine": engine, "pixel_images": pixel_images,
                    "warning": join_warnings(info.warning, info_b.warning)}


def run_score(scene: Scene, view: View, light: Light, inputs: EngineInputs, *, sensor: int,
              store: ReferenceStore | None, use_cache: bool = True, area_truth_config=None,
              ao_config: AOTruthConfig | None = None) -> ScoreRun:
    """Score the engine's image of (view, light) against the truth (module docstring).
    Every problem with the engine's files is an InputError before anything is traced,
    except misregistration, which needs the truth's depth."""
    if not 0.0 < inputs.threshold <= 1.0:
        raise InputError(f"--threshold {inputs.threshold}: must be in (0, 1]")
    visibility, image = engine_visibility(inputs, view)
    soft = light.kind == "area"
    if soft:
        truth_config = area_truth_config if area_truth_config is not None else AreaTruthConfig()
        truth_gb, truth, truth_b, info, key_b = soft_truth(scene, view, light, truth_config, store=store,
                                                           use_cache=use_cache)
        state = truth.state
    else:
        truth_gb, truth, info = shadow_truth(scene, view, light, store=store, use_cache=use_cache)
        state = truth.state
    warnings = [info.warning] if info.warning else []
    excluded = None
    if inputs.depth:
        registration = register(scene, view, truth_gb, inputs)
        excluded = registration.pop("disagreement")
        registration["method"] = "depth"
    else:
        registration, said = edge_warning(scene, inputs, state, visibility)
        registration["method"] = "shadow edges (no --depth: a warning only)"
        warnings += said
    raster = engine_raster(truth_gb, visibility, inputs.threshold, excluded)
    inside = np.isfinite(raster.visibility)
    fractional = bool(np.any((raster.visibility[inside] > 0.0) & (raster.visibility[inside] < 1.0)))
    header = run_header(scene, sensor, view, light)
    engine = {**inputs.as_dict(), "image_read": image.describe(), "fractional": fractional}
    if soft:
        metrics, pixel_images = soft_images(truth_gb, truth, truth_b, raster)
        extra = {"truth": truth_summary(truth_config, truth, truth_b, metrics), "truth_key_noise_floor": key_b}
        evaluated, states, names = metrics["soft_evaluated_pixels"], "lit, umbra or penumbra", SOFT_STATE_NAMES
        estimated, ssim_key = truth.evaluated, "soft_ssim"
        draw_light = raster_light(scene, light)
    else:
        metrics, pixel_images = shadow_metrics(truth_gb, truth, raster, light, threshold=inputs.threshold)
        for name in MAP_INTERNAL_METRICS:
            metrics[name] = None
        extra = {"not_measured": {"metrics": list(MAP_INTERNAL_METRICS),
                                  "why": "they need the shadow map's internals (texel, stored depth, bias), "
                                         "which an engine's image does not carry"}}
        if fractional:  # a filtered (fractional) visibility also gets the soft metrics, as in compare
            metrics.update(hard_soft_metrics(truth_gb, truth, raster))
            extra["soft_metrics_truth"] = HARD_SOFT_REFERENCE
        evaluated, states, names = metrics["evaluated_pixels"], "lit or shadowed", None
        estimated, ssim_key = (state == LIT) | (state == SHADOWED), "ssim"
        draw_light = light
    mismatched = None if excluded is None else int(excluded.sum())
    alignment = {"mismatched_pixels": mismatched,
                 "mismatch_fraction": None if excluded is None else mismatched / excluded.size,
                 "measured_by": "the engine's depth (--depth)" if excluded is not None else "not measured (no --depth)"}
    record = {**header, "kind": "shadow", "source": "engine", "config": {"source": "engine image",
              "threshold": inputs.threshold, "invert": inputs.invert, "flip_y": inputs.flip_y},
              "engine": engine, "metrics": metrics, "registration": registration, "alignment": alignment, **extra,
              **_provenance(info),
              "command": score_command(scene.path, sensor, light.index, view.width, view.height, inputs,
                                       extra=tuple(getattr(scene, "params", None).command_args()
                                                   if getattr(scene, "params", None) else ()))}
    ao = None
    if inputs.ao:
        ao_record, ao = _engine_ao(scene, view, truth_gb, inputs, ao_config or AOTruthConfig(), store, use_cache,
                                   excluded)
        record["ao"] = ao_record
        said = ao.pop("warning")
        if said:
            warnings.append(f"{scene.path}: AO truth: {said}")
    kwargs = {"states": states, "ssim_key": ssim_key}
    if names:
        kwargs["state_names"] = names
    warnings += score_warnings(scene, view, light, truth_gb, state, estimated, evaluated, **kwargs)
    record["warnings"] = list(warnings)
    return ScoreRun(scene, view, light, inputs, truth_gb, truth, raster, finite(record), pixel_images, soft,
                    draw_light, info, ao, warnings)
