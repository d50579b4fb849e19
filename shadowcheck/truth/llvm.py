"""Finding a libLLVM that Dr.Jit's CPU backend can use, before drjit is imported.

Dr.Jit 1.5 needs LLVM >= 16: with Debian bookworm's default libLLVM 15 some
kernels abort (`LLVM ERROR: Cannot select ... fmaximum`). We look for the
newest libLLVM >= 16 on the system and point DRJIT_LIBLLVM_PATH at it.
"""

from __future__ import annotations

import glob
import os
import re

from shadowcheck.errors import InputError

MIN_LLVM = 16
INSTALL_HINT = "apt-get install libllvm19 (or any libllvm16+), or set DRJIT_LIBLLVM_PATH"

_PATTERNS = (
    "/usr/lib/*/libLLVM-*.so*",
    "/usr/lib/*/libLLVM.so.*",
    "/usr/lib/llvm-*/lib/libLLVM*.so*",
    "/usr/lib64/libLLVM*.so*",
    "/usr/local/lib/libLLVM*.so*",
    "/opt/homebrew/opt/llvm/lib/libLLVM.dylib",
)


def _major(path: str) -> int | None:
    m = re.search(r"libLLVM[-.](?:so\.)?(\d+)", os.path.basename(path)) or re.search(r"llvm-(\d+)", path)
    return int(m.group(1)) if m else None


def candidates() -> list[tuple[int, str]]:
    """(major version, path) of every libLLVM found, newest first."""
    found = {}
    for pattern in _PATTERNS:
        for path in glob.glob(pattern):
            major = _major(path)
            if major is not None and os.path.isfile(path):
                found.setdefault(os.path.realpath(path), (major, path))
    return sorted(found.values(), reverse=True)


def find_libllvm() -> str:
    """Path of a usable libLLVM; raises InputError (one line) when there is none."""
    env = os.environ.get("DRJIT_LIBLLVM_PATH")
    if env:
        if not os.path.isfile(env):
            raise InputError(f"DRJIT_LIBLLVM_PATH={env}: no such file; {INSTALL_HINT}")
        return env
    for major, path in candidates():
        if major >= MIN_LLVM:
            return path
    older = ", ".join(f"{p} ({m})" for m, p in candidates()) or "none"
    raise InputError(f"Dr.Jit needs libLLVM >= {MIN_LLVM} for its CPU backend (found: {older}); {INSTALL_HINT}")


def configure() -> str:
    """Set DRJIT_LIBLLVM_PATH for this process (call before importing drjit)."""
    path = find_libllvm()
    os.environ["DRJIT_LIBLLVM_PATH"] = path
    return path
