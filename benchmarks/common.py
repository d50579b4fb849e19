"""Shared helpers of the benchmarks: timing, machine description, JSON output.

Benchmarks are not tests: they measure, they do not assert. Every result file
carries the machine (cores, CPU model, load average at start and end, GL
renderer), the versions and the command that made it (design invariant 6).

Timing rule: one untimed warm-up, then the median of >= 3 repeats
(`measure`). On llvmpipe GL passes are timed by wall clock after glFinish
(`GL.measure` of shadowcheck.raster.context does that, or a GL timer query
on a real GPU); Dr.Jit work by wall clock after `dr.eval` / readback.
"""

from __future__ import annotations

import json
import os
import platform
import statistics
import subprocess
import sys
import time
from datetime import datetime, timezone
from importlib import metadata
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BENCH = ROOT / "benchmarks"
SCENES = ROOT / "scenes"
PEERS_PYTHON = BENCH / ".venv-peers" / "bin" / "python"

# Above this load average (2 cores) a timing is "noisy": it is noted and the
# worst figures are re-measured (`run.py` does that at the end).
NOISY_LOAD = 1.5


def loadavg() -> tuple[float, float, float]:
    try:
        return os.getloadavg()
    except OSError:  # pragma: no cover
        return (float("nan"),) * 3


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def versions(extra: tuple[str, ...] = ()) -> dict[str, str]:
    out = {"python": platform.python_version()}
    for dist in ("shadowcheck", "mitsuba", "drjit", "moderngl", "numpy", *extra):
        try:
            out[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            out[dist] = "not installed"
    return out


def gpu_name() -> str | None:
    try:
        out = subprocess.run(["nvidia-smi", "--query-gpu=name,driver_version", "--format=csv,noheader"],
                             capture_output=True, text=True, timeout=20)
        return out.stdout.strip() or None if out.returncode == 0 else None
    except (OSError, subprocess.TimeoutExpired):
        return None


def machine(gl_renderer: str | None = None) -> dict:
    """What a result was measured on (no GL or Mitsuba import here)."""
    return {
        "nproc": os.cpu_count(),
        "cpu_model": cpu_model(),
        "platform": f"{platform.system()} {platform.release()} {platform.machine()}",
        "gpu": gpu_name(),
        "gl_renderer": gl_renderer,
        "mitsuba_variant": os.environ.get("SHADOWCHECK_VARIANT") or "auto (llvm_ad_rgb without a GPU)",
        "libllvm": os.environ.get("DRJIT_LIBLLVM_PATH"),
    }


def gl_info() -> dict:
    """GL_RENDERER / GL_VERSION of a headless EGL context, and the timer shadowcheck uses."""
    from shadowcheck.raster.context import gl_context

    with gl_context() as gl:
        return {"renderer": gl.device, "version": gl.ctx.info.get("GL_VERSION", ""), "timer": gl.timer}


def mitsuba_info() -> dict:
    from shadowcheck.truth import variant

    v = variant.versions()
    v["libllvm"] = os.environ.get("DRJIT_LIBLLVM_PATH")
    return v


def measure(fn, *, repeats: int = 3, warmup: int = 1) -> dict:
    """Run fn warmup + repeats times; wall seconds of the timed runs.

    fn may return a float: then that is the measured time of the run (for
    functions that time only part of what they do); otherwise the wall time
    of the call is used. Returns {'median', 'min', 'max', 'samples', 'load'}.
    """
    for _ in range(warmup):
        fn()
    samples = []
    for _ in range(max(1, repeats)):
        t0 = time.perf_counter()
        r = fn()
        wall = time.perf_counter() - t0
        samples.append(float(r) if isinstance(r, (int, float)) and not isinstance(r, bool) else wall)
    return {
        "median": statistics.median(samples),
        "min": min(samples),
        "max": max(samples),
        "samples": samples,
        "load": round(loadavg()[0], 2),
    }


class Recorder:
    """The result of one benchmark script: header (machine, command, load at start
    and end) + named sections. `save(path)` writes it as JSON."""

    def __init__(self, name: str, argv: list[str] | None = None):
        self.name = name
        self.data: dict = {
            "benchmark": name,
            "command": " ".join([".venv/bin/python", *(argv if argv is not None else sys.argv)]),
            "started": datetime.now(timezone.utc).isoformat(timespec="seconds"),
            "load_start": [round(x, 2) for x in loadavg()],
            "machine": machine(),
            "versions": versions(),
            "notes": [],
        }
        self.t0 = time.perf_counter()

    def __setitem__(self, key, value):
        self.data[key] = value

    def __getitem__(self, key):
        return self.data[key]

    def note(self, text: str) -> None:
        self.data["notes"].append(text)
        print(f"[{self.name}] note: {text}", file=sys.stderr)

    def finish(self) -> dict:
        self.data["load_end"] = [round(x, 2) for x in loadavg()]
        self.data["wall_s"] = round(time.perf_counter() - self.t0, 2)
        peak = max(self.data["load_start"][0], self.data["load_end"][0])
        if peak > NOISY_LOAD:
            self.note(f"load average up to {peak:.2f} on {os.cpu_count()} cores during this benchmark: timings are noisy")
        return self.data

    def save(self, path) -> dict:
        data = self.finish()
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(data, indent=2, default=_json_default) + "\n")
        return data


def _json_default(value):
    import numpy as np

    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


def standard_args(description: str):
    import argparse

    p = argparse.ArgumentParser(description=description)
    p.add_argument("--quick", action="store_true", help="smaller sizes and fewer cases (a full run.py stays under ~10 min on 2 cores)")
    p.add_argument("--repeats", type=int, default=3, help="timed repeats after one warm-up (median reported; >= 3)")
    p.add_argument("--out", type=Path, required=True, help="JSON result file")
    return p


def rate(count: float, seconds: float) -> float:
    return count / seconds if seconds > 0 else float("nan")


def fmt_rate(r: float) -> str:
    if r != r:
        return "n/a"
    if r >= 1e6:
        return f"{r / 1e6:.2f} M/s"
    if r >= 1e3:
        return f"{r / 1e3:.1f} k/s"
    return f"{r:.0f} /s"


def fmt_s(s: float) -> str:
    if s != s:
        return "n/a"
    if s >= 1.0:
        return f"{s:.2f} s"
    if s >= 1e-3:
        return f"{s * 1e3:.1f} ms"
    return f"{s * 1e6:.0f} µs"
