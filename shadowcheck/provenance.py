"""What made a result: package versions, device, platform (design invariant 6)."""

from __future__ import annotations

import platform
from importlib import metadata


def package_versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for dist in ("shadowcheck", "mitsuba", "drjit", "moderngl", "numpy", "scikit-image"):
        try:
            out[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            out[dist] = "not installed"
    return out


def machine() -> str:
    return f"{platform.system()} {platform.machine()}, {platform.processor() or 'cpu'}"
