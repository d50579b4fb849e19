"""The camera path the path tests move along: the bundled scenes/paths/long_view_dolly.toml
(a 0.35-unit sideways dolly over scenes/long_view.xml), read from the one file users get
so the tests and the documented example cannot drift apart."""

from __future__ import annotations

import re
from pathlib import Path

LONG_VIEW_DOLLY = Path(__file__).resolve().parents[1] / "scenes" / "paths" / "long_view_dolly.toml"


def long_view_dolly_text(frames: int | None = None) -> str:
    """The bundled dolly's TOML, with `frames` changed when given (fewer frames keep a test fast)."""
    text = LONG_VIEW_DOLLY.read_text()
    if frames is None:
        return text
    text, n = re.subn(r"(?m)^frames = \d+$", f"frames = {frames}", text)
    assert n == 1, f"{LONG_VIEW_DOLLY}: expected one 'frames = N' line"
    return text


def write_long_view_dolly(directory: Path, frames: int | None = None, name: str = "dolly.toml") -> Path:
    """A copy of the bundled dolly in `directory` (tests that name the file by a relative path)."""
    p = Path(directory) / name
    p.write_text(long_view_dolly_text(frames))
    return p
