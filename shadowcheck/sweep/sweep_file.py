"""Sweep files: TOML -> `Sweep` (scenes, sensors, lights, size, option grids), validated.

Every error is an InputError naming the file and the field.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

from shadowcheck.errors import InputError
from shadowcheck.files import display_path
from shadowcheck.model.options import VIEW_OPTIONS
from shadowcheck.model.scene_params import NO_PARAMS, SceneParams, from_toml, merged
from shadowcheck.sweep.run_kinds import available_kinds
from shadowcheck.toml_input import read_toml

TOP_LEVEL_KEYS = ("name", "description", "scenes", "sensors", "lights", "width", "height", "defines", "search_path")
SCENE_KEYS = ("path", "sensors", "lights", "defines", "search_path")


@dataclass(frozen=True)
class SceneEntry:
    """One scene of a sweep. path: absolute; label: how rows and messages name it
    (relative to the working directory when inside it). sensors / lights: indices,
    or None for every sensor / every shadow-casting light. params: the scene's -D values
    and -a folders (the file's top-level `defines` / `search_path` under the entry's own)."""

    path: str
    label: str
    sensors: tuple[int, ...] | None = (0,)
    lights: tuple[int, ...] | None = (0,)
    params: SceneParams = NO_PARAMS


@dataclass(frozen=True)
class Sweep:
    path: str
    scenes: tuple[SceneEntry, ...]
    width: int | None = None
    height: int | None = None
    configs: dict = field(default_factory=dict)  # kind name -> tuple of normalised config dicts
    name: str = ""


def _indices(value, where: str, what: str):
    if value == "all":
        return None
    if isinstance(value, int) and not isinstance(value, bool):
        value = [value]
    if not isinstance(value, list) or not value or not all(isinstance(v, int) and not isinstance(v, bool) and v >= 0
                                                           for v in value):
        raise InputError(f"{where}: {what} must be \"all\" or a non-empty list of integers >= 0 (got {value!r})")
    return tuple(dict.fromkeys(value))


def _size(value, where: str, what: str):
    return VIEW_OPTIONS[what].check(value, f"{where}: {what}")


def load_sweep(path) -> Sweep:
    """Parse and validate a sweep TOML file (format: docs/sweeps.md)."""
    path = Path(path)
    where = display_path(path.absolute())
    data = read_toml(path, where, "sweep")
    return parse_sweep(data, where=where, base=path.absolute().parent)


def parse_sweep(data: dict, *, where: str = "<sweep>", base: Path | None = None) -> Sweep:
    """A Sweep from parsed TOML; scene paths are relative to `base` (the file's folder)."""
    base = Path(base or os.getcwd())
    kinds = available_kinds()  # each kind parses its own section
    unknown = [k for k in data if k not in TOP_LEVEL_KEYS and k not in kinds]
    if unknown:
        raise InputError(f"{where}: unknown key(s) {', '.join(unknown)} (allowed: "
                         f"{', '.join(TOP_LEVEL_KEYS + tuple(kinds))})")
    sensors = _indices(data.get("sensors", [0]), where, "sensors")
    lights = _indices(data.get("lights", [0]), where, "lights")
    top_params = from_toml(data.get("defines"), data.get("search_path"), f"{where}: ", str(base))
    scenes_in = data.get("scenes")
    if isinstance(scenes_in, (str, dict)):
        scenes_in = [scenes_in]
    if not isinstance(scenes_in, list) or not scenes_in:
        raise InputError(f"{where}: scenes must be a non-empty list of scene files")
    scenes = []
    for i, entry in enumerate(scenes_in):
        w = f"{where}: scenes[{i}]"
        if isinstance(entry, str):
            entry = {"path": entry}
        if not isinstance(entry, dict) or not isinstance(entry.get("path"), str):
            raise InputError(f"{w}: expected a path or a table with path = \"...\"")
        extra = set(entry) - set(SCENE_KEYS)
        if extra:
            raise InputError(f"{w}: unknown key(s) {', '.join(sorted(extra))} (allowed: {', '.join(SCENE_KEYS)})")
        p = (base / entry["path"]).resolve()
        if not p.is_file():
            raise InputError(f"{w}: no such scene file: {entry['path']} (relative to {display_path(base)})")
        scenes.append(SceneEntry(
            path=str(p), label=display_path(p),
            sensors=_indices(entry["sensors"], w, "sensors") if "sensors" in entry else sensors,
            lights=_indices(entry["lights"], w, "lights") if "lights" in entry else lights,
            params=merged(top_params, from_toml(entry.get("defines"), entry.get("search_path"), f"{w}.", str(base))),
        ))
    configs = {}
    for name, kind in kinds.items():
        if name in data:
            section = data[name]
            if not isinstance(section, dict):
                raise InputError(f"{where}: [{name}] must be a table")
            configs[name] = tuple(kind.parse(section, f"{where}: [{name}]"))
    if not configs:
        raise InputError(f"{where}: nothing to run: add a [shadow] section{' or an [ao] section' if 'ao' in kinds else ''}")
    name = data.get("name", "")
    if not isinstance(name, str):
        raise InputError(f"{where}: name must be a string")
    return Sweep(path=where, scenes=tuple(scenes), width=_size(data.get("width"), where, "width"),
                 height=_size(data.get("height"), where, "height"), configs=configs, name=name)
