"""The "path" run kind of a sweep: a [path] section runs shadow-map configurations along a
camera path (`pipeline.path.run_path`), one row per (scene, sensor, light, configuration).

```toml
[path]
path = "dolly.toml"                     # the camera path file, relative to the sweep file (a list: one axis)
method = "pssm"
cascade_fit = ["tight", "sphere"]       # any shadow-map option, as in [shadow]
snap_texels = [false, true]
```

A row's metrics are the path metrics (docs/metrics.md, kind "path": the flicker and the
per-frame error summary); its Pareto fronts are time vs toggle rate and time vs the mean
per-frame misclassified fraction (`sweep.pareto.FRONTS`). Registered in
`sweep.run_kinds` (this module does not import it: no cycle).
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

from shadowcheck.errors import InputError
from shadowcheck.files import display_path
from shadowcheck.pipeline import shadow as compare
from shadowcheck.pipeline.outputs import run_files
from shadowcheck.pipeline.path import run_path
from shadowcheck.pipeline.path_file import read_path
from shadowcheck.pipeline.reference_store import entry_key
from shadowcheck.pipeline.truth_cache import TruthInfo, join_warnings, shadow_truth
from shadowcheck.sweep.grid import expand_grid


def _sweep_folder(where: str) -> Path:
    """The sweep file's folder from a section's `where` ("FILE: [path]")."""
    file = where.rsplit(": [", 1)[0]
    return Path(file).absolute().parent


class PathKind:
    """Shadow maps along a camera path (see the module docstring); the `RunKind` interface
    of `sweep.run_kinds`."""

    name = "path"
    ref = "shadowcheck.sweep.path_kind:PATH"
    uses_light = True

    def parse(self, section: dict, where: str) -> list[dict]:
        if "path" not in section:
            raise InputError(f"{where} path: missing (a camera path file, relative to the sweep file)")
        base = _sweep_folder(where)
        return expand_grid(section, where, lambda values, w: self.normalise(values, w, base))

    @staticmethod
    def normalise(values: dict, where: str, base: Path | None = None) -> dict:
        """Every shadow-map option (validated as [shadow] validates them) and `path`, the
        camera path file's absolute path (read and validated now)."""
        from shadowcheck.model.options import Spelling

        values = dict(values)
        text = values.pop("path", None)
        if not isinstance(text, str) or not text:
            raise InputError(f"{where} path: must be a camera path file (a string)")
        p = Path(text) if Path(text).is_absolute() else (base or Path.cwd()) / text
        read_path(str(p))
        clean = compare.ShadowConfig.schema.validate(values, Spelling.toml(where))
        return {**clean, "path": str(p.resolve())}

    @staticmethod
    def _parts(config: dict):
        shadow = {k: v for k, v in config.items() if k != "path"}
        return compare.ShadowConfig.from_dict(shadow), read_path(config["path"])

    def _views(self, scene, view, config):
        return self._parts(config)[1].views(scene, view)

    def truth_key(self, scene, view, light, config) -> str:
        """One key for the path's entries: a hash of every frame's truth key."""
        keys = [entry_key(scene.content_hash, v, light)[0] for v in self._views(scene, view, config)]
        return "path-" + hashlib.sha256(json.dumps(keys).encode()).hexdigest()[:32]

    def truth(self, scene, view, light, config, store):
        seconds, cached, warnings = 0.0, True, []
        for v in self._views(scene, view, config):
            _, _, info = shadow_truth(scene, v, light, store=store)
            seconds += info.seconds
            cached &= info.cached
            warnings.append(info.warning)
        return TruthInfo(cached, seconds, self.truth_key(scene, view, light, config), join_warnings(*warnings))

    def run(self, scene, sensor, view, light, config, store, gl, *, images: bool = True):
        shadow, path = self._parts(config)
        run = run_path(scene, view, light, shadow, path, sensor=sensor, store=store, gl=gl, keep_frames=images)
        return run.record, run_files(run, images=images), join_warnings(*run.warnings)

    def command(self, run) -> str:
        import shlex

        from shadowcheck.model.options import reproduce_command

        shadow = {k: v for k, v in run.config.items() if k != "path"}
        params = {"scene_params": run.params} if getattr(run, "params", None) is not None else {}  # -D / -a
        text = reproduce_command("compare", run.scene, compare.ShadowConfig.schema, shadow, sensor=run.sensor,
                                 light=run.light, width=run.width, height=run.height, **params)
        return text + " --path " + shlex.quote(display_path(run.config["path"]))


PATH = PathKind()
