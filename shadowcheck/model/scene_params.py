"""Mitsuba's command-line conventions for a scene, as plain data: `-D name=value`
(scene parameters, what `$name` in the XML becomes) and `-a DIR` (folders the file
resolver searches after the scene's own folder).

`SceneParams` is what a command, a sweep entry or a check hands the loader, what a
record carries (`as_record`) and what a reproducing command repeats (`command_args`).
Values are strings, as on Mitsuba's command line (`mitsuba -D spp=16`); TOML numbers
and booleans are written the way Mitsuba's parser reads them back.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass

from shadowcheck.errors import InputError

# What Mitsuba's XML parser substitutes: `$name` with a name of letters, digits and '_'.
_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


@dataclass(frozen=True)
class SceneParams:
    """defines: ((name, value), ...) sorted by name; search_path: absolute folders, in
    search order."""

    defines: tuple[tuple[str, str], ...] = ()
    search_path: tuple[str, ...] = ()

    def __bool__(self) -> bool:
        return bool(self.defines or self.search_path)

    def as_dict(self) -> dict[str, str]:
        return dict(self.defines)

    def command_args(self) -> list[str]:
        """The flags that give a command these parameters (`-D name=value ... -a DIR ...`)."""
        words = []
        for name, value in self.defines:
            words += ["-D", f"{name}={value}"]
        for folder in self.search_path:
            words += ["-a", folder]
        return words

    def as_record(self) -> dict:
        """What a record carries (only the keys that are set)."""
        out = {}
        if self.defines:
            out["scene_defines"] = self.as_dict()
        if self.search_path:
            out["scene_search_path"] = list(self.search_path)
        return out

    def key(self) -> tuple:
        return (self.defines, self.search_path)


NO_PARAMS = SceneParams()


def _check_name(name: str, where: str) -> str:
    if not _NAME.match(name):
        raise InputError(f"{where}: {name!r} is not a parameter name (letters, digits and '_', as in $spp)")
    return name


def parse_define(text: str, where: str = "-D") -> tuple[str, str]:
    """`name=value` -> (name, value); an InputError naming `where` when there is no '='."""
    name, sep, value = str(text).partition("=")
    if not sep:
        raise InputError(f"{where} {text}: expected NAME=VALUE (e.g. -D spp=16)")
    return _check_name(name.strip(), f"{where} {text}"), value


def toml_value(value, where: str) -> str:
    """A TOML scalar as Mitsuba's parser reads a -D value."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float, str)):
        return repr(value) if isinstance(value, float) else str(value)
    raise InputError(f"{where}: must be a string, number or boolean (got {type(value).__name__})")


def from_cli(defines=(), search_path=(), *, cwd: str | None = None) -> SceneParams:
    """The SceneParams of a command's `-D` and `-a` flags (each repeatable; one -a may list
    several folders separated by ';', like Mitsuba's). Folders resolve against the working
    directory; a later -D of the same name wins."""
    values = {}
    for text in defines or ():
        name, value = parse_define(text)
        values[name] = value
    folders = []
    for entry in search_path or ():
        for part in str(entry).split(";"):
            if part:
                folders.append(_folder(part, cwd or os.getcwd(), f"-a {entry}"))
    return SceneParams(tuple(sorted(values.items())), tuple(dict.fromkeys(folders)))


def from_toml(defines, search_path, prefix: str, base: str) -> SceneParams:
    """The SceneParams of a TOML table's `defines = {spp = 16}` and `search_path = ["..."]`
    (folders relative to `base`, the TOML file's folder). None: not given. prefix: what
    messages put before the key ("s.toml: " at the top, "s.toml: scenes[1]." in a table)."""
    values = {}
    if defines is not None:
        if not isinstance(defines, dict):
            raise InputError(f"{prefix}defines: must be a table of NAME = VALUE (e.g. defines = {{spp = 16}})")
        for name, value in defines.items():
            w = f"{prefix}defines.{name}"
            values[_check_name(str(name), w)] = toml_value(value, w)
    folders = []
    if search_path is not None:
        if isinstance(search_path, str):
            search_path = [search_path]
        if not isinstance(search_path, list) or not all(isinstance(p, str) and p for p in search_path):
            raise InputError(f"{prefix}search_path: must be a list of folder paths (relative to the file)")
        folders = [_folder(p, base, f"{prefix}search_path: {p}") for p in search_path]
    return SceneParams(tuple(sorted(values.items())), tuple(dict.fromkeys(folders)))


def merged(outer: SceneParams, inner: SceneParams) -> SceneParams:
    """`inner` (a check, a scene entry) over `outer` (the file's defaults): its defines win by
    name; its search folders come first, then the outer ones."""
    values = dict(outer.defines)
    values.update(inner.defines)
    return SceneParams(tuple(sorted(values.items())), tuple(dict.fromkeys(inner.search_path + outer.search_path)))


def _folder(path: str, base: str, where: str) -> str:
    folder = os.path.abspath(os.path.join(base, os.path.expanduser(path)))
    if not os.path.isdir(folder):
        raise InputError(f"{where}: no such folder")
    return folder
