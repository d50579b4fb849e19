"""Run kinds of a sweep: what one run of a kind computes, and its row.

"shadow" (shadow maps, through `shadowcheck.pipeline.shadow`) and "ao" (SSAO, through
`shadowcheck.pipeline.ao`). A kind is found again in worker processes by its `ref`
("module:attribute"), so tasks stay picklable dicts.
"""

from __future__ import annotations

import importlib

from shadowcheck.catalogue import ShadowConfig
from shadowcheck.pipeline import ao as ao_run
from shadowcheck.pipeline import shadow as compare
from shadowcheck.pipeline.outputs import run_files
from shadowcheck.pipeline.reference_store import entry_key
from shadowcheck.pipeline.truth_cache import join_warnings
from shadowcheck.sweep.grid import expand_grid
from shadowcheck.sweep.runs import Run


class RunKind:
    """What a kind of run is (subclass it; `ref` must import back to the instance).

    Driver side: parse(section, where) -> list of config dicts; uses_light;
    truth_key(scene, view, light, config) -> str; command(run) -> str.
    Worker side: truth(scene, view, light, config, store) -> truth_cache.TruthInfo;
    run(scene, sensor, view, light, config, store, gl, images=True) -> (record, {file name: bytes}, warning)
    (the kind's pipeline composition and `pipeline.outputs.run_files`; images=False: only result.json);
    optional warmup_key(payload) / warmup(scene, view, light, config, gl): an untimed
    render the first time a worker meets a key, so that timings are of a warm
    context (shader compilation and first allocations are not measured).
    """

    name = ""
    ref = ""  # "module:attribute" of the instance, for worker processes
    uses_light = True

    def parse(self, section: dict, where: str) -> list[dict]:
        raise NotImplementedError

    def truth_key(self, scene, view, light, config) -> str:
        raise NotImplementedError

    def truth(self, scene, view, light, config, store):
        raise NotImplementedError

    def run(self, scene, sensor, view, light, config, store, gl, *, images: bool = True):
        raise NotImplementedError

    def command(self, run: Run) -> str:
        raise NotImplementedError


class ShadowKind(RunKind):
    """Shadow maps, through `pipeline.shadow.run_shadow`.

    A configuration is the shadow-map options, plus for area lights `light_model` and the
    area-light truth's `light_samples`, `light_seed`, `light_target_stderr` (the same
    [shadow] section: `pipeline.shadow.AREA_EXTRA_OPTIONS`). Those four are kept in a
    configuration only where they differ from their defaults, so a sweep that does not
    name them plans exactly the runs (and run ids) it always did; other lights ignore them.
    An area light's truth key is its first truth estimate's (seed light_seed); `truth`
    traces both estimates (the second, seed light_seed + 1, is the noise floor's)."""

    name = "shadow"
    ref = "shadowcheck.sweep.run_kinds:SHADOW"
    uses_light = True

    def parse(self, section, where):
        return expand_grid(section, where, self.normalise)

    @staticmethod
    def normalise(values, where):
        """The canonical config dict: every shadow-map option, and the area-light options that
        are not at their defaults (errors name the TOML key)."""
        from shadowcheck.model.options import Spelling

        clean = compare.AREA_RUN_OPTIONS.validate(values, Spelling.toml(where))
        extra = {o.name for o in compare.AREA_EXTRA_OPTIONS if clean[o.name] != o.default}
        return {k: v for k, v in clean.items() if k in ShadowConfig.schema or k in extra}

    @staticmethod
    def _configs(config):
        """(ShadowConfig, light_model, AreaTruthConfig) of a canonical config dict."""
        return compare.area_run_configs(config)

    def truth_key(self, scene, view, light, config):
        if light.kind == "area":
            return entry_key(scene.content_hash, view, light, area=self._configs(config)[2].as_dict())[0]
        return entry_key(scene.content_hash, view, light)[0]

    def truth(self, scene, view, light, config, store):
        if light.kind == "area":
            return compare.soft_truth(scene, view, light, self._configs(config)[2], store=store)[3]
        _, _, info = compare.shadow_truth(scene, view, light, store=store)
        return info

    # Options that do not change what GL objects a raster creates (no warm-up of their own).
    _NO_WARMUP = ("bias_constant", "bias_slope", "bias_world", "bias_normal", "split_lambda", "lispsm_n")

    def warmup_key(self, payload):
        return (payload["scene_path"], payload["width"], payload["height"],
                tuple(sorted((k, v) for k, v in payload["config"].items() if k not in self._NO_WARMUP)))

    def warmup(self, scene, view, light, config, gl):
        shadow, light_model, _ = self._configs(config)
        if light.kind == "area":
            compare.soft_raster(scene, view, light, compare.raster_light(scene, light, light_model), shadow, gl)
        else:
            compare.shadow_raster(scene, view, light, shadow, gl)

    def run(self, scene, sensor, view, light, config, store, gl, *, images=True):
        shadow, light_model, truth = self._configs(config)
        run = compare.run_shadow(scene, view, light, shadow, sensor=sensor, store=store, gl=gl, light_model=light_model,
                                 area_truth_config=truth)
        return run.record, run_files(run, images=images), join_warnings(*run.warnings)

    def command(self, run):
        from shadowcheck.model.options import reproduce_command

        # the area-light options appear only when the configuration holds them (not at their defaults)
        return reproduce_command("compare", run.scene, compare.AREA_RUN_OPTIONS, run.config, sensor=run.sensor,
                                 light=run.light, width=run.width, height=run.height, scene_params=run.params)


SHADOW = ShadowKind()


class AOKind(RunKind):
    """SSAO against ray-traced AO, through `pipeline.ao.run_ao`. A configuration is
    the SSAO options plus the truth's `truth_samples` and `seed` (the `ao`
    command's options); the truth radius is the SSAO radius. No light: rows have
    "light": null."""

    name = "ao"
    ref = "shadowcheck.sweep.run_kinds:AO"
    uses_light = False

    def parse(self, section, where):
        return expand_grid(section, where, self.normalise)

    def normalise(self, values, where):
        from shadowcheck.model.options import Spelling, ao_run_configs

        return ao_run_configs(values, Spelling.toml(where))[2]

    @staticmethod
    def _configs(config):
        from shadowcheck.model.options import ao_run_configs

        return ao_run_configs(config)[:2]

    def truth_key(self, scene, view, light, config):
        return entry_key(scene.content_hash, view, None, ao=self._configs(config)[1].as_dict())[0]

    def truth(self, scene, view, light, config, store):
        _, _, info = ao_run.ao_truth(scene, view, self._configs(config)[1], store=store)
        return info

    def warmup_key(self, payload):
        c = payload["config"]
        return (payload["scene_path"], payload["width"], payload["height"], c["method"], c["samples"], c["blur"])

    def warmup(self, scene, view, light, config, gl):
        ao_run.ao_raster(scene, view, self._configs(config)[0], gl)

    def run(self, scene, sensor, view, light, config, store, gl, *, images=True):
        ssao, truth = self._configs(config)
        run = ao_run.run_ao(scene, view, ssao, truth, sensor=sensor, store=store, gl=gl)
        return run.record, run_files(run, images=images), join_warnings(*run.warnings)

    def command(self, run):
        from shadowcheck.model.options import AO_RUN_OPTIONS, reproduce_command

        return reproduce_command("ao", run.scene, AO_RUN_OPTIONS, run.config, sensor=run.sensor, width=run.width,
                                 height=run.height, scene_params=run.params)


AO = AOKind()
_KINDS: dict[str, RunKind] = {SHADOW.name: SHADOW, AO.name: AO}

from shadowcheck.sweep.path_kind import PATH  # noqa: E402  (issue 19: [path] sections, camera paths)

_KINDS[PATH.name] = PATH


def register_kind(kind: RunKind) -> None:
    _KINDS[kind.name] = kind


def available_kinds() -> dict[str, RunKind]:
    """The registered kinds: "shadow", "ao" and any added with `register_kind`."""
    return dict(_KINDS)


def _resolve(ref: str):
    module, _, attr = ref.partition(":")
    obj = importlib.import_module(module)
    for part in attr.split("."):
        obj = getattr(obj, part)
    return obj
