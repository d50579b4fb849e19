"""The truth step every run kind shares: read the entry from the reference store,
else trace it and store it.

`cached_truth` is the one place that talks to the store for a run: `shadow_truth`
(one view and hard light), `area_truth` (one view, area light and AreaTruthConfig),
`ao_truth` (one view and AO options) and `view_truth` (the `truth` command: every
light of a view, and AO when asked) go through it. A store
that cannot be written (read-only, full) costs the cache, not the run: the run
goes on with the traced truth and says so in its warning.

`Tracer` holds the one Mitsuba scene and G-buffer of a view, made on first use,
so that several entries of one view (the `truth` command's lights) trace the
G-buffer once, and an entry found in the store traces nothing.
"""

from __future__ import annotations

import contextlib
import dataclasses
import time
from dataclasses import dataclass
from typing import Callable

from shadowcheck.model.buffers import AOTruth, GBuffer, LightTruth, SoftLightTruth, Truth
from shadowcheck.model.options import AreaTruthConfig
from shadowcheck.model.scene import Light, Scene, View
from shadowcheck.pipeline.reference_store import ReferenceStore, entry_key


@dataclass
class TruthInfo:
    cached: bool
    seconds: float  # spent computing truth in this run (0 when read from the store)
    key: str
    warning: str | None = None


def join_warnings(*warnings: str | None) -> str | None:
    """One line of the warnings that are set ("; " between them), None when none is."""
    said = [w for w in warnings if w]
    return "; ".join(said) if said else None


class Tracer:
    """The truth renderer of one view, made when first needed: a `TruthScene` and the view's G-buffer.

    Use as a context manager (it releases the Mitsuba scene)."""

    def __init__(self, scene: Scene, view: View):
        self.scene, self.view = scene, view
        self._stack = contextlib.ExitStack()
        self._ts = None
        self._gbuffer: GBuffer | None = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False

    def close(self) -> None:
        self._stack.close()
        self._ts = None

    @property
    def traced_gbuffer(self) -> GBuffer | None:
        """The G-buffer if this tracer traced it (None: nothing was traced)."""
        return self._gbuffer

    def _truth_scene(self):
        if self._ts is None:
            from shadowcheck.truth.trace import TruthScene  # mitsuba/drjit: only where truth is traced

            self._ts = self._stack.enter_context(TruthScene(self.scene))
        return self._ts

    def gbuffer(self) -> GBuffer:
        if self._gbuffer is None:
            self._gbuffer = self._truth_scene().gbuffer(self.view)
        return self._gbuffer

    def light(self, light: Light) -> LightTruth:
        gb = self.gbuffer()
        return self._truth_scene().light(gb, light)

    def area_light(self, light: Light, config, progress: Callable[[int, int], None] | None = None) -> SoftLightTruth:
        """The soft-shadow truth of an area light with an AreaTruthConfig (`TruthScene.area_light`);
        progress(done_pixels, total_pixels) after each chunk."""
        gb = self.gbuffer()
        return self._truth_scene().area_light(gb, light, samples=config.light_samples, seed=config.light_seed,
                                              target_stderr=config.light_target_stderr, progress=progress)

    def ao(self, config) -> AOTruth:
        """The AO truth of an AOTruthConfig: its fixed sample count, or (samples None) as many
        as reach the default target standard error (`truth.ao_target.trace_ao_to_target`)."""
        gb = self.gbuffer()
        if config.samples is None:
            from shadowcheck.truth.ao_target import trace_ao_to_target

            return trace_ao_to_target(self._truth_scene(), gb, radius=config.radius, seed=config.seed)
        return self._truth_scene().ao(gb, radius=config.radius, samples=config.samples, seed=config.seed)


def cached_truth(store: ReferenceStore | None, key: str, spec: dict, scene: Scene, *, use_cache: bool,
                 usable: Callable[[Truth], bool], trace: Callable[[], Truth]) -> tuple[Truth, TruthInfo]:
    """The truth entry `key` (content address `spec`): from the store when it holds a
    usable one (and use_cache), else `trace()`d and stored.

    usable(truth): whether a stored entry holds what the caller needs. trace(): the
    truth to compute (its wall time becomes the entry's and the info's seconds).
    The info's warning says why a stored entry was not used (damaged) and when the
    computed one could not be stored (OSError: the run goes on without the cache).
    """
    warning = None
    if store is not None and use_cache:
        found = store.get(key)
        warning = found.warning
        if found.truth is not None and usable(found.truth):
            return found.truth, TruthInfo(True, 0.0, key, warning)
    start = time.perf_counter()
    truth = trace()
    seconds = time.perf_counter() - start
    truth = dataclasses.replace(truth, seconds=seconds)
    if store is not None:
        try:
            store.put(key, truth, spec, {"scene": scene.path})
        except OSError as exc:  # a read-only or full store costs the cache, not the run
            warning = join_warnings(warning, f"could not store the truth in {store.root} ({exc.strerror or exc})")
    return truth, TruthInfo(False, seconds, key, warning)


@contextlib.contextmanager
def _tracer(scene: Scene, view: View, tracer: Tracer | None):
    if tracer is not None:
        yield tracer
    else:
        with Tracer(scene, view) as own:
            yield own


def shadow_truth(scene: Scene, view: View, light: Light, *, store: ReferenceStore | None, use_cache: bool = True,
                 tracer: Tracer | None = None) -> tuple[GBuffer, LightTruth, TruthInfo]:
    """G-buffer and light truth of one (scene, view, light): the entry
    `entry_key(scene_hash, view, light)` holds exactly these two."""
    key, spec = entry_key(scene.content_hash, view, light)
    with _tracer(scene, view, tracer) as tr:
        truth, info = cached_truth(
            store, key, spec, scene, use_cache=use_cache, usable=lambda t: light.index in t.lights,
            trace=lambda: Truth(gbuffer=tr.gbuffer(), lights={light.index: tr.light(light)}))
    return truth.gbuffer, truth.lights[light.index], info


def area_truth(scene: Scene, view: View, light: Light, config, *, store: ReferenceStore | None, use_cache: bool = True,
               tracer: Tracer | None = None,
               progress: Callable[[int, int], None] | None = None) -> tuple[GBuffer, SoftLightTruth, TruthInfo]:
    """G-buffer and soft-shadow truth of one (scene, view, area light, AreaTruthConfig): the entry
    `entry_key(scene_hash, view, light, area=config.as_dict())` holds exactly these two.
    progress(done_pixels, total_pixels): called while the truth is traced (not when it is read)."""
    if light.kind != "area":
        raise ValueError(f"light {light.index} ({light.name}) is a {light.kind} light: its truth is shadow_truth")
    key, spec = entry_key(scene.content_hash, view, light, area=config.as_dict())
    with _tracer(scene, view, tracer) as tr:
        truth, info = cached_truth(
            store, key, spec, scene, use_cache=use_cache,
            usable=lambda t: isinstance(t.lights.get(light.index), SoftLightTruth),
            trace=lambda: Truth(gbuffer=tr.gbuffer(), lights={light.index: tr.area_light(light, config, progress)}))
    return truth.gbuffer, truth.lights[light.index], info


def ao_truth(scene: Scene, view: View, config, *, store: ReferenceStore | None, use_cache: bool = True,
             tracer: Tracer | None = None) -> tuple[GBuffer, AOTruth, TruthInfo]:
    """G-buffer and AO truth of one (scene, view, AO options: an AOTruthConfig): the
    entry `entry_key(scene_hash, view, None, ao=config.as_dict())` holds these two."""
    key, spec = entry_key(scene.content_hash, view, None, ao=config.as_dict())
    with _tracer(scene, view, tracer) as tr:
        truth, info = cached_truth(
            store, key, spec, scene, use_cache=use_cache, usable=lambda t: t.ao is not None,
            trace=lambda: Truth(gbuffer=tr.gbuffer(), lights={}, ao=tr.ao(config)))
    return truth.gbuffer, truth.ao, info


def view_truth(scene: Scene, view: View, *, store: ReferenceStore | None, use_cache: bool = True,
               ao=None, area=None,
               progress: Callable[[Light, int, int], None] | None = None) -> tuple[Truth, list[TruthInfo]]:
    """Every light of one view (and AO with the AOTruthConfig `ao`), the `truth` command's file.

    Area lights get their soft-shadow truth with the AreaTruthConfig `area` (None: the
    defaults); progress(light, done_pixels, total_pixels) while one is traced.

    Stored as the other commands store them: one entry per (view, light), as
    `compare` reads it, and one per (view, AO options), as `ao` reads it; each is
    read from the store when there, so a `truth` after a `compare` traces only
    what is new and a `compare` after a `truth` traces nothing. The G-buffer is
    traced at most once; it is the one traced here if anything was, else the
    first stored entry's (tracing is deterministic: the entries of one view hold
    the same G-buffer). A view with no light and no AO traces only its G-buffer,
    which is not stored (no command reads a G-buffer alone). Truth.seconds is the
    time spent tracing in this call.
    """
    infos: list[TruthInfo] = []
    lights: dict[int, LightTruth | SoftLightTruth] = {}
    first_gb = None
    ao_result = None
    if area is None:
        area = AreaTruthConfig()
    with Tracer(scene, view) as tr:
        for light in scene.lights:
            if light.kind == "area":
                report = None if progress is None else (lambda done, total, light=light: progress(light, done, total))
                gb, lights[light.index], info = area_truth(scene, view, light, area, store=store, use_cache=use_cache,
                                                           tracer=tr, progress=report)
            else:
                gb, lights[light.index], info = shadow_truth(scene, view, light, store=store, use_cache=use_cache,
                                                             tracer=tr)
            first_gb = first_gb if first_gb is not None else gb
            infos.append(info)
        if ao is not None:
            gb, ao_result, info = ao_truth(scene, view, ao, store=store, use_cache=use_cache, tracer=tr)
            first_gb = first_gb if first_gb is not None else gb
            infos.append(info)
        if first_gb is None:
            start = time.perf_counter()
            tr.gbuffer()
            infos.append(TruthInfo(False, time.perf_counter() - start, ""))
        gbuffer = tr.traced_gbuffer if tr.traced_gbuffer is not None else first_gb
    seconds = float(sum(i.seconds for i in infos))
    return Truth(gbuffer=gbuffer, lights=lights, ao=ao_result, seconds=seconds), infos
