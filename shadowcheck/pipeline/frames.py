"""Raster timing over several frames: one warm-up frame, then the median of N.

A raster call (`RasterScene.shadow`, the SSAO passes) measures each GL pass once
(`raster.context.GL.measure`: a GL timer query per pass on a GPU, wall clock after
glFinish on software GL). One frame is one sample of a noisy clock, so `timed_frames`
draws the frame 1 + N times with everything set up once (the RasterScene's uploads and
compiled programs, the SSAO renderer): the first draw is a warm-up whose times are
dropped (first-use compilation, allocation), the other N give per pass and for the
frame total the median, min and max (`FrameTimes`). Every draw renders the same
image (the passes are deterministic); the result returned is the last one, its
`timings` the per-pass medians. N: the `timing_frames` option (model/options.py).

On a GPU the per-pass times come from the timer queries of each frame (this path has
not been run here: the project's machine has no GPU).
"""

from __future__ import annotations

import statistics
from dataclasses import dataclass, replace
from typing import Callable


@dataclass(frozen=True)
class FrameTimes:
    """Timings of N frames (seconds): of the frame total and of each pass."""

    frames: int
    raster_s: float
    raster_s_min: float
    raster_s_max: float
    passes: dict
    passes_min: dict
    passes_max: dict

    def record(self) -> dict:
        """The record's timing keys (design.md: timing.raster_s and its spread)."""
        return {"raster_s": self.raster_s, "raster_s_min": self.raster_s_min, "raster_s_max": self.raster_s_max,
                "frames": self.frames, "raster_passes": dict(self.passes),
                "raster_passes_min": dict(self.passes_min), "raster_passes_max": dict(self.passes_max)}

    @classmethod
    def of(cls, timings: list[dict]) -> "FrameTimes":
        names = list(dict.fromkeys(k for t in timings for k in t))
        totals = [float(sum(t.values())) for t in timings]
        per = {k: [float(t.get(k, 0.0)) for t in timings] for k in names}
        return cls(len(timings), statistics.median(totals), min(totals), max(totals),
                   {k: statistics.median(v) for k, v in per.items()}, {k: min(v) for k, v in per.items()},
                   {k: max(v) for k, v in per.items()})

    @classmethod
    def single(cls, timings: dict) -> "FrameTimes":
        """One measured frame (no warm-up): min = median = max."""
        return cls.of([dict(timings)])


def timed_frames(draw: Callable[[], object], frames: int):
    """draw() 1 + frames times (the first a warm-up, not timed); the last result with its
    `timings` replaced by the per-pass medians and `frame_times` set (a dataclass with
    both fields: `ShadowRaster`, `pipeline.ao.AORaster`)."""
    frames = int(frames)
    if frames < 1:
        raise ValueError(f"timing_frames {frames}: must be >= 1")
    draw()  # warm-up: shader compilation and first-touch allocations happen here
    runs = [draw() for _ in range(frames)]
    times = FrameTimes.of([r.timings for r in runs])
    return replace(runs[-1], timings=dict(times.passes), frame_times=times)
