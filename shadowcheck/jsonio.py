"""JSON for records: numpy values become Python ones; nan / inf become null in
the files users read (`compare --json`, `ao --json`), so any JSON parser takes them."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np


def default(value):
    """json.dumps `default=` hook for numpy scalars and arrays and paths."""
    if isinstance(value, (np.floating, np.integer, np.bool_)):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, Path):
        return value.as_posix()
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


def finite(value):
    """A copy with every nan / inf float replaced by None (numpy floats included)."""
    if isinstance(value, dict):
        return {k: finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [finite(v) for v in value]
    if isinstance(value, (float, np.floating)) and not np.isfinite(value):
        return None
    return value


def dumps(record: dict) -> str:
    """Standard JSON (no NaN tokens), indented."""
    return json.dumps(finite(record), indent=2, default=default, allow_nan=False)
