"""Raster timing over frames (pipeline/frames.py): one untimed warm-up, then the median,
min and max of N frames, per pass and of the frame total; the record's timing keys."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import pytest

from shadowcheck.pipeline.frames import FrameTimes, timed_frames

ROOT = Path(__file__).resolve().parents[2]


@dataclass(frozen=True)
class Fake:
    n: int
    timings: dict
    frame_times: object = None


def test_frame_times_closed_form():
    t = FrameTimes.of([{"a": 1.0, "b": 10.0}, {"a": 3.0, "b": 5.0}, {"a": 2.0, "b": 20.0}])
    assert t.frames == 3
    assert (t.raster_s, t.raster_s_min, t.raster_s_max) == (11.0, 8.0, 22.0)  # totals 11, 8, 22
    assert t.passes == {"a": 2.0, "b": 10.0} and t.passes_min == {"a": 1.0, "b": 5.0}
    assert t.passes_max == {"a": 3.0, "b": 20.0}
    rec = t.record()
    assert rec["frames"] == 3 and rec["raster_s"] == 11.0 and rec["raster_passes_max"] == {"a": 3.0, "b": 20.0}
    one = FrameTimes.single({"a": 0.5})
    assert (one.frames, one.raster_s, one.raster_s_min, one.raster_s_max) == (1, 0.5, 0.5, 0.5)


def test_warm_up_is_drawn_and_dropped():
    times = iter([100.0, 4.0, 1.0, 3.0, 2.0, 5.0])  # the first (warm-up) would dominate any mean
    drawn = []

    def draw():
        drawn.append(len(drawn))
        return Fake(len(drawn), {"pass": next(times)})

    out = timed_frames(draw, 5)
    assert len(drawn) == 6  # one warm-up + 5 timed frames
    assert out.n == 6 and out.timings == {"pass": 3.0}  # the last draw, with the median of 4, 1, 3, 2, 5
    assert (out.frame_times.raster_s_min, out.frame_times.raster_s_max, out.frame_times.frames) == (1.0, 5.0, 5)
    with pytest.raises(ValueError, match="timing_frames 0"):
        timed_frames(draw, 0)


def test_records_carry_ordered_frame_timings(gl_session):
    from shadowcheck.catalogue import ShadowConfig
    from shadowcheck.model.options import TIMING_FRAMES, AOTruthConfig, SSAOConfig
    from shadowcheck.pipeline.ao import run_ao
    from shadowcheck.pipeline.shadow import run_shadow, select
    from shadowcheck.truth.loader import load_scene

    spot = load_scene(str(ROOT / "scenes" / "spot_box_sphere.xml"))
    view, light = select(spot, 0, 0, 32, 24)
    shadow = run_shadow(spot, view, light, ShadowConfig(resolution=256), sensor=0, store=None, gl=gl_session,
                        timing_frames=3).record["timing"]
    crease = load_scene(str(ROOT / "scenes" / "ao_crease.xml"))
    view, _ = select(crease, 0, None, 32, 24)
    ao = run_ao(crease, view, SSAOConfig(radius=0.5, samples=8), AOTruthConfig(radius=0.5, samples=4), sensor=0,
                store=None, gl=gl_session).record["timing"]  # the default frame count
    assert TIMING_FRAMES == 5
    for timing, frames in ((shadow, 3), (ao, TIMING_FRAMES)):
        assert timing["frames"] == frames
        assert 0.0 < timing["raster_s_min"] <= timing["raster_s"] <= timing["raster_s_max"]
        assert set(timing["raster_passes"]) == set(timing["raster_passes_min"]) == set(timing["raster_passes_max"])
        assert "gbuffer" in timing["raster_passes"]
        for name, median in timing["raster_passes"].items():
            assert timing["raster_passes_min"][name] <= median <= timing["raster_passes_max"][name]
        # each frame's total is at least the sum of the per-pass minima
        assert timing["raster_s_min"] >= sum(timing["raster_passes_min"].values()) * (1 - 1e-12)


def test_the_summary_shows_the_median_with_its_range():
    from shadowcheck.console import raster_time

    timed = {"raster_s": 0.05, "raster_s_min": 0.04, "raster_s_max": 0.0625, "frames": 5, "timer": "wall clock"}
    assert raster_time(timed) == "50.00 ms, median of 5 frames (40.00-62.50) (wall clock)"
    assert raster_time({**timed, "frames": 1}) == "50.00 ms (wall clock)"  # one frame has no range to show
