"""AO truth whose sample count is chosen for a target standard error (per image).

`trace_ao_to_target` traces the AO truth (`ao.trace_ao`) with START_SAMPLES rays per
pixel, and while the root-mean-square standard error over the covered pixels
(`rms_stderr`) exceeds the target it traces again with more: the count is predicted
from how the error fell between the last two rounds (rotated Hammersley sets converge
faster than 1/sqrt(N); the first prediction assumes N^-FIRST_RATE), with a 10 % margin,
rounded up to a multiple of SAMPLES_STEP (whole replicates) and at most 16x per round,
up to MAX_SAMPLES. The answer is the last round's estimate alone: the truth with that
fixed sample count (`trace_ao(samples=N)`, deterministic), so a second estimate with
another seed and the same N is an independent draw of the same estimator (what the
noise floors of `pipeline/ao.py` compare).

Why RMS: the RMSE between two independent estimates is sqrt(2) x the RMS standard
error, and the SSIM between them (the SSIM noise floor) is >= 0.99 on the bundled AO
scenes once the RMS standard error is at most DEFAULT_TARGET_STDERR (docs/metrics.md,
"Noise floors"; tests/truth/test_ao_target.py).
"""

from __future__ import annotations

import math

from shadowcheck.model.buffers import AOTruth, GBuffer, rms_stderr
from shadowcheck.model.options import AO_TRUTH_TARGET_STDERR

#: RMS standard error over covered pixels the default sample count is chosen for.
DEFAULT_TARGET_STDERR = AO_TRUTH_TARGET_STDERR
START_SAMPLES = 64
SAMPLES_STEP = 64
MAX_SAMPLES = 4096
MAX_ROUNDS = 5
# The first prediction's convergence rate (RMS stderr ~ N^-rate): 0.76-0.78 measured on
# scenes/ao_crease.xml between 64 and 1024 samples (1/sqrt(N) would be 0.5).
FIRST_RATE = 0.75


def next_samples(n: int, rms: float, target: float, previous: tuple[int, float] | None) -> int:
    """The sample count predicted to bring the RMS standard error `rms` (at n samples) to
    `target`, from the convergence rate between `previous` (n0, rms0) and now."""
    rate = FIRST_RATE
    if previous is not None and previous[1] > rms > 0:
        rate = min(1.0, max(0.5, math.log(previous[1] / rms) / math.log(n / previous[0])))
    want = n * (rms / target) ** (1.0 / rate) * 1.1
    want = min(16 * n, MAX_SAMPLES, max(n + SAMPLES_STEP, want))
    return int(min(MAX_SAMPLES, SAMPLES_STEP * math.ceil(want / SAMPLES_STEP)))


def trace_ao_to_target(target, gb: GBuffer, *, radius: float, seed: int = 0,
                       target_stderr: float = DEFAULT_TARGET_STDERR) -> AOTruth:
    """AO truth (`ao.trace_ao` on `target`: a TruthScene, Mitsuba scene or occluder) with
    as many samples per pixel as reach `target_stderr` (RMS over covered pixels), at
    most MAX_SAMPLES. AOTruth.samples: the count used."""
    from shadowcheck.truth.ao import trace_ao

    if not (target_stderr > 0 and math.isfinite(target_stderr)):
        raise ValueError(f"target_stderr {target_stderr}: must be a finite number > 0")
    n, previous = START_SAMPLES, None
    for _ in range(MAX_ROUNDS):
        truth = trace_ao(target, gb, radius=radius, samples=n, seed=seed)
        rms = rms_stderr(truth)
        if not rms > target_stderr or n >= MAX_SAMPLES:  # nan (nothing covered): done
            return truth
        n, previous = next_samples(n, rms, target_stderr, previous), (n, rms)
    return trace_ao(target, gb, radius=radius, samples=n, seed=seed)
