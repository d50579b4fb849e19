"""`shadowcheck check`: regression thresholds on compare results, for CI.

Thresholds live in shadowcheck.toml (or [tool.shadowcheck] of pyproject.toml);
docs/ci.md is the reference of the schema. In short::

    reference = "reference"            # reference store, relative to this file

    [defaults]                         # merged into every [[check]] (optional;
    width = 256                        # config: the keys each check's kind knows)
    height = 192
    thresholds = ["alignment.mismatch_fraction <= 0.001"]

    [[check]]
    name = "spot-uniform-1024"         # optional; unique; default from scene/light/method
    scene = "scenes/spot_box_sphere.xml"
    sensor = 0                         # default 0
    light = 0                          # default 0
    config = { method = "uniform", resolution = 1024 }   # ShadowConfig fields
    thresholds = ["misclassified_fraction <= 0.01", "ssim >= 0.97", "acne == 0"]

Each threshold is `METRIC OP NUMBER` with OP one of <= < >= > ==; METRIC is a
name of the metric table (`shadowcheck.metrics.names`) for the check's kind: a
key of the record's "metrics" or a dotted path (alignment.*, timing.*, truth.*).
Everything is validated before anything is rendered: a bad file is an
InputError naming the file and field (exit 2). Checks run through the
pipeline's one composition per kind (`run_shadow`, `run_ao`) with the reference
store, so the truth is read from the store when nothing changed and traced (and
stored) on a miss.
"""

from __future__ import annotations

import contextlib
import functools
import math
import os
import re
import shlex
import tempfile
import time
from pathlib import Path

from shadowcheck.check.engine import ENGINE_CONFIG, ENGINE_KEYS, engine_command, engine_config, engine_entry, \
    engine_name, refuse_unmeasured, run_engine_check
from shadowcheck.check.model import (  # noqa: F401  (re-exported: the gate's data)
    OPERATORS, CheckConfig, CheckResult, CheckSpec, Outcome, Threshold,
)
from shadowcheck.check.output import (  # noqa: F401  (re-exported)
    append_step_summary, junit_xml, markdown, print_table, write_text,
)
from shadowcheck.console import make_console
from shadowcheck.errors import InputError
from shadowcheck.metrics import names as metric_names
from shadowcheck.model.options import VIEW_OPTIONS, ao_run_configs
from shadowcheck.model.scene_params import from_toml
from shadowcheck.model.scene_params import merged as merged_params
from shadowcheck.pipeline.ao import run_ao
from shadowcheck.pipeline.outputs import write_run
from shadowcheck.pipeline.path import run_path
from shadowcheck.pipeline.path_file import read_path
from shadowcheck.pipeline.reference_store import ReferenceStore
from shadowcheck.pipeline.results_folder import RUNS_DIR, ResultsFolder, check_folder_writable, check_target, writing
from shadowcheck.pipeline.shadow import AREA_RUN_OPTIONS, area_run_configs, run_shadow, select
from shadowcheck.report import build_report, render_run_page
from shadowcheck.report.viewmodel import command_for as report_command_for
from shadowcheck.files import check_out_folder, check_output_paths, display_path
from shadowcheck.sweep.executors import WorkerDied, WorkerProcess
from shadowcheck.sweep.run_kinds import SHADOW

# The metric table of shadowcheck.metrics.names per kind (keys of the record's "metrics", and dotted
# paths into the record such as alignment.mismatch_fraction).
KNOWN_METRICS = {kind: metric_names.names(kind) for kind in metric_names.KINDS}
SOFT_METRICS = frozenset(metric_names.names("soft"))
# Metric names a check of each kind may bound. A soft check is a "shadow" check on an area light, so a
# shadow check may bound the table's "shadow" and "soft" metrics (an area light's record has the soft
# ones; a hard light's has them too with a filtered technique, against its 0/1 truth). Which ones a
# record carries is known once the check ran: `evaluate` says why one is missing.
CHECK_METRICS = {"shadow": tuple(dict.fromkeys(KNOWN_METRICS["shadow"] + KNOWN_METRICS["soft"]
                                               + KNOWN_METRICS["volumes"])),  # volumes: a shadow-volume run's cost
                 "ao": KNOWN_METRICS["ao"],
                 "path": KNOWN_METRICS["path"]}  # a shadow check with `path = ...` bounds the path metrics (flicker)

CHECK_KEYS = ("name", "kind", "scene", "sensor", "light", "width", "height", "config", "thresholds", "defines",
              "search_path", "path", *ENGINE_KEYS)
DEFAULT_KEYS = ("kind", "scene", "sensor", "light", "width", "height", "config", "thresholds", "defines", "search_path")
TOP_KEYS = ("reference", "defaults", "check")

_THRESHOLD = re.compile(r"^\s*([A-Za-z_][A-Za-z0-9_.]*)\s*(<=|>=|==|<|>)\s*(\S+)\s*$")
_NAME = re.compile(r"[^A-Za-z0-9._-]+")
MAX_NAME = 200  # characters of a check name: runs/<name>/ must fit a file system's 255-byte names


# ---------------------------------------------------------------- configuration


def find_config(path=None, cwd=None) -> tuple[Path, dict]:
    """The thresholds file and its shadowcheck table.

    path None: ./shadowcheck.toml, else [tool.shadowcheck] of ./pyproject.toml.
    A file named pyproject.toml is always read through [tool.shadowcheck]."""
    cwd = Path(cwd or os.getcwd())
    if path is None:
        candidates = [cwd / "shadowcheck.toml"]
        if candidates[0].exists():
            path = candidates[0]
        elif (cwd / "pyproject.toml").exists() and "shadowcheck" in _read_toml(cwd / "pyproject.toml").get("tool", {}):
            path = cwd / "pyproject.toml"
        else:
            raise InputError(f"{cwd}: no shadowcheck.toml and no [tool.shadowcheck] in pyproject.toml (use --config FILE)")
    path = Path(path)
    if not path.is_absolute():
        path = cwd / path
    if not path.is_file():
        raise InputError(f"--config {path}: no such file")
    data = _read_toml(path)
    if path.name == "pyproject.toml":
        table = data.get("tool", {}).get("shadowcheck")
        if table is None:
            raise InputError(f"{path}: no [tool.shadowcheck] table")
        prefix = "tool.shadowcheck."
    else:
        table, prefix = data, ""
    if not isinstance(table, dict):
        raise InputError(f"{path}: {prefix or 'the file'} is not a table")
    table["__prefix__"] = prefix
    return path, table


def _read_toml(path: Path) -> dict:
    try:
        import tomllib
    except ModuleNotFoundError:  # Python 3.10
        import tomli as tomllib
    try:
        with open(path, "rb") as f:
            return tomllib.load(f)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{path}: malformed TOML ({exc})") from None
    except OSError as exc:
        raise InputError(f"{path}: unreadable ({exc.strerror or exc})") from None


def parse_threshold(text, where: str, kind: str = "shadow") -> Threshold:
    if not isinstance(text, str):
        raise InputError(f"{where}: {text!r} is not a string like \"ssim >= 0.97\"")
    m = _THRESHOLD.match(text)
    if not m:
        bad_op = re.match(r"^\s*[A-Za-z_][A-Za-z0-9_.]*\s*([^\sA-Za-z0-9_.]+)", text)
        if bad_op and bad_op.group(1) not in OPERATORS:
            raise InputError(f"{where}: {text!r}: unknown operator {bad_op.group(1)!r} (use one of {' '.join(OPERATORS)})")
        raise InputError(f"{where}: {text!r} is not 'METRIC OP NUMBER' (OP one of {' '.join(OPERATORS)})")
    metric, op, number = m.groups()
    known = CHECK_METRICS[kind]
    if metric not in known:
        raise InputError(f"{where}: unknown metric {metric!r} for a {kind} check (known: {', '.join(known)})")
    try:
        bound = float(number)
    except ValueError:
        raise InputError(f"{where}: {text!r}: {number!r} is not a number") from None
    if math.isnan(bound):
        raise InputError(f"{where}: {text!r}: the bound must not be nan")
    return Threshold(metric, op, bound, f"{metric} {op} {number}")


def _shadow_config(values, where: str) -> dict:
    """Shadow-map options plus, for area lights, light_model and the area-light truth's
    options: the sweep's [shadow] normalisation (the same canonical config dict)."""
    return SHADOW.normalise(values, where)


def _ao_config(values, where: str) -> dict:
    """SSAO options plus the AO truth's truth_samples / seed, validated; the shape of an AO record's config."""
    from shadowcheck.model.options import Spelling, ao_run_configs

    return ao_run_configs(values, Spelling.toml(where))[2]


def _options(kind: str) -> tuple[str, ...]:
    """The config keys of a kind (its option schema's names)."""
    from shadowcheck.model.options import AO_RUN_OPTIONS

    return AO_RUN_OPTIONS.names() if kind == "ao" else AREA_RUN_OPTIONS.names()


def load_config(path=None, cwd=None) -> CheckConfig:
    """Parse and validate the whole thresholds file (no rendering)."""
    path, table = find_config(path, cwd)
    prefix = table.pop("__prefix__")
    file = str(path)
    unknown = sorted(set(table) - set(TOP_KEYS))
    if unknown:
        raise InputError(f"{file}: {prefix}{unknown[0]}: unknown key (known: {', '.join(TOP_KEYS)})")
    base = path.parent
    reference = table.get("reference")
    if reference is not None and not isinstance(reference, str):
        raise InputError(f"{file}: {prefix}reference: must be a folder path string")
    defaults = table.get("defaults", {})
    if not isinstance(defaults, dict):
        raise InputError(f"{file}: {prefix}defaults: must be a table")
    bad = sorted(set(defaults) - set(DEFAULT_KEYS))
    if bad:
        raise InputError(f"{file}: {prefix}defaults.{bad[0]}: unknown key (known: {', '.join(DEFAULT_KEYS)})")
    dcfg = defaults.get("config", {})
    if isinstance(dcfg, dict):
        stray = sorted(set(dcfg) - set(_options("shadow")) - set(_options("ao")))
        if stray:
            raise InputError(f"{file}: {prefix}defaults.config.{stray[0]}: not an option of shadow or ao checks")
    entries = table.get("check")
    if entries is None:
        raise InputError(f"{file}: no [[{prefix}check]] entries")
    if not isinstance(entries, list) or not all(isinstance(e, dict) for e in entries):
        raise InputError(f"{file}: {prefix}check: must be an array of tables ([[{prefix}check]])")
    checks, names = [], set()
    for i, entry in enumerate(entries):
        where = f"{file}: {prefix}check[{i}]"
        bad = sorted(set(entry) - set(CHECK_KEYS))
        if bad:
            raise InputError(f"{where}.{bad[0]}: unknown key (known: {', '.join(CHECK_KEYS)})")
        merged = {**{k: v for k, v in defaults.items() if k not in ("config", "thresholds", "defines", "search_path")},
                  **entry}
        # -D / -a: the check's own over [defaults]' (defines by name; its folders searched first)
        params = merged_params(from_toml(defaults.get("defines"), defaults.get("search_path"),
                                         f"{file}: {prefix}defaults.", str(base)),
                               from_toml(entry.get("defines"), entry.get("search_path"), f"{where}.", str(base)))
        dcfg, ecfg = defaults.get("config", {}), entry.get("config", {})
        if not isinstance(dcfg, dict):
            raise InputError(f"{file}: {prefix}defaults.config: must be a table of shadow-map options")
        if not isinstance(ecfg, dict):
            raise InputError(f"{where}.config: must be a table of shadow-map options, e.g. {{ method = \"uniform\" }}")
        kind = merged.get("kind", "shadow")
        if kind not in CHECK_METRICS or kind == "path":  # "soft", "path": metric kinds, not check kinds
            raise InputError(f"{where}.kind: {kind!r} is not 'shadow' or 'ao'")
        engine = engine_entry(entry, where, base)  # an engine's image instead of a technique (check/engine.py)
        if engine is not None and kind != "shadow":
            raise InputError(f"{where}.image: an engine image is scored by a shadow check (kind = \"shadow\")")
        allowed = ENGINE_CONFIG.names() if engine is not None else _options(kind)
        merged_cfg = {**{k: v for k, v in dcfg.items() if k in allowed}, **ecfg}
        scene_text = merged.get("scene")
        if not isinstance(scene_text, str) or not scene_text:
            raise InputError(f"{where}.scene: missing (a scene file path, relative to {path.name})")
        scene = Path(scene_text)
        if not scene.is_absolute():
            scene = base / scene
        if not scene.is_file():
            raise InputError(f"{where}.scene: {scene_text}: no such file")
        sensor, light, width, height = (VIEW_OPTIONS[k].check(merged.get(k, VIEW_OPTIONS[k].default), f"{where}.{k}")
                                        for k in ("sensor", "light", "width", "height"))
        if engine is not None:
            config = engine_config(merged_cfg, f"{where}.config")
        elif kind == "ao":
            config = _ao_config(merged_cfg, f"{where}.config")
        else:
            config = _shadow_config(merged_cfg, f"{where}.config")
        raw = list(defaults.get("thresholds", [])) if isinstance(defaults.get("thresholds", []), list) else None
        if raw is None:
            raise InputError(f"{file}: {prefix}defaults.thresholds: must be a list of strings")
        own = entry.get("thresholds", [])
        if not isinstance(own, list):
            raise InputError(f"{where}.thresholds: must be a list of strings like [\"ssim >= 0.97\"]")
        camera_path = check_path(entry, where, base, kind, engine)
        bounded = "path" if camera_path is not None else kind  # a path check bounds the path metrics
        thresholds = [parse_threshold(t, f"{file}: {prefix}defaults.thresholds[{k}]", bounded)
                      for k, t in enumerate(raw)]
        thresholds += [parse_threshold(t, f"{where}.thresholds[{k}]", bounded) for k, t in enumerate(own)]
        if not thresholds:
            raise InputError(f"{where}.thresholds: no thresholds")
        if engine is not None:
            refuse_unmeasured(thresholds, where)
        name = entry.get("name")
        if name is None:
            if engine is not None:
                name = engine_name(scene, sensor, light, engine)
            elif kind == "ao":
                name = f"{scene.stem}-s{sensor}-ao-{config['method']}-{config['samples']}"
            else:
                name = f"{scene.stem}-s{sensor}-l{light}-{config['method']}-{config['resolution']}"
                name += f"-path-{camera_path.stem}" if camera_path is not None else ""
            n, k = name, 2
            while n in names:
                n, k = f"{name}-{k}", k + 1
            name = n
        if not isinstance(name, str) or not name or _NAME.search(name):
            raise InputError(f"{where}.name: {name!r}: use letters, digits, '.', '_' and '-' only")
        if name in (".", "..") or len(name) > MAX_NAME:
            # the name is a folder (runs/<name>/ of --out and --report): one plain path component
            raise InputError(f"{where}.name: {name[:40]!r}{'...' if len(name) > 40 else ''}: not usable as a folder "
                             f"name (not '.' or '..', at most {MAX_NAME} characters)")
        if name in names:
            raise InputError(f"{where}.name: {name!r} is used by another check")
        names.add(name)
        checks.append(CheckSpec(i, name, kind, scene, scene_text, sensor, light, width, height, config, thresholds,
                                params, engine, camera_path))
    if not checks:
        raise InputError(f"{file}: no [[{prefix}check]] entries")
    ref_path = None
    if reference is not None:
        ref_path = Path(reference) if Path(reference).is_absolute() else base / reference
    return CheckConfig(path=path, checks=checks, reference=ref_path)


def check_path(entry: dict, where: str, base: Path, kind: str, engine) -> Path | None:
    """A check's camera path file (`path = "dolly.toml"`, relative to the config), read
    and validated now (pipeline.path_file: errors name that file and field); None
    without one. Only a technique's shadow check runs along a path."""
    text = entry.get("path")
    if text is None:
        return None
    if not isinstance(text, str) or not text:
        raise InputError(f"{where}.path: must be a camera path file (TOML), relative to the config")
    if kind != "shadow" or engine is not None:
        raise InputError(f"{where}.path: a camera path runs a technique's shadow check (kind = \"shadow\", no image)")
    path = Path(text) if Path(text).is_absolute() else base / text
    read_path(str(path))
    return path


# ---------------------------------------------------------------- running


def metric_value(record: dict, metric: str):
    return metric_names.value(record, metric)


def evaluate(spec: CheckSpec, record: dict) -> list[Outcome]:
    """Each threshold of `spec` against the record. A metric with no score fails, its note
    saying why (`metrics.names.no_value_reason`): not in the result, no evaluated pixels
    (a count of 0 over nothing included), SSIM undefined on the film, no value."""
    out = []
    for t in spec.thresholds:
        value = metric_value(record, t.metric)
        number = float(value) if isinstance(value, (int, float)) else None
        why = _soft_reason(record, t.metric) or metric_names.no_value_reason(record, t.metric)
        if why:
            out.append(Outcome(t, None if number is None or math.isnan(number) else number, False, math.nan, why))
            continue
        passed, margin = t.evaluate(value)
        out.append(Outcome(t, number, passed, margin, "" if passed else ("nan" if math.isnan(margin) else "")))
    return out


def _soft_reason(record: dict, metric: str) -> str | None:
    """Why a shadow check's metric has no value because of the light it ran on: a soft
    metric on a hard light's run without a filtered technique, a hard-shadow metric on an
    area light's run (its record has the soft metrics), or a soft metric of a run that
    evaluated no pixel. None otherwise (`metrics.names.no_value_reason` then decides)."""
    if record.get("kind", "shadow") != "shadow" or "light_type" not in record:
        return None
    area = record.get("light_type") == "area"
    present = metric in (record.get("metrics") or {})
    if metric in SOFT_METRICS and not present and not area:
        return (f"not in the result: a soft metric, and light {record.get('light')} is a {record.get('light_type')} "
                "light whose technique is not filtered (filter hard)")
    if area and "." not in metric and metric not in SOFT_METRICS and not present:
        return "not in the result: an area light's run has the soft metrics (soft_*), not the hard-shadow ones"
    if area and metric in SOFT_METRICS and metric != "soft_evaluated_pixels" \
            and (record.get("metrics") or {}).get("soft_evaluated_pixels") == 0:
        return "no evaluated pixels"
    return None


class Runner:
    """Runs each check through the pipeline's composition of its kind (`run_shadow`,
    `run_ao`) in a worker process (`sweep.executors.WorkerProcess`), so that a crash in
    native code (a segfault in Mitsuba, Dr.Jit or the GL driver) fails that check and
    not the gate: its JUnit / Markdown are still written. The worker keeps one GL
    context and each loaded scene from one check to the next; the truth comes from the
    store (traced and stored on a miss); after a crash the next check starts a fresh
    worker.

    Use as a context manager; call it with a CheckSpec to get (record, outputs) where
    outputs(out_dir) has the worker write the run's images and result.json (`write_run`)."""

    def __init__(self, store):
        self.store = store
        self.truth_computed = 0
        self._worker = WorkerProcess()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self._worker.close()

    def __call__(self, spec: CheckSpec):
        record, cached = self._worker.call(Runner._run_here, str(self.store.root), spec)
        if not cached:
            self.truth_computed += 1
        # record is the object run_checks completes (its "command"): result.json is written from it
        return record, functools.partial(self._worker.call, Runner._write_here, spec.name, record)

    # ---- in the worker process

    class Local:
        """The checks as the worker process runs them: one GL context, each scene loaded once,
        the last run kept until its files are written."""

        def __init__(self, store: ReferenceStore):
            self.store = store
            self.scenes = {}
            self.gl = None
            self.last = None  # (check name, run)

        def _scene(self, spec: CheckSpec):
            key = (str(spec.scene), spec.params.key())
            if key not in self.scenes:
                from shadowcheck.truth.loader import load_scene  # mitsuba/drjit

                self.scenes[key] = load_scene(display_path(spec.scene), params=spec.params)
            return self.scenes[key]

        def _gl(self):
            if self.gl is None:
                from shadowcheck.raster.context import gl_context  # moderngl

                self._gl_cm = gl_context()  # kept: the context lives as long as the process
                self.gl = self._gl_cm.__enter__()
            return self.gl

        def __call__(self, spec: CheckSpec):
            self.last = None
            sc = self._scene(spec)
            if spec.engine is not None:  # an engine's image, scored against the truth
                run = run_engine_check(sc, spec, self.store)
            elif spec.camera_path is not None:  # issue 19: the flicker of a technique along a camera path
                view, light = select(sc, spec.sensor, spec.light, spec.width, spec.height)
                shadow, _, _ = area_run_configs(spec.config)
                run = run_path(sc, view, light, shadow, read_path(display_path(spec.camera_path)),
                               sensor=spec.sensor, store=self.store, gl=self._gl())
            elif spec.kind == "ao":
                view, _ = select(sc, spec.sensor, None, spec.width, spec.height)
                ssao, truth, _ = ao_run_configs(spec.config)
                run = run_ao(sc, view, ssao, truth, sensor=spec.sensor, store=self.store, gl=self._gl())
            else:
                view, light = select(sc, spec.sensor, spec.light, spec.width, spec.height)
                shadow, light_model, truth = area_run_configs(spec.config)
                run = run_shadow(sc, view, light, shadow, sensor=spec.sensor, store=self.store, gl=self._gl(),
                                 light_model=light_model, area_truth_config=truth)
            if run.warnings:
                run.record["warning"] = "; ".join(run.warnings)
            self.last = (spec.name, run)
            return run

    _local: Local | None = None  # this worker process's, made by its first check

    @staticmethod
    def _run_here(store_root: str, spec: CheckSpec):
        if Runner._local is None or str(Runner._local.store.root) != store_root:
            Runner._local = Runner.Local(ReferenceStore(store_root))
        run = Runner._local(spec)
        return run.record, run.info.cached

    @staticmethod
    def _write_here(name: str, record: dict, out_dir):
        last = Runner._local.last if Runner._local is not None else None
        if last is None or last[0] != name:
            raise RuntimeError(f"{name}: the run is no longer in the worker process; its files cannot be written")
        last[1].record.update(record)
        return write_run(last[1], out_dir)


def command_for(spec: CheckSpec, record: dict | None, reference: Path | None) -> str:
    if spec.engine is not None:
        text = engine_command(spec, record, display_path(spec.scene))
        return text + (" --reference " + shlex.quote(display_path(reference)) if reference is not None else "")
    base = {"scene": display_path(spec.scene), "sensor": spec.sensor, "light": spec.light, "kind": spec.kind,
            "config": spec.config, **spec.params.as_record()}
    if record:
        base.update({"width": record.get("width"), "height": record.get("height")})
    else:
        base.update({"width": spec.width, "height": spec.height})
    text = report_command_for(base)
    if spec.camera_path is not None:
        text += " --path " + shlex.quote(display_path(spec.camera_path))
    if reference is not None:
        text += " --reference " + shlex.quote(display_path(reference))
    return text


def run_checks(cfg: CheckConfig, *, runner, out_dir: Path | None = None, reference: Path | None = None,
               progress=None) -> list[CheckResult]:
    """Run every check with `runner(spec) -> (record, outputs)`; InputErrors propagate (exit 2),
    any other failure of one check (an exception, or the crash of `Runner`'s worker process
    while it rendered or wrote the check) is recorded as that check's error (exit 1)."""
    results = []
    for spec in cfg.checks:
        start = time.perf_counter()
        if progress:
            progress(spec)
        try:
            record, outputs = runner(spec)
        except InputError as exc:
            raise InputError(f"{cfg.path}: {spec.where}: {exc}") from None
        except Exception as exc:  # a crash in one check fails that check, the others still run
            results.append(CheckResult(spec, None, error=f"{type(exc).__name__}: {exc}",
                                       seconds=time.perf_counter() - start,
                                       command=command_for(spec, None, reference)))
            continue
        result = CheckResult(spec, record, evaluate(spec, record), seconds=time.perf_counter() - start,
                             command=command_for(spec, record, reference))
        record["command"] = result.command
        if out_dir is not None and outputs is not None:
            try:
                _write_run(out_dir, spec, record, outputs)
            except WorkerDied as exc:  # its images died with the worker: no complete result
                result = CheckResult(spec, None, error=f"{type(exc).__name__}: {exc} (writing the check's images)",
                                     seconds=time.perf_counter() - start, command=result.command)
        results.append(result)
    if out_dir is not None:
        _write_results_index(out_dir, results)
    return results


def _write_run(out_dir: Path, spec: CheckSpec, record: dict, outputs) -> None:
    """The check's files into runs/<name>/ of the results folder (locked by `_check_main`)."""
    run_dir = Path(out_dir) / RUNS_DIR / spec.name
    outputs(run_dir)
    try:
        render_run_page(run_dir, {**record, "run_id": spec.name, "kind": spec.kind})
    except Exception:  # the page is a convenience; the PNGs and result.json are what counts
        pass


def _write_results_index(out_dir: Path, results: list[CheckResult]) -> None:
    """The checks' rows appended to the results folder out_dir (opened and locked by
    `_check_main`, so format.json exists), and results.csv regenerated, for `shadowcheck report`.
    Rows already there (a sweep's, an earlier check's) stay as they are."""
    folder = ResultsFolder(out_dir)
    for r in results:
        if r.record is None:
            continue
        row = dict(r.record)
        row.update({"run_id": r.spec.name, "kind": r.spec.kind, "command": r.command,
                    "check": {"passed": r.passed, "thresholds": [
                        {"threshold": o.threshold.text, "value": o.value, "passed": o.passed, "margin": o.margin}
                        for o in r.outcomes]}})
        folder.append(row)
    folder.write_csv()


def _check_outputs(junit, markdown_path, out_dir, report_dir) -> None:
    """InputError now, before anything is rendered, for an output that could not be written
    at the end (a folder or file in the way, an unwritable place, a foreign --out or --report folder)."""
    check_output_paths(junit, json_flag="--junit")
    check_output_paths(markdown_path, json_flag="--markdown")
    if out_dir is not None:
        check_target(out_dir, "--out")
    if report_dir is not None:
        report, where = Path(report_dir), f"--report {report_dir}"
        if out_dir is not None and report.resolve() == Path(out_dir).resolve():
            raise InputError(f"{where}: the report folder must not be the --out folder")
        if report.exists() and not report.is_dir():
            raise InputError(f"{where}: exists and is not a folder")
        check_out_folder(report, "--report")  # the report's own rule (build_report applies it again at the end)
        check_folder_writable(report, where)


def check_main(config=None, junit=None, markdown_path=None, reference=None, out_dir=None, report_dir=None,
               runner=None, console=None) -> int:
    """The `check` command: 0 all pass, 1 any fail; InputError (exit 2) for bad configuration
    (also noted in $GITHUB_STEP_SUMMARY, so a broken gate is visible on the run page)."""
    try:
        return _check_main(config, junit, markdown_path, reference, out_dir, report_dir, runner, console)
    except InputError as exc:
        append_step_summary(f"## shadowcheck check: ⚠️ bad input (exit 2)\n\n`{exc}`\n")
        raise


def _check_main(config, junit, markdown_path, reference, out_dir, report_dir, runner, console) -> int:
    cfg = load_config(config)
    ref = Path(reference) if reference else cfg.reference
    store = ReferenceStore(ref)
    _check_outputs(junit, markdown_path, out_dir, report_dir)
    with tempfile.TemporaryDirectory(prefix="shadowcheck-check-") as tmp, contextlib.ExitStack() as held:
        if out_dir is None and report_dir is not None:
            out_dir = Path(tmp)  # the report needs the run folders; they go when it is written
        out_dir = Path(out_dir) if out_dir else None
        if out_dir is not None:
            # the rule of every command that writes a results folder: locked to the end, rows appended
            folder = held.enter_context(writing(out_dir, "--out"))
            taken = sorted(folder.completed() & {spec.name for spec in cfg.checks})
            if taken:
                raise InputError(f"--out {out_dir}: already holds a run named {taken[0]!r} (rows are never "
                                 "replaced; write into a new folder)")
        if runner is None:
            with Runner(store) as own:
                results = run_checks(cfg, runner=own, out_dir=out_dir, reference=ref)
                computed = own.truth_computed
        else:
            results = run_checks(cfg, runner=runner, out_dir=out_dir, reference=ref)
            computed = 0
        print_table(results, console, config_path=cfg.path)
        if computed:
            (console or make_console()).print(
                f"note: {computed} truth entr{'y was' if computed == 1 else 'ies were'} traced and stored in "
                f"{store.root}; commit them so the next run reads them instead", markup=False, highlight=False)
        if junit:
            write_text(junit, junit_xml(results, config_path=cfg.path))
        md = markdown(results, config_path=cfg.path)
        if markdown_path:
            write_text(markdown_path, md)
        append_step_summary(md)
        if report_dir is not None:
            build_report(out_dir, report_dir)
    return 0 if all(r.passed for r in results) else 1
