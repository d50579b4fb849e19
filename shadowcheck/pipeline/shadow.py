"""One shadow-map comparison: scene -> truth (cached) + raster(config) -> metrics -> record.

`run_shadow` is the one composition of the shadow kind: the `compare` command,
sweeps (`sweep.run_kinds`) and the regression gate (`check.gate`) call it and
write its outputs with `pipeline.outputs.write_run`. An area light goes to
`run_soft` (its soft truth in two estimates, the raster of its hard proxy, the
soft metrics: the section "area lights" below). The building blocks
(`shadow_truth`, `shadow_raster`, `result_record`, `soft_truth`, `soft_raster`,
`soft_record`) stay public for tests that look inside one step. This module
holds no rendering code itself.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from shadowcheck.pipeline import images
from shadowcheck.model.buffers import LIT, SHADOWED, STATE_NAMES, GBuffer, LightTruth, ShadowRaster, SoftLightTruth
from shadowcheck.catalogue import ShadowConfig, applicable_method, require_applicable, require_technique
from shadowcheck.lights.area import AREA
from shadowcheck.raster.techniques import technique
from shadowcheck.raster.techniques.soft import emitter_size
from shadowcheck.errors import InputError
from shadowcheck.jsonio import finite
from shadowcheck.model.options import (AREA_TRUTH_OPTIONS, LIGHT_MODEL_OPTIONS, MAX_PIXELS, MAX_SEED, TIMING_FRAMES,
                                       VIEW_OPTIONS, AreaTruthConfig, OptionSet, Spelling)
from shadowcheck.metrics.alignment import alignment
from shadowcheck.metrics.map_use import map_use_metrics
from shadowcheck.metrics.shadow import shadow_metrics
from shadowcheck.metrics import soft as soft_metric_fns
from shadowcheck.metrics.ssim import ssim_undefined
from shadowcheck.shadowmaps.methods import map_set
from shadowcheck.provenance import machine, package_versions
from shadowcheck.pipeline.frames import FrameTimes, timed_frames
from shadowcheck.pipeline.reference_store import ReferenceStore
from shadowcheck.pipeline.truth_cache import (TruthInfo, area_truth, join_warnings,  # noqa: F401  (TruthInfo: this API)
                                             shadow_truth)
from shadowcheck.model.scene import Light, Scene, View


#: `coverage_warnings` speaks up when more than this fraction of the pixels are left out.
COVERAGE_WARN_FRACTION = 0.01
#: How the raster models an area light (`--light-model`, declared in model/options.py LIGHT_MODEL_OPTIONS).
LIGHT_MODELS = LIGHT_MODEL_OPTIONS["light_model"].choices
DEFAULT_LIGHT_MODEL = LIGHT_MODEL_OPTIONS["light_model"].default
#: The options an area light's run has beyond the shadow-map ones (`compare` flags, sweep and check keys).
AREA_EXTRA_OPTIONS = OptionSet("area light", (*LIGHT_MODEL_OPTIONS, *AREA_TRUTH_OPTIONS))
#: Every option of an area light's run: its record's `config` (reproducing commands are built from it).
AREA_RUN_OPTIONS = OptionSet("shadow-map", (*ShadowConfig.schema, *AREA_EXTRA_OPTIONS))


def area_run_options() -> OptionSet:
    """`AREA_RUN_OPTIONS`: the shadow-map options, light_model and the area-light truth's options."""
    return AREA_RUN_OPTIONS


def area_run_configs(values: dict, spelling: Spelling | None = None) -> tuple[ShadowConfig, str, AreaTruthConfig]:
    """(ShadowConfig, light_model, AreaTruthConfig) of an area light's run options (any of
    AREA_RUN_OPTIONS; the missing ones at their defaults), validated; errors name the
    option as `spelling` spells it."""
    clean = AREA_RUN_OPTIONS.validate(values, spelling)
    shadow = ShadowConfig.from_dict({k: clean[k] for k in ShadowConfig.schema.names()}, spelling)
    truth = AreaTruthConfig.from_dict({k: clean[k] for k in AREA_TRUTH_OPTIONS.names()}, spelling)
    return shadow, clean["light_model"], truth


def select(scene: Scene, sensor: int, light_index: int | None, width: int | None, height: int | None):
    """The view (resized as asked) and light of a run; bad indices and sizes are InputErrors."""
    view = scene.view(sensor)
    for name, value in (("width", width), ("height", height)):
        VIEW_OPTIONS[name].check(value, f"--{name}")
    view = view.resized(width, height)
    if view.width * view.height > MAX_PIXELS:
        where = "--width/--height" if width or height else f"{scene.path}: film"
        raise InputError(f"{where} {view.width}x{view.height}: {view.width * view.height} pixels, "
                         f"more than the {MAX_PIXELS} (4096x4096) one run supports")
    if light_index is None:
        return view, None
    if not scene.lights:  # constant / envmap light everything alike: no hard shadow to compare, but AO
        has = ", ".join(scene.ignored_emitters) or "no emitter"
        raise InputError(f"{scene.path}: no shadow-casting light (has: {has}); `shadowcheck ao` compares ambient "
                         "occlusion for this scene")
    return view, scene.light(light_index)


def shadow_raster(scene: Scene, view: View, light: Light, config: ShadowConfig, gl=None, *,
                  timing_frames: int = TIMING_FRAMES) -> ShadowRaster:
    """Shadow-mapped raster of one view and light (creates a GL context unless given one),
    its passes timed over `timing_frames` frames after a warm-up (`pipeline.frames`)."""
    from shadowcheck.raster.context import gl_context  # moderngl: only where a raster is drawn
    from shadowcheck.raster.gbuffer import RasterScene  # moderngl

    if gl is None:
        with gl_context() as own:
            return shadow_raster(scene, view, light, config, own, timing_frames=timing_frames)
    try:
        with RasterScene(gl, scene) as rs:
            return timed_frames(lambda: rs.shadow(view, light, config), timing_frames)
    except InputError as exc:  # the raster names the light or option: say which scene
        message = str(exc)
        if message.startswith(scene.path):
            raise
        raise InputError(f"{scene.path}: {message}") from None


def surface_warnings(scene: Scene, truth_gb: GBuffer, raster: ShadowRaster) -> list[str]:
    """One line when the two renderers see different surfaces on many pixels."""
    covered = int((truth_gb.shape_id >= 0).sum())
    seen = (truth_gb.shape_id >= 0) | (raster.gbuffer.shape_id >= 0)
    mismatch = int(((truth_gb.shape_id != raster.gbuffer.shape_id) & seen).sum())
    if mismatch > COVERAGE_WARN_FRACTION * max(covered, 1):
        return [f"{scene.path}: truth and raster see different surfaces on {mismatch} of {covered} covered pixels "
                "(float32 precision at this scale?); those pixels are not evaluated"]
    return []


def coverage_warnings(scene: Scene, truth_gb: GBuffer, truth_light: LightTruth, raster: ShadowRaster) -> list[str]:
    """One-line warnings when the metrics leave out many pixels: the two renderers see
    different surfaces, or the raster decided no light state where the truth did
    (a broken light matrix makes every pixel 'facing away' and would score perfect)."""
    out = surface_warnings(scene, truth_gb, raster)
    truth_has = ((truth_light.state == LIT) | (truth_light.state == SHADOWED)) & (truth_gb.shape_id == raster.gbuffer.shape_id)
    missing = truth_has & ~np.isfinite(raster.visibility)
    if missing.sum() > COVERAGE_WARN_FRACTION * max(int(truth_has.sum()), 1):
        codes, counts = np.unique(raster.state[missing], return_counts=True)
        said = ", ".join(f"{STATE_NAMES.get(int(c), int(c))} {int(n)}" for c, n in zip(codes, counts))
        out.append(f"{scene.path}: the raster decided no light state on {int(missing.sum())} "
                   f"of {int(truth_has.sum())} pixels the truth calls lit or shadowed (raster: {said}); the metrics leave them out")
    return out


def score_warnings(scene: Scene, view: View, light: Light, truth_gb: GBuffer, state: np.ndarray,
                   estimated: np.ndarray, evaluated: int, *, states: str = "lit or shadowed",
                   state_names: dict = STATE_NAMES, ssim_key: str = "ssim") -> list[str]:
    """One-line warnings when a metric has no score: no pixel evaluated (and why), or a
    film too small for SSIM. state: the truth's light states; estimated: where the truth
    has a value (`states` says which states those are, in words)."""
    if evaluated == 0:
        covered = truth_gb.shape_id >= 0
        if not covered.any():
            why = "the view sees no geometry"
        elif not (covered & estimated).any():
            codes, counts = np.unique(state[covered], return_counts=True)
            said = ", ".join(f"{state_names.get(int(c), int(c))} {int(n)}" for c, n in zip(codes, counts))
            why = f"the truth calls none of the {int(covered.sum())} covered pixels {states}: {said}"
        else:
            why = f"the raster sees another shape or decided no light state wherever the truth is {states}"
        return [f"{scene.path}: no pixel evaluated for light {light.index} ({why}); "
                "its metrics are null and check thresholds on them fail"]
    small = ssim_undefined(view.width, view.height)
    return [f"{scene.path}: {ssim_key} is null: {small}"] if small else []


def shadow_maps(scene: Scene, view: View, light: Light, config: ShadowConfig, receivers=None) -> dict:
    """What the raster drew, for the record: the map method (a point light's `uniform`
    is its cube), how many maps and what the method chose per map (LiSPSM: n, n_opt,
    ...; inf becomes null: no warp). The same `map_set` call as the renderer's
    (`raster.shadows.ShadowRenderer.maps`), numpy only. receivers: the raster's own
    G-buffer positions, for the methods that fit to them (SDSM)."""
    maps = map_set(light, view, scene.bounds(), config, receivers)
    out = {"method": applicable_method(config.method, light.kind), "count": len(maps)}
    if any(space.params for space in maps.spaces):
        out["params"] = [dict(space.params) if space.params else None for space in maps.spaces]
    return out


def run_header(scene: Scene, sensor: int, view: View, light: Light) -> dict:
    """The keys that open every shadow record (design.md): which scene, view and light."""
    return {"scene": scene.path, "scene_hash": scene.content_hash, "sensor": sensor, "light": light.index,
            "light_name": light.name, "light_type": light.kind, "width": view.width, "height": view.height,
            **scene.params.as_record()}  # scene_defines / scene_search_path, when the scene was loaded with them


def result_record(scene: Scene, sensor: int, view: View, light: Light, config: ShadowConfig, truth_gb: GBuffer,
                  truth_light: LightTruth, raster: ShadowRaster, info: TruthInfo) -> tuple[dict, dict]:
    """The JSON object of design.md (and the per-pixel metric images). Values with no
    score are None, as in the JSON files (nan / inf only inside numpy)."""
    metrics, pixel_images = shadow_metrics(truth_gb, truth_light, raster, light)
    receivers = raster.gbuffer.position  # the raster's own G-buffer: SDSM's maps were fitted to it
    maps = map_set(light, view, scene.bounds(), config, receivers)  # issue 19: texel use and seams, beside the error
    use, per_map_use = map_use_metrics(view, maps, truth_gb, truth_light, raster, pixel_images["mask"],
                                       config.resolution)
    metrics.update(use)
    filtered = config.filter != "hard"
    if filtered:  # issue 14 item 2: a filtered (fractional) visibility also gets the soft metrics
        metrics.update(hard_soft_metrics(truth_gb, truth_light, raster))
    record = {
        **run_header(scene, sensor, view, light),
        "config": config.as_dict(),
        "shadow_maps": {**shadow_maps(scene, view, light, config, receivers), "texel_utilisation": per_map_use},
        "metrics": metrics,
        "alignment": alignment(truth_gb, raster.gbuffer),
        **run_provenance(info, raster),
    }
    if filtered:
        record["soft_metrics_truth"] = HARD_SOFT_REFERENCE
    return finite(record), pixel_images


def run_provenance(info: TruthInfo, raster) -> dict:
    """The record keys every run kind shares: timings (what each one measured, on
    what device; the raster's over its frames: `pipeline.frames`), the truth entry, the
    machine and the versions (invariant 6)."""
    frames = getattr(raster, "frame_times", None) or FrameTimes.single(raster.timings)
    return {
        "timing": {
            "truth_s": info.seconds,
            "truth_cached": info.cached,
            # every pass, the G-buffer included: raster_s the median frame total, raster_passes per-pass medians
            **frames.record(),
            "timer": raster.timer,
            "device": raster.device,
        },
        **({"cost": dict(raster.cost)} if getattr(raster, "cost", None) else {}),  # a technique's own counts (volumes)
        "truth_key": info.key,
        "machine": machine(),
        "versions": package_versions(),
    }


def draw_images(out_dir: Path, light: Light, truth_gb: GBuffer, truth_light: LightTruth, raster: ShadowRaster,
                pixel_images: dict) -> list[Path]:
    """The PNGs of a shadow run in out_dir: truth, raster, error overlay, error classes, aliasing factor."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []

    def png(name, rgb):
        images.save_png(out_dir / name, rgb)
        written.append(out_dir / name)

    png("truth.png", images.shaded(truth_gb, images.truth_visibility(truth_light.state), light))
    png("raster.png", images.shaded(raster.gbuffer, raster.visibility, light))
    png("error.png", images.error_overlay(truth_gb, truth_light.state, raster.visibility, pixel_images["mask"], light))
    png("classes.png", images.class_overlay(truth_gb, pixel_images["classes"], light))
    m = np.where(pixel_images["mask"], pixel_images["aliasing_factor"], np.nan)
    images.save_heatmap(out_dir / "aliasing_factor.png", m, label="screen pixels per shadow-map texel (m)")
    written.append(out_dir / "aliasing_factor.png")
    return written


@dataclass
class ShadowRun:
    """One shadow-map comparison: its record (the `compare --json` object), the buffers
    and per-pixel images behind it, and its warnings (one line each)."""

    scene: Scene
    view: View
    light: Light
    config: ShadowConfig
    truth_gb: GBuffer
    truth_light: LightTruth
    raster: ShadowRaster
    info: TruthInfo
    record: dict
    pixel_images: dict
    warnings: list[str] = field(default_factory=list)

    def draw(self, out_dir: Path) -> list[Path]:
        return draw_images(out_dir, self.light, self.truth_gb, self.truth_light, self.raster, self.pixel_images)


def run_shadow(scene: Scene, view: View, light: Light, config: ShadowConfig, *, sensor: int,
               store: ReferenceStore | None, use_cache: bool = True, gl=None, light_model: str = DEFAULT_LIGHT_MODEL,
               area_truth_config=None, timing_frames: int = TIMING_FRAMES):
    """The shadow kind's composition: truth from the store (traced and stored on a miss,
    or always when use_cache is False), the shadow-mapped raster (in `gl`, else a
    context of its own), metrics and the record. `view`, `light`: from `select`.

    An area light (kind 'area') goes to `run_soft` (its soft truth, the hard proxy's
    raster, the soft metrics; `light_model` and `area_truth_config`, an AreaTruthConfig
    or None for its defaults, apply to it alone); every other light is scored as it
    always was (those two arguments are ignored).

    warnings (also the record's "warnings"): why a stored truth was not used or a traced
    one not stored, the `coverage_warnings` and the `score_warnings`. A method that
    does not apply to the light is an InputError before anything is traced."""
    if light.kind == "area":
        return run_soft(scene, view, light, config, sensor=sensor, store=store, use_cache=use_cache, gl=gl,
                        light_model=light_model, truth_config=area_truth_config, timing_frames=timing_frames)
    require_applicable(config.method, light, "config.method")
    require_technique(config)
    truth_gb, truth_light, info = shadow_truth(scene, view, light, store=store, use_cache=use_cache)
    raster = shadow_raster(scene, view, light, config, gl, timing_frames=timing_frames)
    record, pixel_images = result_record(scene, sensor, view, light, config, truth_gb, truth_light, raster, info)
    warnings = ([info.warning] if info.warning else []) + coverage_warnings(scene, truth_gb, truth_light, raster)
    state = truth_light.state
    warnings += score_warnings(scene, view, light, truth_gb, state, (state == LIT) | (state == SHADOWED),
                               record["metrics"]["evaluated_pixels"])
    record["warnings"] = list(warnings)
    return ShadowRun(scene, view, light, config, truth_gb, truth_light, raster, info, record, pixel_images, warnings)


# =========================================================================== area lights
#
# An area light's truth is soft (`SoftLightTruth`: visibility, its standard error, the
# states lit / umbra / penumbra), two independent estimates of it are read from the store
# (or traced): seeds light_seed and light_seed + 1, the second only for the noise floor of
# the soft metrics. The raster draws the light's hard proxy at the emitter's centroid
# (`lights.area.AREA.proxy`: a spot along the normal of a large planar emitter, else a
# point light with its cube), so its maps are the proxy kind's; the emitter's own shape is
# left out of the shadow casters (a sphere's centroid lies inside it, a planar emitter's in
# its plane), while the camera still sees it. `--light-model area` gives the soft
# techniques the emitter's extent as the light size (config.light_size None), `centroid`
# a point-like light (light size 0: today's hard techniques, unless --light-size says
# otherwise). Metrics: `metrics.soft.soft_metrics`, under the record's "metrics".

#: What the record says the soft metrics of a hard light with a filtered technique are measured against.
HARD_SOFT_REFERENCE = "hard truth: visibility 1 lit / 0 shadowed, exact (noise floors from the truth itself: 0)"


def second_seed(seed: int) -> int:
    """The seed of the noise floor's second truth estimate: seed + 1 (seed - 1 for the largest seed)."""
    return seed + 1 if seed < MAX_SEED else seed - 1


def scene_size(scene: Scene) -> float:
    """The diagonal of the scene's bounds (scene units): the size `AREA.proxy` compares an emitter with."""
    lo, hi = scene.bounds()
    return float(np.linalg.norm(np.asarray(hi, np.float64) - np.asarray(lo, np.float64)))


def raster_light(scene: Scene, light: Light, light_model: str = DEFAULT_LIGHT_MODEL) -> Light:
    """The hard light the raster draws for `light`: the light itself, or for an area light
    its proxy (`AREA.proxy(light, scene_size=...)`), which keeps its emitter with
    `light_model` 'area' (the soft techniques' default light size is the emitter's extent)
    and drops it with 'centroid' (a point-like light: light size 0)."""
    if light.kind != "area":
        return light
    if light_model not in LIGHT_MODELS:
        raise InputError(f"--light-model {light_model}: choose from {', '.join(LIGHT_MODELS)}")
    proxy = AREA.proxy(light, scene_size=scene_size(scene))
    return proxy if light_model == "area" else replace(proxy, emitter=None)


def require_proxy_applicable(method: str, light: Light, proxy: Light, label: str = "--method") -> str:
    """`catalogue.require_applicable` for an area light: the method must apply to the kind of
    its proxy (the light the raster draws); the error says so."""
    try:
        return require_applicable(method, proxy, label)
    except InputError as exc:
        raise InputError(f"{exc} (light {light.index} is an area light, drawn as its {proxy.kind} proxy)") from None


def caster_scene(scene: Scene, shape_id: int) -> Scene:
    """The scene without the triangles of shape `shape_id` (its mesh keeps its vertices, so
    the bounds, and with them every shadow-map fit, stay those of the whole scene)."""
    meshes = tuple(replace(m, faces=np.zeros((0, 3), np.int32)) if m.shape_id == shape_id else m
                   for m in scene.meshes)
    return replace(scene, meshes=meshes)


def soft_raster(scene: Scene, view: View, light: Light, proxy: Light, config: ShadowConfig, gl=None, *,
                timing_frames: int = TIMING_FRAMES) -> ShadowRaster:
    """The raster of an area light: the G-buffer of the whole scene (the camera sees the
    emitter), the proxy's shadows with the emitter's shape left out of the casters
    (`caster_scene`). timings: 'gbuffer' first, then the technique's passes, as for a hard light."""
    from shadowcheck.raster.context import gl_context  # moderngl: only where a raster is drawn
    from shadowcheck.raster.gbuffer import RasterScene  # moderngl

    if gl is None:
        with gl_context() as own:
            return soft_raster(scene, view, light, proxy, config, own, timing_frames=timing_frames)
    casters = caster_scene(scene, light.emitter.shape_id)
    try:
        with RasterScene(gl, scene) as full, RasterScene(gl, casters) as shadowing:
            def frame():
                gbuffer = full.gbuffer(view)
                seconds = full.timings["gbuffer"]
                raster = shadowing.shadow(view, proxy, config, gbuffer)
                return replace(raster, timings={"gbuffer": seconds, **raster.timings})

            return timed_frames(frame, timing_frames)
    except InputError as exc:  # the raster names the light or option: say which scene
        message = str(exc)
        if message.startswith(scene.path):
            raise
        raise InputError(f"{scene.path}: {message}") from None


def soft_truth(scene: Scene, view: View, light: Light, truth_config, *, store: ReferenceStore | None,
               use_cache: bool = True) -> tuple[GBuffer, SoftLightTruth, SoftLightTruth, TruthInfo, str]:
    """G-buffer and the two soft truth estimates of an area light (seeds light_seed and
    `second_seed(light_seed)`), each its own store entry (`truth_cache.area_truth`), one
    TruthInfo for both (cached when both were read, seconds summed, the first's key) and
    the second entry's key."""
    gb, first, info_a = area_truth(scene, view, light, truth_config, store=store, use_cache=use_cache)
    other = truth_config.replace(light_seed=second_seed(truth_config.light_seed))
    _, second, info_b = area_truth(scene, view, light, other, store=store, use_cache=use_cache)
    info = TruthInfo(info_a.cached and info_b.cached, info_a.seconds + info_b.seconds, info_a.key,
                     join_warnings(info_a.warning, info_b.warning))
    return gb, first, second, info, info_b.key


def soft_images(truth_gb: GBuffer, truth: SoftLightTruth, truth_b: SoftLightTruth | None,
                raster: ShadowRaster) -> tuple[dict, dict]:
    """`metrics.soft.soft_metrics` of the raster's visibility against the soft truth, on
    the pixels `metrics.soft.evaluation_mask` lets through (same shape on both sides)."""
    mask = soft_metric_fns.evaluation_mask(truth.state, truth.visibility, raster.visibility,
                                           truth_shape_id=truth_gb.shape_id, raster_shape_id=raster.gbuffer.shape_id)
    return soft_metric_fns.soft_metrics(truth.visibility, truth.visibility_stderr, truth.state, raster.visibility,
                                        mask=mask, truth_visibility_b=None if truth_b is None else truth_b.visibility)


def hard_soft_metrics(truth_gb: GBuffer, truth_light: LightTruth, raster: ShadowRaster) -> dict:
    """The soft metrics of a filtered technique's visibility on a hard light, against the
    hard truth's visibility (1 lit, 0 shadowed: exact, so its own noise floor is 0)."""
    state = truth_light.state
    vis = np.where(state == LIT, 1.0, np.where(state == SHADOWED, 0.0, np.nan))
    mask = truth_gb.shape_id == raster.gbuffer.shape_id
    stderr = np.where(np.isfinite(vis), 0.0, np.nan)
    metrics, _ = soft_metric_fns.soft_metrics(vis, stderr, state, raster.visibility, mask=mask, truth_visibility_b=vis)
    return metrics


def truth_summary(truth_config, truth: SoftLightTruth, truth_b: SoftLightTruth, metrics: dict | None = None) -> dict:
    """The record's "truth" of an area light: its options, the second estimate's seed and
    how noisy the estimate is (over the pixels it evaluated); with the soft `metrics`, the
    noise floor of each (its `*_floor` twin: the metric of the second estimate), as the AO
    record's `truth.noise_floor` holds them."""
    ev = truth.evaluated
    se = truth.visibility_stderr[ev]
    se = se[np.isfinite(se)]
    samples = truth.samples
    per_pixel = np.asarray(samples)[ev] if isinstance(samples, np.ndarray) else None
    return {
        **truth_config.as_dict(),
        "samples": int(samples) if per_pixel is None else None,
        "samples_mean": float(per_pixel.mean()) if per_pixel is not None and per_pixel.size else
        (float(samples) if per_pixel is None else float("nan")),
        "seed": int(truth.seed),
        "noise_floor_seed": int(truth_b.seed),
        "mean_stderr": float(se.mean()) if se.size else float("nan"),
        "max_stderr": float(se.max()) if se.size else float("nan"),
        "evaluated_pixels": int(ev.sum()),
        "estimator": "visible fraction of the emitter's potentially visible area: stratified (rotated Hammersley) "
                     "points on the emitter, ratio of replicate means",
        "stderr": "delta-method spread of independent replicates",
        "noise_floor": None if metrics is None else
        {f"soft_{k}": metrics.get(f"soft_{k}_floor") for k in soft_metric_fns.FLOOR_KEYS},
        "noise_floor_rule": "the soft metrics of a second estimate (seed noise_floor_seed) against the first",
    }


def proxy_summary(scene: Scene, light: Light, proxy: Light, config: ShadowConfig, light_model: str) -> dict:
    """What the raster drew for an area light: the proxy's kind, position (the emitter's
    centroid, in the scene file's world coordinates) and cone, and the light size the
    technique reads (`raster.techniques.soft.emitter_size`; None for a technique that reads
    none: hard, pcf, vsm, evsm, msm)."""
    origin = np.asarray(scene.origin, np.float64)
    out = {
        "kind": proxy.kind,
        "position": [float(x) for x in np.asarray(proxy.position, np.float64) + origin],
        "light_model": light_model,
        "emitter_shape": int(light.emitter.shape_id),
        "emitter_extent": float(light.emitter.extent),
        "emitter_area": float(light.emitter.total_area),
        "light_size": float(emitter_size(proxy, config)) if "light_size" in technique(config.filter).options
        else None,
    }
    if proxy.kind == "spot":
        out["cutoff_deg"] = float(proxy.cutoff_deg)
        out["direction"] = [float(x) for x in proxy.direction]
    return out


def soft_record(scene: Scene, sensor: int, view: View, light: Light, proxy: Light, config: ShadowConfig,
                light_model: str, truth_config, truth_gb: GBuffer, truth: SoftLightTruth, truth_b: SoftLightTruth,
                raster: ShadowRaster, info: TruthInfo, truth_key_b: str | None = None) -> tuple[dict, dict]:
    """The `compare --json` object of an area light (and the soft metrics' per-pixel images).
    `config`: the shadow-map options plus light_model and the truth options (as the flags
    spell them); `metrics`: the soft metrics; `truth`: the truth options and how noisy it is."""
    metrics, pixel_images = soft_images(truth_gb, truth, truth_b, raster)
    record = {
        **run_header(scene, sensor, view, light),
        "config": {**config.as_dict(), "light_model": light_model, **truth_config.as_dict()},
        "proxy": proxy_summary(scene, light, proxy, config, light_model),
        "shadow_maps": shadow_maps(scene, view, proxy, config, raster.gbuffer.position),
        "metrics": metrics,
        "truth": truth_summary(truth_config, truth, truth_b, metrics),
        "alignment": alignment(truth_gb, raster.gbuffer),
        **run_provenance(info, raster),
    }
    if truth_key_b:
        record["truth_key_noise_floor"] = truth_key_b
    return finite(record), pixel_images


def soft_coverage_warnings(scene: Scene, truth_gb: GBuffer, truth: SoftLightTruth, raster: ShadowRaster) -> list[str]:
    """`coverage_warnings` of an area light: surfaces that differ, and pixels the soft truth
    estimates where the proxy's raster decided nothing (outside its cone, facing away
    from its centroid): they are left out of the metrics."""
    out = surface_warnings(scene, truth_gb, raster)
    truth_has = truth.evaluated & (truth_gb.shape_id == raster.gbuffer.shape_id)
    missing = truth_has & ~np.isfinite(raster.visibility)
    if missing.sum() > COVERAGE_WARN_FRACTION * max(int(truth_has.sum()), 1):
        codes, counts = np.unique(raster.state[missing], return_counts=True)
        said = ", ".join(f"{STATE_NAMES.get(int(c), int(c))} {int(n)}" for c, n in zip(codes, counts))
        out.append(f"{scene.path}: the proxy's raster decided no light state on {int(missing.sum())} of "
                   f"{int(truth_has.sum())} pixels the soft truth estimates (raster: {said}); "
                   "the metrics leave them out")
    return out


#: State names of an area light's truth (code 4 is its umbra; code 0 also covers the emitter's own pixels).
SOFT_STATE_NAMES = {**STATE_NAMES, SHADOWED: "umbra", 0: "background or emitter"}


@dataclass
class SoftRun:
    """One area-light comparison: its record (the `compare --json` object), the truth
    estimates (`truth`, and `truth_b` for the noise floor), the proxy the raster drew, the
    soft metrics' per-pixel images and the warnings (one line each)."""

    scene: Scene
    view: View
    light: Light
    proxy: Light
    config: ShadowConfig
    light_model: str
    truth_config: object
    truth_gb: GBuffer
    truth: SoftLightTruth
    truth_b: SoftLightTruth
    raster: ShadowRaster
    info: TruthInfo
    record: dict
    pixel_images: dict
    warnings: list[str] = field(default_factory=list)

    def draw(self, out_dir: Path) -> list[Path]:
        return images.draw_soft_images(out_dir, self.truth_gb, self.truth, self.raster, self.pixel_images,
                                       light=self.proxy, emitter_shape=self.light.emitter.shape_id)


def run_soft(scene: Scene, view: View, light: Light, config: ShadowConfig, *, sensor: int,
             store: ReferenceStore | None, use_cache: bool = True, gl=None, light_model: str = DEFAULT_LIGHT_MODEL,
             truth_config=None, timing_frames: int = TIMING_FRAMES) -> SoftRun:
    """The shadow kind's composition for an area light (see the section comment above):
    the proxy (`raster_light`; a method that does not apply to its kind is an InputError
    before anything is traced), the two truth estimates (`soft_truth`), the raster
    (`soft_raster`), the soft metrics and the record."""
    truth_config = truth_config if truth_config is not None else AreaTruthConfig()
    proxy = raster_light(scene, light, light_model)
    require_proxy_applicable(config.method, light, proxy, "config.method")
    require_technique(config)
    truth_gb, truth, truth_b, info, key_b = soft_truth(scene, view, light, truth_config, store=store,
                                                       use_cache=use_cache)
    raster = soft_raster(scene, view, light, proxy, config, gl, timing_frames=timing_frames)
    record, pixel_images = soft_record(scene, sensor, view, light, proxy, config, light_model, truth_config, truth_gb,
                                       truth, truth_b, raster, info, key_b)
    warnings = ([info.warning] if info.warning else []) + soft_coverage_warnings(scene, truth_gb, truth, raster)
    warnings += score_warnings(scene, view, light, truth_gb, truth.state, truth.evaluated,
                               record["metrics"]["soft_evaluated_pixels"], states="lit, umbra or penumbra",
                               state_names=SOFT_STATE_NAMES, ssim_key="soft_ssim")
    record["warnings"] = list(warnings)
    return SoftRun(scene, view, light, proxy, config, light_model, truth_config, truth_gb, truth, truth_b, raster, info,
                   record, pixel_images, warnings)
