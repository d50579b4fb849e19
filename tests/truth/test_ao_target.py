"""AO truth sample counts chosen for a target standard error, and the AO noise floors.

The noise floor of a metric is that metric between two independent truth estimates
(seeds 0 and 1, the same sample count): it must shrink as the truth gets more
samples, the RMSE floor must be sqrt(2) x the truth's RMS standard error (two
independent errors of that size), and with the default sample rule the SSIM floor on
the bundled AO scenes must be >= 0.99 (issue 16).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from shadowcheck.metrics.ao import ao_metrics
from shadowcheck.truth import ao_target
from shadowcheck.truth.loader import load_scene
from shadowcheck.truth.trace import TruthScene

SCENES = Path(__file__).resolve().parents[2] / "scenes"


def floors(ts, gb, samples, radius=0.5):
    a = ts.ao(gb, radius=radius, samples=samples, seed=0)
    b = ts.ao(gb, radius=radius, samples=samples, seed=1)
    m, _ = ao_metrics(a.ao, b.ao, gb)
    return m, ao_target.rms_stderr(a)


@pytest.fixture(scope="module")
def crease():
    scene = load_scene(str(SCENES / "ao_crease.xml"))
    with TruthScene(scene) as ts:
        yield ts, ts.gbuffer(scene.view(0).resized(64, 48))


def test_noise_floor_shrinks_with_samples(crease):
    ts, gb = crease
    got = [floors(ts, gb, n) for n in (16, 64, 256)]
    ssim = [m["ssim"] for m, _ in got]
    rmse = [m["rmse"] for m, _ in got]
    assert ssim[0] < ssim[1] < ssim[2] <= 1.0
    assert rmse[0] > rmse[1] > rmse[2] > 0.0
    # two independent estimates, each off by the RMS standard error: RMSE ~ sqrt(2) x it
    for m, rms in got:
        assert 0.75 * math.sqrt(2.0) * rms < m["rmse"] < 1.33 * math.sqrt(2.0) * rms


def test_next_samples_closed_form():
    # first round: rate FIRST_RATE; 10 % margin; whole SAMPLES_STEPs; at most 16x
    n = ao_target.next_samples(64, 0.012, 0.003, None)
    want = 64 * 4.0 ** (1.0 / ao_target.FIRST_RATE) * 1.1
    assert n == 64 * math.ceil(want / 64)
    # a measured rate: rms fell by 2 when n went 64 -> 256: rate 0.5, so 4x more for half the error
    assert ao_target.next_samples(256, 0.006, 0.003, (64, 0.012)) == 64 * math.ceil(256 * 4 * 1.1 / 64)
    assert ao_target.next_samples(64, 1.0, 1e-6, None) == 16 * 64
    assert ao_target.next_samples(2048, 1.0, 1e-6, None) == ao_target.MAX_SAMPLES


def test_target_is_reached_with_a_fixed_count_estimate(crease):
    ts, gb = crease
    t = ao_target.trace_ao_to_target(ts, gb, radius=0.5, seed=3, target_stderr=0.006)
    assert t.samples % ao_target.SAMPLES_STEP == 0 and t.samples > ao_target.START_SAMPLES
    assert ao_target.rms_stderr(t) <= 0.006
    again = ts.ao(gb, radius=0.5, samples=t.samples, seed=3)  # the answer is trace_ao with that count
    np.testing.assert_array_equal(t.ao, again.ao)
    np.testing.assert_array_equal(t.stderr, again.stderr)
    with pytest.raises(ValueError, match="target_stderr"):
        ao_target.trace_ao_to_target(ts, gb, radius=0.5, target_stderr=0.0)


@pytest.mark.parametrize("name", ["ao_crease.xml", "room_point.xml", "thin_touching.xml"])
def test_default_samples_give_an_ssim_noise_floor_of_at_least_099(name):
    scene = load_scene(str(SCENES / name))
    with TruthScene(scene) as ts:
        gb = ts.gbuffer(scene.view(0).resized(128, 96))
        a = ao_target.trace_ao_to_target(ts, gb, radius=0.5, seed=0)
        b = ts.ao(gb, radius=0.5, samples=a.samples, seed=1)
    m, _ = ao_metrics(a.ao, b.ao, gb)
    assert np.isfinite(a.ao).sum() > 1000
    assert m["ssim"] >= 0.99
    assert ao_target.rms_stderr(a) <= ao_target.DEFAULT_TARGET_STDERR
