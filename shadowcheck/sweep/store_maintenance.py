"""`shadowcheck reference list|build|prune`: the reference store seen as a whole.

The store itself (`shadowcheck.pipeline.reference_store`) is content-addressed: ROOT/<key>.npz
plus ROOT/<key>.json (written last). Here: listing entries with their metadata
and state, building the entries a sweep or a set of scenes needs, and pruning
entries that no kept scene uses (and debris: incomplete or damaged entries,
stale temporary files).

Only files named like the store's own (`<32 hex>.npz/.json` and their temporary
files) are entries; prune works only in a folder carrying the store marker, and
removes an entry without the grace period only when it proves itself (metadata
of its key, recorded sha256, sound arrays). Any other file is never touched.
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass
from pathlib import Path

from rich.table import Table

from shadowcheck.errors import InputError
from shadowcheck.catalogue import ShadowConfig
from shadowcheck.pipeline.reference_store import ENTRY_FILE, TEMP_FILE, TRUTH_VERSION, Damaged
from shadowcheck.sweep.driver import SweepReport, build_truths, plan_sweep
from shadowcheck.sweep.sweep_file import load_sweep
from shadowcheck.sweep.executors import check_executor_args, make_executor
from shadowcheck.sweep.sweep_file import SceneEntry, Sweep

# An entry that does not prove itself (or a temporary file) younger than this may be
# a write in progress by another process: prune leaves it alone.
PRUNE_GRACE_S = 3600.0


def bundled_scenes_dir() -> Path:
    return Path(__file__).resolve().parents[2] / "scenes"


def bundled_scenes() -> list[Path]:
    """The scenes shipped with shadowcheck (scenes/*.xml, *.gltf, *.glb of the source tree)."""
    d = bundled_scenes_dir()
    return sorted(p for pattern in ("*.xml", "*.gltf", "*.glb") for p in d.glob(pattern)) if d.is_dir() else []


@dataclass
class Entry:
    key: str
    status: str  # ok | damaged | incomplete | key mismatch | checksum mismatch | damaged arrays | old truth version
    meta: dict
    bytes: int

    @property
    def scene_hash(self) -> str | None:
        return (self.meta.get("spec") or {}).get("scene_hash")

    def describe(self) -> dict:
        spec = self.meta.get("spec") or {}
        view = spec.get("view") or {}
        light = spec.get("light")
        ao = spec.get("ao")
        what = []
        if light:
            what.append(f"light {light.get('index')} ({light.get('kind')})")
        if ao:
            what.append("AO " + " ".join(f"{k}={v}" for k, v in sorted(ao.items())))
        return {
            "key": self.key,
            "status": self.status,
            "scene": self.meta.get("scene", ""),
            "scene_hash": self.scene_hash,
            "size": f"{view.get('width')}x{view.get('height')}" if view else "",
            "what": ", ".join(what) or "gbuffer",
            "created": self.meta.get("created", ""),
            "truth_seconds": self.meta.get("truth_seconds"),
            "bytes": self.bytes,
        }


def _entry_keys(root: Path) -> list[str]:
    """The keys of the files named like store entries (every other file is not the store's)."""
    return sorted({m.group(1) for p in root.iterdir() if (m := ENTRY_FILE.match(p.name)) and p.is_file()})


def list_entries(store, *, verify: bool = False) -> list[Entry]:
    """Every entry of the store (and every incomplete one), sorted by key.
    verify: also check each .npz against its recorded sha256 and its arrays against
    the spec (reads every file)."""
    root = Path(store.root)
    if not root.is_dir():
        return []
    out = []
    for key in _entry_keys(root):
        npz, meta_path = store.paths(key)
        size = sum(p.stat().st_size for p in (npz, meta_path) if p.is_file())
        if not meta_path.is_file():
            out.append(Entry(key, "incomplete", {}, size))
            continue
        try:
            meta = store.read_meta(key)
            if not npz.is_file():
                raise Damaged("damaged", "the .npz is missing")
            if verify:
                store.read(key, meta)
        except Damaged as exc:
            raw = _raw_meta(meta_path)
            out.append(Entry(key, exc.status, raw, size))
            continue
        except OSError:
            out.append(Entry(key, "damaged", {}, size))
            continue
        status = "old truth version" if meta["spec"].get("truth_version") != TRUTH_VERSION else "ok"
        out.append(Entry(key, status, meta, size))
    return out


def _raw_meta(path: Path) -> dict:
    """An entry's metadata as far as it reads (for the listing of a damaged entry)."""
    try:
        meta = json.loads(path.read_text())
    except (OSError, ValueError):
        return {}
    return meta if isinstance(meta, dict) else {}


def scene_hashes(paths) -> dict[str, str]:
    """{content hash: label} of scene files (loaded through the loader); an item may be a
    (path, SceneParams) pair: a sweep entry's -D / -a."""
    from shadowcheck.truth.loader import load_scene  # mitsuba/drjit

    out = {}
    for p in paths:
        p, params = p if isinstance(p, tuple) else (p, None)
        scene = load_scene(str(p), name=_label(Path(p)), params=params)
        out[scene.content_hash] = scene.path
    return out


def _label(p: Path) -> str:
    rel = os.path.relpath(p.absolute())
    return rel if not rel.startswith("..") else str(p.absolute())


def split_inputs(inputs) -> tuple[list[Path], list[Path]]:
    """(sweep files, scene files) from command-line arguments (*.toml are sweeps)."""
    sweeps, scenes = [], []
    for item in inputs:
        p = Path(item)
        if not p.is_file():
            raise InputError(f"{item}: no such file")
        (sweeps if p.suffix.lower() == ".toml" else scenes).append(p)
    return sweeps, scenes


def scenes_sweep(paths, width=None, height=None, params=None):
    """A Sweep over every sensor and light of `paths` (truth options only matter), each
    loaded with `params` (the command's -D / -a; `model.scene_params.SceneParams`)."""
    extra = {} if params is None else {"params": params}
    entries = tuple(SceneEntry(str(Path(p).resolve()), _label(Path(p)), None, None, **extra) for p in paths)
    return Sweep(path="scene files", scenes=entries, width=width, height=height,
                 configs={"shadow": (ShadowConfig().as_dict(),)})


def build(inputs, store, *, width=None, height=None, workers=None, scheduler=None, console=None, params=None):
    """Build the entries the given sweeps/scenes need (bundled scenes when none).
    An entry that could not be stored counts as failed (building is the point).
    params: -D / -a for the scene files (a sweep file has its own `defines` / `search_path`)."""
    check_executor_args(workers, scheduler)
    sweeps, scenes = split_inputs(inputs)
    if not inputs:
        scenes = bundled_scenes()
        if not scenes:
            raise InputError(f"{bundled_scenes_dir()}: no bundled scenes found; name a sweep or scene file")
    if (width or height) and sweeps:
        raise InputError("--width/--height apply to scene files only (a sweep file sets its own size)")
    if params and sweeps:
        raise InputError("-D/-a apply to scene files only (a sweep file sets its own defines / search_path)")
    runs = []
    for s in sweeps:
        runs += plan_sweep(load_sweep(s)).runs
    if scenes:
        runs += plan_sweep(scenes_sweep(scenes, width, height, params)).runs
    report = SweepReport()
    with make_executor(workers, scheduler) as executor:
        report.executor = executor.name
        _, failed = build_truths(runs, store, executor, console=console, report=report, require_stored=True)
    return report, failed


@dataclass
class Removal:
    path: Path
    why: str
    bytes: int


def prune_plan(store, keep_hashes: set[str], *, now: float | None = None) -> list[Removal]:
    """What `prune` removes, in a marked store only (InputError otherwise): intact
    entries whose scene content no kept scene has or of an old truth version, and
    entries that do not prove themselves (damaged, incomplete) or temporary files
    of the store, older than PRUNE_GRACE_S. Files not named like the store's are
    never listed."""
    store.require_marked("prune")
    now = time.time() if now is None else now
    root = Path(store.root)
    out = []
    for e in list_entries(store, verify=True):
        # metadata first: a half-pruned entry reads as incomplete
        files = [p for p in store.paths(e.key)[::-1] if p.is_file()]
        if e.status == "old truth version":
            why = "old truth version"
        elif e.status == "ok":
            if e.scene_hash in keep_hashes:
                continue
            why = f"no kept scene has this content ({e.meta.get('scene', '?')})"
        else:
            if any(now - p.stat().st_mtime < PRUNE_GRACE_S for p in files):
                continue
            why = "incomplete (no metadata)" if e.status == "incomplete" else e.status
        for p in files:
            out.append(Removal(p, why, p.stat().st_size))
    for tmp in sorted(root.iterdir()):
        if TEMP_FILE.match(tmp.name) and tmp.is_file() and now - tmp.stat().st_mtime >= PRUNE_GRACE_S:
            out.append(Removal(tmp, "stale temporary file", tmp.stat().st_size))
    return out


def prune(store, keep_hashes: set[str], *, dry_run: bool = False) -> list[Removal]:
    plan = prune_plan(store, keep_hashes)
    if not dry_run:
        for r in plan:
            try:
                r.path.unlink()
            except FileNotFoundError:
                pass
    return plan


def keep_hashes_for(inputs, *, bundled: bool = True) -> dict[str, str]:
    """{content hash: label} of the scenes prune keeps: bundled scenes, given scene
    files and the scenes of given sweep files."""
    sweeps, scenes = split_inputs(inputs)
    paths = list(bundled_scenes()) if bundled else []
    paths += scenes
    items = [(Path(p).resolve(), None) for p in paths]
    for s in sweeps:  # a sweep's scenes with their -D / -a (the same file with other values is another scene)
        items += [(Path(e.path).resolve(), e.params or None) for e in load_sweep(s).scenes]
    return scene_hashes(list(dict.fromkeys(items)))


def print_entries(entries: list[Entry], console, root) -> None:
    table = Table(title=f"reference store {root}", header_style="bold")
    for name, justify in (("key", "left"), ("scene", "left"), ("size", "right"), ("what", "left"),
                          ("created", "left"), ("truth s", "right"), ("MB", "right"), ("status", "left")):
        table.add_column(name, justify=justify)
    for e in entries:
        d = e.describe()
        secs = d["truth_seconds"]
        table.add_row(d["key"], d["scene"], d["size"], d["what"], d["created"],
                      f"{secs:.2f}" if isinstance(secs, (int, float)) else "", f"{d['bytes'] / 1e6:.2f}", d["status"])
    console.print(table)
    total = sum(e.bytes for e in entries)
    bad = sum(e.status != "ok" for e in entries)
    console.print(f"{len(entries)} entries, {total / 1e6:.1f} MB" + (f", {bad} not ok" if bad else ""), highlight=False)
