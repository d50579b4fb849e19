"""An input TOML file (a sweep, a camera path) read with its failures as one InputError line
naming the file: missing, unreadable, or not TOML."""

from __future__ import annotations

from pathlib import Path

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

from shadowcheck.errors import InputError


def read_toml(path, where: str, kind: str) -> dict:
    """The parsed TOML of `path`; `where` is the file as messages show it, `kind` what it is
    ("sweep", "path") for "WHERE: no such KIND file"."""
    try:
        return tomllib.loads(Path(path).read_text())
    except FileNotFoundError:
        raise InputError(f"{where}: no such {kind} file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{where}: cannot read the {kind} file ({getattr(exc, 'strerror', None) or exc})") from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{where}: malformed TOML ({exc})") from None
