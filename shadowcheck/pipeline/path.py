"""A shadow-map comparison along a camera path: every frame scored as `run_shadow` scores
one (the same truth entries, raster and record pieces), plus the flicker of the
technique at fixed world points (`metrics.flicker`).

Per frame f (its view from `path_file.CameraPath.views`):

1. truth: `truth_cache.shadow_truth` (one reference-store entry per frame's view, so a
   second run of the path traces nothing);
2. raster: the technique on the frame's own G-buffer, scored with
   `shadow.result_record` (the frame's metrics, texel utilisation and seams included);
3. the technique at the flicker points: the same maps of frame f (fitted to frame f's
   view, drawn once) looked up at the reference frame's visible surface points (frame
   0's truth G-buffer, lit or shadowed there) by a second resolve pass
   (`techniques.base.Lookup`); a point
   frame f does not see (`flicker.visible_in` against its truth depth) is skipped there
   and counted.

Each frame's raster (both resolves) is timed as `compare` times one: one warm-up draw,
then the median of `timing_frames` draws (`pipeline.frames`); the frame's `timing` has
the median, min and max, the path's `raster_s` is the sum of the frames' medians.

One GL context and one `RasterScene` serve the whole path. A static scene is assumed
(the light does not move): the truth at a fixed point is then the same in every frame.
"""

from __future__ import annotations

import statistics
import time
from dataclasses import dataclass, field, replace

import numpy as np

from shadowcheck.catalogue import ShadowConfig, require_applicable
from shadowcheck.errors import InputError
from shadowcheck.jsonio import finite
from shadowcheck.metrics.flicker import flicker_metrics, visible_in
from shadowcheck.model.buffers import LIT, SHADOWED, GBuffer, LightTruth
from shadowcheck.model.options import TIMING_FRAMES
from shadowcheck.model.scene import Light, Scene, View
from shadowcheck.pipeline.frames import timed_frames
from shadowcheck.pipeline.path_file import CameraPath
from shadowcheck.pipeline.path_images import draw_path_images, flipbook_frame
from shadowcheck.pipeline.reference_store import ReferenceStore
from shadowcheck.pipeline.shadow import coverage_warnings, result_record, run_header
from shadowcheck.pipeline.truth_cache import TruthInfo, shadow_truth
from shadowcheck.provenance import machine, package_versions

#: The record's per-frame keys copied from each frame's `result_record`.
FRAME_KEYS = ("metrics", "alignment", "truth_key")


def point_gbuffer(gb: GBuffer, points: np.ndarray) -> GBuffer:
    """The G-buffer `gb` with only the pixels `points` (H, W bool) covered: the fixed
    world points as receivers (background everywhere else)."""
    keep = points[..., None]
    return GBuffer(depth=np.where(points, gb.depth, np.inf).astype(np.float32),
                   position=np.where(keep, gb.position, np.nan).astype(np.float32),
                   normal=np.where(keep, gb.normal, 0.0).astype(np.float32),
                   shape_id=np.where(points, gb.shape_id, -1).astype(np.int32))


def flicker_points(truth_gb: GBuffer, truth_light: LightTruth) -> np.ndarray:
    """(H, W) bool: the reference frame's pixels whose surface point the truth calls lit
    or shadowed (the points the flicker is measured at)."""
    return (truth_gb.shape_id >= 0) & ((truth_light.state == LIT) | (truth_light.state == SHADOWED))


@dataclass
class PathRun:
    """A path's record (the `compare --path --json` object), the reference frame's
    buffers, per-frame truth and raster images for the report, and warnings."""

    scene: Scene
    light: Light
    config: ShadowConfig
    views: list
    record: dict
    points: np.ndarray  # (H, W) bool: the flicker points on the reference frame
    point_images: dict  # "toggles", "temporal_std": (H, W) on the reference frame (nan off the points)
    frames: list = field(default_factory=list)  # per frame: its flip-book image (truth | raster | error), when kept
    warnings: list[str] = field(default_factory=list)

    @property
    def info(self) -> TruthInfo:
        """The path's truth as one TruthInfo: cached when every frame's was, seconds summed."""
        t = self.record["timing"]
        return TruthInfo(bool(t["truth_cached"]), float(t["truth_s"]), "")

    def draw(self, out_dir):
        return draw_path_images(out_dir, self)


def frame_summary(path: CameraPath, f: int) -> dict:
    origin, target, up, fov = path.camera(f)
    return {"frame": f, "origin": [float(x) for x in origin], "target": [float(x) for x in target],
            "up": [float(x) for x in up], "fov": fov}


def run_path(scene: Scene, base_view: View, light: Light, config: ShadowConfig, path: CameraPath, *, sensor: int,
             store: ReferenceStore | None, use_cache: bool = True, gl=None, keep_frames: bool = False,
             timing_frames: int = TIMING_FRAMES) -> PathRun:
    """Score `config` along `path` (module docstring). base_view: the sensor as `select`
    returns it (film size and clip planes). keep_frames: keep every frame's flip-book image
    (truth | raster | error, small RGB; not the buffers). A method that does not apply to
    the light, an area light or a non-perspective sensor is an InputError before anything
    is traced."""
    from shadowcheck.raster.context import gl_context  # moderngl: only where a raster is drawn
    from shadowcheck.raster.gbuffer import RasterScene
    from shadowcheck.raster.shadows import ShadowRenderer
    from shadowcheck.raster.techniques.base import Lookup

    if light.kind == "area":
        raise InputError(f"{path.path}: camera paths take point, spot and directional lights (light {light.index} "
                         "is an area light)")
    require_applicable(config.method, light, "config.method")
    views = path.views(scene, base_view)
    if gl is None:
        with gl_context() as own:
            return run_path(scene, base_view, light, config, path, sensor=sensor, store=store, use_cache=use_cache,
                            gl=own, keep_frames=keep_frames, timing_frames=timing_frames)
    start = time.perf_counter()
    frames, warnings, kept = [], [], []
    values = []  # per frame: visibility at the flicker points (nan: hidden or not evaluated)
    truth_s, raster_s, cached = 0.0, 0.0, True
    points = ref_gb = positions = None
    with RasterScene(gl, scene) as rs:
        renderer = ShadowRenderer(rs)
        for f, view in enumerate(views):
            truth_gb, truth_light, info = shadow_truth(scene, view, light, store=store, use_cache=use_cache)
            if info.warning:
                warnings.append(f"frame {f}: {info.warning}")
            if points is None:  # the reference frame: its visible, lit or shadowed surface points
                points = flicker_points(truth_gb, truth_light)
                ref_gb = point_gbuffer(truth_gb, points)
                positions = truth_gb.position[points].astype(np.float64)
            lookups = []  # per draw: the same maps (one shadow pass) looked up at the fixed points

            def draw():
                lookups.append(Lookup(ref_gb))
                return renderer.shadow(view, light, config, lookups=[lookups[-1]])

            raster = timed_frames(draw, timing_frames)
            at_points = lookups[-1]
            flicker_s = statistics.median(lk.seconds for lk in lookups[1:])  # the warm-up draw left out
            record, _ = result_record(scene, sensor, view, light, config, truth_gb, truth_light, raster, info)
            warnings += [f"frame {f}: {w}" for w in coverage_warnings(scene, truth_gb, truth_light, raster)]
            seen = visible_in(view, truth_gb.depth, positions)
            v = at_points.visibility[points].astype(np.float64)
            values.append(np.where(seen, v, np.nan))
            truth_s += info.seconds
            cached &= info.cached
            raster_s += raster.frame_times.raster_s + flicker_s
            t = record["timing"]
            frames.append({**frame_summary(path, f), **{k: record[k] for k in FRAME_KEYS},
                           "texel_utilisation": record["shadow_maps"]["texel_utilisation"],
                           "flicker_points_visible": int(seen.sum()), "flicker_points_hidden": int((~seen).sum()),
                           "timing": {"truth_s": info.seconds, "truth_cached": info.cached,
                                      **{k: t[k] for k in ("raster_s", "raster_s_min", "raster_s_max", "frames")},
                                      "flicker_raster_s": flicker_s}})
            if keep_frames:
                kept.append(flipbook_frame(light, truth_gb, truth_light, raster))
            device, timer = raster.device, raster.timer
    seconds = time.perf_counter() - start
    flicker, per_point = flicker_metrics(np.stack(values))
    n_points = int(points.sum())
    hidden = int(sum(fr["flicker_points_hidden"] for fr in frames))
    if n_points == 0:
        warnings.append(f"{path.path}: the reference frame sees no lit or shadowed surface: the flicker metrics are null")
    elif flicker["flicker_pairs"] == 0:
        warnings.append(f"{path.path}: no point is visible in two consecutive frames ({len(views)} frames): "
                        "the flicker metrics are null")

    def frame_stat(name, fn):
        vals = [fr["metrics"].get(name) for fr in frames]
        vals = [x for x in vals if x is not None]
        return float(fn(vals)) if vals else None

    metrics = {
        **{k: flicker[k] for k in ("flicker_toggle_rate", "flicker_mean_abs_delta", "flicker_temporal_std")},
        "flicker_points": n_points,
        "flicker_pairs": flicker["flicker_pairs"],
        "flicker_hidden_fraction": hidden / (n_points * len(views)) if n_points else None,
        "frame_misclassified_fraction_mean": frame_stat("misclassified_fraction", np.mean),
        "frame_misclassified_fraction_max": frame_stat("misclassified_fraction", np.max),
        "frame_visibility_mae_mean": frame_stat("visibility_mae", np.mean),
        "frame_texel_utilisation_mean": frame_stat("texel_utilisation", np.mean),
    }
    record = {
        **run_header(scene, sensor, views[0], light),
        "config": config.as_dict(),
        "path": path.summary(),
        "reference_frame": 0,
        "metrics": metrics,
        "frames": frames,
        "timing": {"truth_s": truth_s, "truth_cached": cached, "raster_s": raster_s, "frames": int(timing_frames),
                   "path_s": seconds,
                   "frames_per_second": len(views) / seconds if seconds > 0 else None, "timer": timer,
                   "device": device},
        "machine": machine(),
        "versions": package_versions(),
        "warnings": list(warnings),
    }
    h, w = points.shape
    images = {}
    for name, arr in per_point.items():
        img = np.full((h, w), np.nan)
        img[points] = arr
        images[name] = img
    return PathRun(scene, light, config, views, finite(record), points, images, kept, warnings)


def static_path(path: CameraPath) -> CameraPath:
    """The same path with every frame at its first keyframe (a camera that does not move)."""
    first = path.keyframes[0]
    return replace(path, keyframes=(replace(first, frame=None),), at=(0,))
