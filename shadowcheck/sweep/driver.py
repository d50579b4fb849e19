"""Sweeps: scenes x sensors x lights x a grid of options, each run against the truth.

    sweep = load_sweep("sweeps/default.toml")      # TOML -> Sweep (InputError on bad input)
    plan = plan_sweep(sweep)                        # loads the scenes -> Run list (deterministic run_ids)
    report = run_sweep(sweep, "out/", workers=2)    # truth first (deduplicated), then the runs

The truth of every (scene content, view, light, size, truth options) the pending
runs need is computed once, in a first phase, into the reference store
(deduplicated by `reference.entry_key`); the runs then read it from the store.
Rows are written by this process (the driver) only, as runs complete, in the
results folder format of `shadowcheck.pipeline.results_folder`; a rerun skips completed run_ids.

Run kinds are pluggable (`register_kind`, interface `RunKind`): "shadow" (shadow
maps, through `shadowcheck.pipeline.shadow`) and "ao" (SSAO, through
`shadowcheck.pipeline.ao`) are built in. Tasks (`shadowcheck.sweep.worker`) are
top-level functions of picklable dicts, so the same code runs in this process, in
spawned worker processes or on Dask workers (`shadowcheck.sweep.executors`).
"""


from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path

from rich.progress import (BarColumn, MofNCompleteColumn, Progress, ProgressColumn, TextColumn, TimeElapsedColumn,
                           TimeRemainingColumn)
from rich.text import Text

from shadowcheck.catalogue import applicable_method, technique_conflict
from shadowcheck.console import make_console
from shadowcheck.errors import InputError
from shadowcheck.pipeline.reference_store import Damaged, ReferenceStore
from shadowcheck.pipeline.results_folder import check_target, run_ids, writing
from shadowcheck.pipeline.shadow import DEFAULT_LIGHT_MODEL, raster_light, select
from shadowcheck.sweep import pareto
from shadowcheck.sweep.executors import InlineExecutor, check_executor_args, make_executor
from shadowcheck.sweep.run_kinds import RunKind, _resolve, available_kinds
from shadowcheck.sweep.runs import DEFAULT_LOADER, Run, load_with_params, run_id, scene_cache_key
from shadowcheck.sweep.sweep_file import Sweep, load_sweep
from shadowcheck.sweep.worker import prime_worker_scenes, run_task, truth_task


# ----------------------------------------------------------------------------- planning


@dataclass
class Plan:
    sweep: Sweep
    runs: list[Run]
    scenes: dict  # runs.scene_cache_key(entry) (absolute path, -D / -a) -> Scene
    load_seconds: float = 0.0
    #: (method, light kind) -> combinations left out because the method does not apply to the light
    inapplicable: dict = field(default_factory=dict)

    @property
    def inapplicable_line(self) -> str:
        """What planning left out and why, one line ('' when nothing)."""
        if not self.inapplicable:
            return ""
        said = ", ".join(f"method {m} with a {k} light: {n}" for (m, k), n in sorted(self.inapplicable.items()))
        return (f"left out {sum(self.inapplicable.values())} combinations whose method does not apply to their "
                f"light ({said}); they are not runs")


def plan_sweep(sweep: Sweep, *, loader: str = DEFAULT_LOADER) -> Plan:
    """Load each scene once and list every run. Any bad input (a scene that does not
    load, a sensor or light index out of range) is an InputError naming the sweep
    file and its scenes[i] entry. A shadow configuration whose method does not apply
    to a light (`catalogue.applicable_method`: a spot light has no cascades) is no run:
    it is counted in `Plan.inapplicable`, and a sweep left with no run is an InputError."""
    load = _resolve(loader)
    kinds = available_kinds()
    t0 = time.perf_counter()
    scenes, runs, seen, inapplicable = {}, [], set(), {}
    for i, entry in enumerate(sweep.scenes):
        where = f"{sweep.path}: scenes[{i}]"
        try:
            scene_key = scene_cache_key(entry)
            if scene_key not in scenes:
                scenes[scene_key] = load_with_params(load, entry.path, entry.label, entry.params)
            scene = scenes[scene_key]
            _check_indices(scene, entry, where)
            sensors = entry.sensors if entry.sensors is not None else tuple(range(len(scene.views)))
            for kind_name, configs in sweep.configs.items():
                kind = kinds[kind_name]
                if kind.uses_light:
                    if entry.lights is None:
                        if not scene.lights:
                            select(scene, 0, 0, None, None)  # the one-line "no light" error
                        lights = tuple(range(len(scene.lights)))
                    else:
                        lights = entry.lights
                else:
                    lights = (None,)
                for sensor in sensors:
                    for li in lights:
                        view, light = select(scene, sensor, li, sweep.width, sweep.height)
                        for cfg in configs:
                            rid = run_id(kind_name, entry.path, scene.content_hash, sensor, li, view.width,
                                         view.height, cfg)
                            if rid in seen:
                                continue
                            seen.add(rid)
                            # an area light is drawn as its hard proxy: the method must apply to the proxy's kind
                            maps_kind = kind_name in ("shadow", "path")  # kinds that draw a method's maps
                            drawn = raster_light(scene, light, cfg.get("light_model", DEFAULT_LIGHT_MODEL)) \
                                if maps_kind else None
                            if maps_kind and (applicable_method(cfg["method"], drawn.kind) is None
                                              or technique_conflict(cfg["method"], cfg.get("filter", "hard"))):
                                conflict = technique_conflict(cfg["method"], cfg.get("filter", "hard"))
                                pair = (f"{cfg['method']} (no filter {cfg.get('filter')}: it draws its own shadows)"
                                        if conflict else cfg["method"], light.kind)  # decided here, once: never a failed run
                                inapplicable[pair] = inapplicable.get(pair, 0) + 1
                                continue
                            key = kind.truth_key(scene, view, light, cfg)
                            runs.append(Run(rid, kind_name, entry.label, entry.path, scene.content_hash, sensor, li,
                                            view.width, view.height, cfg, key, entry.params))
        except InputError as exc:
            message = str(exc)
            raise InputError(message if message.startswith(where) else f"{where}: {message}") from None
    plan = Plan(sweep, runs, scenes, time.perf_counter() - t0, inapplicable)
    if not runs and inapplicable:
        raise InputError(f"{sweep.path}: nothing to run: {plan.inapplicable_line}")
    return plan


def _check_indices(scene, entry, where: str) -> None:
    """The entry's sensor and light indices exist in the scene (named as the sweep file names them)."""
    for field_name, indices, count, what in (("sensors", entry.sensors, len(scene.views), "sensors"),
                                             ("lights", entry.lights, len(scene.lights), "shadow-casting lights")):
        bad = [i for i in indices or () if i >= count]
        if bad:
            raise InputError(f"{where}.{field_name}: {bad[0]} out of range ({entry.label} has {count} {what})")


# ----------------------------------------------------------------------------- driver


def entry_present(store, key: str) -> bool:
    """Whether the store holds a complete entry for `key` that proves itself (metadata of
    its key, sha256, sound arrays: what a run's read of it will accept)."""
    try:
        store.read(key, store.read_meta(key))
    except (Damaged, OSError):
        return False
    return True


@dataclass
class SweepReport:
    planned: int = 0
    skipped: int = 0  # already in the results folder
    done: int = 0
    failed: list = field(default_factory=list)  # (run_id, one-line error)
    truth_needed: int = 0
    truth_rendered: int = 0
    truth_from_store: int = 0
    truth_failed: int = 0
    truth_seconds: float = 0.0
    run_seconds: float = 0.0
    executor: str = ""
    rows: list = field(default_factory=list)  # this sweep's rows (with pareto marks)
    warnings: list = field(default_factory=list)

    @property
    def truth_line(self) -> str:
        line = f"truth: {self.truth_rendered} rendered, {self.truth_from_store} from the reference store"
        if self.truth_rendered:
            line += f" ({self.truth_seconds:.1f} s)"
        if self.truth_failed:
            line += f", {self.truth_failed} failed"
        return line

    @property
    def runs_line(self) -> str:
        rate = f", {self.done / self.run_seconds:.2f} configs/s" if self.done and self.run_seconds > 0 else ""
        return (f"runs: {self.done} done in {self.run_seconds:.1f} s{rate}, {self.skipped} already in the results folder, "
                f"{len(self.failed)} failed")


class _Progress:
    """rich.progress with rate and ETA on a terminal; silent otherwise."""

    def __init__(self, console):
        class Rate(ProgressColumn):
            def render(self, task):
                return Text(f"{task.speed:.2f}/s" if task.speed else "  -/s")

        self.progress = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), Rate(),
                                 TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn(),
                                 console=console, disable=not console.is_terminal, transient=False)

    def __enter__(self):
        self.progress.start()
        return self

    def __exit__(self, *exc):
        self.progress.stop()
        return False

    def task(self, description: str, total: int):
        return self.progress.add_task(description, total=total)

    def advance(self, task):
        self.progress.advance(task)


def _console(console):
    if console is None:
        console = make_console()
    return console


def build_truths(runs: list[Run], store, executor, *, loader: str = DEFAULT_LOADER, console=None,
                 report: SweepReport | None = None, require_stored: bool = False) -> tuple[SweepReport, dict]:
    """Phase 1: every distinct truth entry `runs` need, rendered once unless the
    store has it. Returns (report, {truth key that failed: one-line error}).

    require_stored (`reference build`: storing is the point): the store must be
    writable before anything is rendered (InputError), and an entry that was
    rendered but is not in the store afterwards counts as failed, not rendered. A
    sweep leaves it False: a store that cannot be written costs the cache, not the run."""
    console = _console(console)
    report = report or SweepReport()
    kinds = available_kinds()
    first = {}
    for r in runs:
        first.setdefault(r.truth_key, r)
    report.truth_needed = len(first)
    missing = [r for k, r in first.items() if not entry_present(store, k)]
    report.truth_from_store = len(first) - len(missing)
    failed_keys = {}
    if missing and require_stored:
        store.check_writable()
    if missing:
        payloads = [r.payload(str(store.root), loader, kinds[r.kind].ref) for r in missing]
        t0 = time.perf_counter()
        with _Progress(console) as progress:
            task = progress.task("truth", len(payloads))
            for out in executor.map_unordered(truth_task, payloads):
                r = missing[out.index]
                error = out.error
                if not error and require_stored and not entry_present(store, r.truth_key):
                    error = out.value["warning"] or f"the entry is not in {store.root} after it was rendered"
                if error:
                    failed_keys[r.truth_key] = error
                    report.truth_failed += 1
                    console.print(f"[red]truth for {r.scene} sensor {r.sensor} light {r.light} failed:[/] {error}",
                                  highlight=False)
                else:
                    if out.value["warning"]:
                        report.warnings.append(out.value["warning"])
                    if out.value["cached"]:  # another process stored it meanwhile
                        report.truth_from_store += 1
                    else:
                        report.truth_rendered += 1
                progress.advance(task)
        report.truth_seconds = time.perf_counter() - t0
    return report, failed_keys


def run_sweep(sweep, out_dir, *, workers: int | None = None, scheduler: str | None = None, reference=None,
              console=None, loader: str = DEFAULT_LOADER, executor=None, show_table: bool = True,
              images: bool = True) -> SweepReport:
    """Run a sweep into the results folder `out_dir` (resuming it); see the module docstring.

    workers / scheduler: where runs execute (`executors.make_executor`); executor: a
    ready executor instead (not closed here). images=False: runs/<run_id>/ gets only
    result.json (the PNGs are most of a small run's cost)."""
    console = _console(console)
    if executor is None:
        check_executor_args(workers, scheduler)
    if not isinstance(sweep, Sweep):
        sweep = load_sweep(sweep)
    # Everything that can fail as bad input happens before the results folder is made.
    check_target(out_dir, "--out")
    plan = plan_sweep(sweep, loader=loader)
    own_executor = executor is None
    done = run_ids(out_dir)
    if own_executor and any(r.run_id not in done for r in plan.runs):
        executor = make_executor(workers, scheduler)  # connected (a cluster) before the folder exists
    report = SweepReport()
    store = ReferenceStore(reference)
    kinds = available_kinds()
    try:
        with writing(out_dir, "--out") as results:
            if results.torn_line_dropped:
                console.print(f"{results.rows_path}: dropped a torn last line (an interrupted write)", highlight=False)
            done = results.completed()
            pending = [r for r in plan.runs if r.run_id not in done]
            report.planned, report.skipped = len(plan.runs), len(plan.runs) - len(pending)
            console.print(f"sweep {sweep.path}: {len(plan.runs)} runs, {report.skipped} already in {out_dir}, "
                          f"{len(pending)} to run", highlight=False)
            if plan.inapplicable:
                console.print(f"note: {plan.inapplicable_line}", highlight=False)
            try:
                if pending:
                    executor = executor or make_executor(workers, scheduler)  # rows went missing meanwhile
                    report.executor = executor.name
                    if isinstance(executor, InlineExecutor):
                        prime_worker_scenes(plan, loader)
                    _, failed_keys = build_truths(pending, store, executor, loader=loader, console=console,
                                                  report=report)
                    for r in pending:
                        if r.truth_key in failed_keys:
                            report.failed.append((r.run_id, f"its truth failed: {failed_keys[r.truth_key]}"))
                    todo = [r for r in pending if r.truth_key not in failed_keys]
                    payloads = [r.payload(str(store.root), loader, kinds[r.kind].ref) | {"images": images}
                                for r in todo]
                    t0 = time.perf_counter()
                    with _Progress(console) as progress:
                        task = progress.task("runs", len(payloads))
                        for out in executor.map_unordered(run_task, payloads):
                            r = todo[out.index]
                            if out.error:
                                report.failed.append((r.run_id, out.error))
                                _log_failure(results.path, r, out)
                                console.print(f"[red]run {r.run_id} failed:[/] {out.error}", highlight=False)
                            else:
                                _write_row(results, r, kinds[r.kind], out.value)
                                if out.value.get("warning"):
                                    report.warnings.append(out.value["warning"])
                                report.done += 1
                            progress.advance(task)
                    report.run_seconds = time.perf_counter() - t0
            finally:
                rows = _plan_order(results.rows(), plan.runs)
                pareto.mark(rows)
                results.rewrite(rows)  # every row kept, Pareto marks set
    finally:
        if own_executor and executor is not None:
            executor.close()
    ids = {r.run_id for r in plan.runs}
    report.rows = [r for r in rows if r["run_id"] in ids]
    others = len(rows) - len(report.rows)
    for w in dict.fromkeys(report.warnings):
        console.print(f"warning: {w}", highlight=False)
    console.print(report.truth_line, highlight=False)
    console.print(report.runs_line + (f"; ran on {report.executor}" if report.executor else ""), highlight=False)
    if others:
        console.print(f"note: {out_dir} also holds {others} rows that are not part of this sweep", highlight=False)
    if show_table and report.rows:
        pareto.print_summary(report.rows, console)
    console.print(f"wrote {results.rows_path} and {results.csv_path}", highlight=False)
    return report


def _plan_order(rows: list[dict], runs: list[Run]) -> list[dict]:
    """Rows in the plan's order (deterministic whatever the completion order), then
    rows of other sweeps in their file order."""
    order = {r.run_id: i for i, r in enumerate(runs)}
    return sorted(rows, key=lambda r: order.get(r["run_id"], len(order)))  # stable for the others


def _write_row(results, run: Run, kind: RunKind, value: dict) -> None:
    """The run's files first, then its row: a row in results.jsonl always has its files."""
    results.write_run_files(run.run_id, value["files"])
    row = {"run_id": run.run_id, "kind": run.kind, **value["record"], "command": kind.command(run), "pareto": None}
    results.append(row)


def _log_failure(folder: Path, run: Run, out) -> None:
    with open(folder / "errors.log", "a") as f:
        f.write(f"--- {time.strftime('%Y-%m-%dT%H:%M:%S')} run {run.run_id} ({run.scene} sensor {run.sensor} "
                f"light {run.light} {json.dumps(run.config, sort_keys=True)})\n{out.detail or out.error}\n")


