"""Soft-shadow truth of area lights: stratified Monte-Carlo over the emitter's triangles.

Per evaluated pixel p (a covered pixel that is not the emitter itself; n its geometric
normal turned towards the viewer) and area light with emitter E (its exact triangles,
`model.scene.AreaEmitter`, one-sided: it emits on the side of its normals n_e):

    visibility(p)       = |{y in E_p : segment p -> y unoccluded}| / |E_p|    (areas)
    irradiance_ratio(p) = int_{E_p} V(p, y) G(p, y) dA_y / int_{E_p} G(p, y) dA_y,
    G(p, y) = cos_r cos_e / r^2,  cos_r = n . w,  cos_e = -n_e(y) . w,  w = (y - p) / r

where E_p, the potentially visible emitting area, is the part of E that emits towards
p and lies in front of p's tangent plane (cos_r > 0 and cos_e > 0). visibility is what
PCSS-style methods estimate; irradiance_ratio is shadowed / unshadowed irradiance (the
factor that multiplies unshadowed lighting, for an emitter of uniform radiance).

Samples. The N samples of a pixel form K = min(AREA_REPLICATES, N) independent
replicates (sizes M_k differing by at most one, as `ao.replicate_sizes`); replicate k
is the 3D Hammersley set ((j + 1/2)/M_k, radical_inverse_2(j), radical_inverse_3(j)),
j < M_k, under its own Cranley-Patterson rotation hash(seed, pixel, k, dim,
AREA_STREAM) (`ao.hash_uniform`: counter-based, so a pixel's points depend on (seed,
pixel, k) only, never on chunking; the pixel key is its flat image index) - the AO
truth's scheme (truth/ao.py) with a third coordinate. u0 picks triangle t through the
area CDF (`AreaEmitter.cdf`: t = #{cdf[i] <= u0, i < T - 1}); (u1, u2) place the point
area-uniformly in it: y = v0 + sqrt(u1) (1 - u2) e1 + sqrt(u1) u2 e2 (the square root
and the two factors in float32, y in float64 on the float32 triangle). (Re-using u0's
remainder inside the triangle instead would put every point of a replicate at one
radius of a disk's equal-area fan: (j + 1/2)/M_k * T is then a constant mod 1.) The
emitter's unit normals are used rounded to float32.

Estimator. Per replicate k the four means over its M_k slots are unbiased RQMC
estimates: a_k (visible), b_k (potentially visible: the area fractions of E), c_k
(sum of V G), e_k (sum of G). visibility = sum a_k / sum b_k, irradiance_ratio =
sum c_k / sum e_k (ratios of the replicate means: consistent, bias O(1/N)). Standard
error: the delta-method spread of the replicates, se^2 = sum_k (a_k - R b_k)^2 /
(K (K - 1) mean(b)^2); where every replicate sees the whole emitter in front (b_k = 1)
this is exactly the AO truth's std(a_k, ddof=1) / sqrt(K). A single replicate
(N = 1) reports SINGLE_REPLICATE_STDERR. The weights G are summed in 64-bit fixed
point, q = floor(min(G / G_ref, WEIGHT_CLAMP) * 2^WEIGHT_FRACTION_BITS) with
G_ref = 1 / |p - centroid|^2 per pixel (G_ref cancels in the ratio): integer sums are
exact in any order, so parallel kernels, the numpy reference and every chunking give
the same counts; the per-pixel sums over replicates run in replicate order in one
shared function (`_replicate_sums`). (The clamp only bites within |p - centroid| / 512
of the emitter; the quantum is 2^-32 G_ref.)

States (model/buffers.py), from the counts over all replicates: BACKGROUND where the
pixel is background or the emitter itself; FACING_AWAY where no sample was potentially
visible; LIT where every potentially visible sample is visible; UMBRA (code 4) where
none is; PENUMBRA otherwise. Values are nan where not evaluated (also facing away).

Shadow rays: one per potentially visible sample, from the hard truth's origin
o = p + SHADOW_RAY_BASE_ULPS half-ulps of |p| along n (far-from-origin safe, trace.py)
along d = y - o (unnormalised) for t < 1 - SHADOW_RAY_END_REL: it stops that fraction
of its length short of y. Three tests:
(a) any-hit `ray_test` of that ray (float32 o, d; the rays of a bare ray_test loop);
(b) any-hit `ray_test` of its core: from CORE_ULPS float32 half-ulps of max(|p|, |y|)
    off the receiver's tangent plane to as far off the emitter triangle's plane
    (measured along their normals; s_a = g / (n.d), s_b = 1 - END_REL - g / (-n_e.d),
    g = CORE_ULPS 2^-24 max(|p|, |y|), float32): no float32 error of either end
    reaches it, so a hit there is an occluder;
(c) the hard truth's rule on the whole ray: `TruthScene._shadow_hits`, closest hits
    that skip triangles whose plane passes through the receiver (its receiver-plane
    skipping) or through y (the emitter's own surface: the same test at the other end),
    for unit-direction rays made in float64.
Each lane (one pixel's replicate) tests its slots in order, in the order its history
favours: "full first" while at most half of its rays hit so far (a miss of (a) is
final: visible; a hit is then tested by (b): a hit there is final: occluded), else
"core first" (a hit of (b) is final; a miss is tested by (a): a miss is final). The
rest (a hit of (a) and a miss of (b), or an empty core: self-hits, contact occluders,
a handful per million) goes to (c). In the shadows this saves the second trace of most
rays. The two orders can differ only for a ray whose core and whole ray disagree at an
occluder's edge within float32 rounding (the core's origin is rounded on its own);
such a sample counts as its lane's order says, in both implementations. Rays are not
leak-repaired (an Embree edge leak, ~1 ray in 2e4 at an occluder's shared edges, turns
one sample visible: far below the noise).

Two implementations of one estimator: `_DrJitRounds` (default: one kernel per chunk,
one lane per (pixel, replicate) with a symbolic loop over its slots: samples, rays,
tests (a) and (b) and the counts in registers; only the rays of (c) go to numpy) and
the numpy reference `_NumpyRounds` (`fast=False`: numpy float64/float32 around
`TruthScene.occluded` and `_shadow_hits`). They agree array for array (tests/truth/
test_area_truth.py): the same IEEE operations in the same order (no FMA), the same
triangle search, integer weights, one function for the sums.

Adaptive mode (`target_stderr`): rounds of N samples (K fresh replicates each: round
r uses replicates r K .. r K + K - 1). After each round a pixel stops when
max(visibility_stderr, irradiance_ratio_stderr) <= target_stderr, when it is facing
away, or when another round would take it past `max_samples` (default
ADAPTIVE_MAX_FACTOR x N, whole rounds). `samples` then comes back per pixel. (With K = 8
replicates a round's stderr is itself uncertain by ~25 %: a pixel can stop early by
chance.)

Default sample count DEFAULT_SAMPLES = 256: the mean standard error of visibility over
evaluated pixels on the bundled area-light scenes (native film size, seed 0) is
0.0028 / 0.0014 / 0.0014 / 0.0007 (area_penumbra / cornell / disk_stack /
sphere_corridor) at 256, below the 0.005 the project promises with a 1.8x margin
(128 gives 0.0045 on area_penumbra: no margin; 512 costs twice the time). On the harder
hand-built scenes of benchmarks/area_truth.py (llvm_ad_rgb, seed 0, 256 x 192,
`--parts stderr`; mean visibility stderr / mean irradiance-ratio stderr) a small sphere
light in a corridor needs 512 (or the adaptive mode, `--light-target-stderr 0.005`):

    scene (evaluated / penumbra px)      N=32           N=64           N=128          N=256          N=512
    room, 1x1 ceiling rectangle light    0.0014/0.0013  0.0008/0.0008  0.0005/0.0005  0.0003/0.0003  0.0002/0.0002
      (40,555 / 1,266)
    disk light r 0.5 over stacked boxes  0.0024/0.0022  0.0015/0.0014  0.0009/0.0008  0.0005/0.0005  0.0003/0.0003
      (30,944 / 2,114)
    sphere light r 0.25 in a corridor    0.0193/0.0194  0.0141/0.0143  0.0094/0.0101  0.0057/0.0066  0.0042/0.0045
      (45,320 / 6,757)

The sphere light sets it: half of its area faces away from every receiver and 15 % of
its pixels are penumbra; the planar lights get there with 32 samples (the adaptive
mode, `target_stderr=0.005`, spends samples only where they are needed).

Memory: at most `chunk_rays` (default AREA_CHUNK_RAYS = 2^22) pixel x sample slots per
chunk; per slot only a 4-byte entry of the (c) buffer is reserved (rays are made in
the kernel's registers), per pixel a few numbers: docs/benchmarks.md has the peak RSS
at 2048 x 1536 with 1024 samples.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from shadowcheck.model.buffers import BACKGROUND, FACING_AWAY, LIT, PENUMBRA, UMBRA, GBuffer, SoftLightTruth
from shadowcheck.model.scene import AreaEmitter, Light
from shadowcheck.truth.ao import AO_REPLICATES, _GOLDEN, _mix64, _mix64_dr, hash_uniform, radical_inverse2

#: Default number of points on the emitter per pixel (see the module docstring).
DEFAULT_SAMPLES = 256
#: Independent replicates per round (the AO truth's count).
AREA_REPLICATES = AO_REPLICATES
#: A fifth hash key, so an area light's points are not the AO directions of the same pixel.
AREA_STREAM = 0xA4EA
#: Pixels x samples made and traced at once.
AREA_CHUNK_RAYS = 1 << 22
#: The core of a shadow ray starts/ends this many float32 half-ulps of max(|p|, |y|) off
#: the receiver's tangent plane / the emitter triangle's plane (4x the hard truth's
#: receiver-plane tolerance SHADOW_RAY_PLANE_ULPS).
CORE_ULPS = 64.0
#: Fixed-point weights: q = floor(min(G / G_ref, WEIGHT_CLAMP) * 2^WEIGHT_FRACTION_BITS).
WEIGHT_FRACTION_BITS = 32
WEIGHT_CLAMP = 2.0**18
#: Lanes are skipped only this far (relative to the coordinates' size) beyond the tangent plane /
#: the emitter's plane: far above float64 rounding of the samples.
SKIP_MARGIN_REL = 1e-9
#: Largest samples per round (per replicate at most 2^13 slots: 2^13 * 2^50 < 2^64).
MAX_SAMPLES = 1 << 16
#: Largest max_samples of the adaptive mode.
MAX_ADAPTIVE_SAMPLES = 1 << 20
#: Default max_samples of the adaptive mode, as a multiple of samples.
ADAPTIVE_MAX_FACTOR = 16
#: Standard error reported with a single replicate (nothing to compare it with).
SINGLE_REPLICATE_STDERR = 0.5

_HALF_ULP = 2.0**-24
_Q_SCALE = float(2**WEIGHT_FRACTION_BITS)
_Q_UNIT = 1.0 / _Q_SCALE

#: progress(done_pixels, total_pixels), called after each chunk.
Progress = Callable[[int, int], None]


# --------------------------------------------------------------------------- entry point
def trace_area_light(
    ts,
    gb: GBuffer,
    light: Light,
    *,
    samples: int = DEFAULT_SAMPLES,
    seed: int = 0,
    target_stderr: float | None = None,
    max_samples: int | None = None,
    chunk_rays: int = AREA_CHUNK_RAYS,
    progress: Progress | None = None,
    fast: bool = True,
) -> SoftLightTruth:
    """Soft-shadow truth of one area light at the primary hits of a G-buffer.

    Parameters
    ----------
    ts : TruthScene
        The scene's truth tracer (its triangles include the emitter's: the emitter
        stays geometry and may shadow itself, as a non-convex emitter does).
    gb : GBuffer
        Positions (H, W, 3) and viewer-facing geometric normals of the primary hits.
    light : Light
        An area light (kind 'area', `Light.emitter` set), in the G-buffer's frame.
    samples : int
        N points on the emitter per pixel (per round in the adaptive mode), 1..MAX_SAMPLES.
    seed : int
        Sequence seed: the result is a deterministic function of (inputs, seed).
    target_stderr : float, optional
        Adaptive mode: add rounds of N samples per pixel until
        max(visibility_stderr, irradiance_ratio_stderr) <= target_stderr.
    max_samples : int, optional
        Adaptive mode: at most this many samples per pixel (whole rounds; default
        ADAPTIVE_MAX_FACTOR * samples).
    chunk_rays : int
        At most this many (pixel, sample) slots are made and traced at once.
    progress : callable, optional
        progress(done_pixels, total_pixels) after each chunk.
    fast : bool
        The Dr.Jit implementation (default); False: the numpy reference (same answer).

    Returns
    -------
    SoftLightTruth
        state (H, W) uint8; visibility, irradiance_ratio and their stderr (H, W)
        float32, nan where not evaluated; samples (int, or (H, W) int32 in the
        adaptive mode).
    """
    emitter = _check(light, samples, target_stderr, max_samples, chunk_rays)
    samples = int(samples)
    rounds_max = 1
    if target_stderr is not None:
        cap = ADAPTIVE_MAX_FACTOR * samples if max_samples is None else int(max_samples)
        rounds_max = max(1, min(cap, MAX_ADAPTIVE_SAMPLES) // samples)
    h, w = gb.shape
    pix = _evaluated_pixels(gb, emitter)
    out = _Output.empty(h * w)
    sizes = _replicate_sizes(samples)
    per_chunk = max(1, int(chunk_rays) // (len(sizes) * sizes[0]))
    use_kernel = fast and getattr(ts, "cutouts", None) is None  # the kernel traces opaque triangles only
    tracer = _DrJitRounds(ts, emitter, seed, sizes) if use_kernel else _NumpyRounds(ts, emitter, seed, sizes)
    pos_all = gb.position.reshape(-1, 3)
    nrm_all = gb.normal.reshape(-1, 3)
    for start in range(0, pix.size, per_chunk):
        idx = pix[start:start + per_chunk]
        acc = _Accumulator(len(idx))
        active = np.arange(len(idx))
        for r in range(rounds_max):
            sub = idx[active]
            counts = tracer.round(sub, pos_all[sub], nrm_all[sub], r * len(sizes))
            acc.add(slice(None) if r == 0 else active, _replicate_sums(*counts, sizes), len(sizes), samples)
            if target_stderr is None or r + 1 == rounds_max:
                break
            vis_se, irr_se = acc.stderr(active)
            keep = (acc.potential[active] > 0) & (np.maximum(vis_se, irr_se) > target_stderr)
            active = active[keep]
            if active.size == 0:
                break
        out.store(idx, acc, samples)
        if progress is not None:
            progress(min(start + per_chunk, pix.size), pix.size)
    tracer.close()
    shape = (h, w)
    state = np.full(h * w, BACKGROUND, np.uint8)
    state[pix] = out.state[pix]
    return SoftLightTruth(
        state=state.reshape(shape),
        visibility=out.vis.reshape(shape),
        visibility_stderr=out.vis_se.reshape(shape),
        irradiance_ratio=out.irr.reshape(shape),
        irradiance_ratio_stderr=out.irr_se.reshape(shape),
        samples=samples if target_stderr is None else out.samples.reshape(shape),
        seed=int(seed),
        target_stderr=None if target_stderr is None else float(target_stderr),
    )


def _check(light, samples, target_stderr, max_samples, chunk_rays) -> AreaEmitter:
    if light.kind != "area" or light.emitter is None:
        raise ValueError(f"light {light.index} ({light.name}): not an area light (kind {light.kind!r})")
    if not (isinstance(samples, (int, np.integer)) and 1 <= samples <= MAX_SAMPLES):
        raise ValueError(f"samples {samples}: must be an integer in [1, {MAX_SAMPLES}]")
    if target_stderr is not None and not (math.isfinite(target_stderr) and 0.0 < target_stderr < 1.0):
        raise ValueError(f"target_stderr {target_stderr}: must be a number in (0, 1)")
    if max_samples is not None and not (isinstance(max_samples, (int, np.integer)) and
                                        samples <= max_samples <= MAX_ADAPTIVE_SAMPLES):
        raise ValueError(f"max_samples {max_samples}: must be an integer in [samples, {MAX_ADAPTIVE_SAMPLES}]")
    if not (isinstance(chunk_rays, (int, np.integer)) and chunk_rays >= 1):
        raise ValueError(f"chunk_rays {chunk_rays}: must be an integer >= 1")
    return light.emitter


def _replicate_sizes(samples: int) -> list[int]:
    """`ao.replicate_sizes` with AREA_REPLICATES: K sizes that differ by at most one, largest first."""
    k = min(AREA_REPLICATES, samples)
    return [samples // k + (1 if i < samples % k else 0) for i in range(k)]


def _evaluated_pixels(gb: GBuffer, emitter: AreaEmitter) -> np.ndarray:
    """Flat indices of the pixels that get an estimate: covered, finite position, unit
    normal, and not the emitter itself."""
    n = gb.normal.astype(np.float64)
    with np.errstate(invalid="ignore"):
        normal_ok = (n[..., 0] * n[..., 0] + n[..., 1] * n[..., 1]) + n[..., 2] * n[..., 2] > 0.25  # |n| > 0.5; nan: no
    pos = gb.position
    finite = np.isfinite(pos[..., 0]) & np.isfinite(pos[..., 1]) & np.isfinite(pos[..., 2])
    ok = gb.covered & (gb.shape_id != emitter.shape_id) & finite & normal_ok
    return np.flatnonzero(ok.ravel())


# --------------------------------------------------------------------------- statistics
class _Accumulator:
    """Per pixel of a chunk: replicate count, the sums and cross-sums of the replicate
    means (a, b) and (c, e) for the two ratio estimators, and the total counts."""

    def __init__(self, n: int):
        z = lambda: np.zeros(n)  # noqa: E731
        self.k = np.zeros(n, np.int64)
        self.samples = np.zeros(n, np.int64)
        self.potential = np.zeros(n, np.int64)
        self.visible = np.zeros(n, np.int64)
        self.sa, self.sb, self.saa, self.sab, self.sbb = z(), z(), z(), z(), z()
        self.sc, self.se, self.scc, self.sce, self.see = z(), z(), z(), z(), z()

    _SUMS = ("sa", "sb", "saa", "sab", "sbb", "sc", "se", "scc", "sce", "see")

    def add(self, rows, sums, replicates: int, samples: int) -> None:
        """Add one round of the pixels `rows` (an index array, or a slice for all of them):
        `sums` is what `_replicate_sums` returns."""
        self.k[rows] += replicates
        self.samples[rows] += samples
        self.potential[rows] += sums["potential"]
        self.visible[rows] += sums["visible"]
        for name in self._SUMS:
            getattr(self, name)[rows] += sums[name]

    def estimates(self, rows=slice(None)):
        """(visibility, its stderr, irradiance ratio, its stderr) of the pixels `rows`, float64."""
        k = self.k[rows].astype(np.float64)
        vis, vis_se = _ratio(k, self.sa[rows], self.sb[rows], self.saa[rows], self.sab[rows], self.sbb[rows])
        irr, irr_se = _ratio(k, self.sc[rows], self.se[rows], self.scc[rows], self.sce[rows], self.see[rows])
        return vis, vis_se, irr, irr_se

    def stderr(self, rows):
        _, vis_se, _, irr_se = self.estimates(rows)
        return vis_se, irr_se


def _replicate_sums(P, V, W, S, sizes) -> dict[str, np.ndarray]:
    """Per pixel, the sums over its K replicates that `_Accumulator` keeps: of the
    replicate means a = V / M_k, b = P / M_k, c = S / M_k, e = W / M_k (weights in units
    of 2^-WEIGHT_FRACTION_BITS G_ref) and of their squares and cross products, and the
    total counts. P, V (UInt32) and W, S (UInt64) are Dr.Jit arrays over (pixel,
    replicate) lanes, pixel-major. One kernel, one lane per pixel adding its replicates
    in order; both implementations call it, so equal counts give equal sums."""
    import drjit as dr

    from shadowcheck.truth import variant

    mi = variant.mitsuba()
    F64, U32 = mi.Float64, mi.UInt32
    K = len(sizes)
    base = dr.arange(U32, dr.width(P) // K) * K
    out = {name: F64(0.0) for name in _Accumulator._SUMS}
    out["potential"], out["visible"] = U32(0), U32(0)
    for k, m in enumerate(sizes):
        inv = 1.0 / float(m)
        at = base + k
        v, pp = dr.gather(U32, V, at), dr.gather(U32, P, at)
        a, b = F64(v) * inv, F64(pp) * inv
        c = (F64(dr.gather(mi.UInt64, S, at)) * _Q_UNIT) * inv
        e = (F64(dr.gather(mi.UInt64, W, at)) * _Q_UNIT) * inv
        for name, x in zip(_Accumulator._SUMS, (a, b, a * a, a * b, b * b, c, e, c * c, c * e, e * e)):
            out[name] = out[name] + x
        out["potential"] = out["potential"] + pp
        out["visible"] = out["visible"] + v
    dr.eval(*out.values())
    return {k: np.array(v, np.int64 if k in ("potential", "visible") else np.float64) for k, v in out.items()}


def _upload_counts(P, V, W, S):
    """(n, K) numpy counts and weights as Dr.Jit lane arrays (pixel-major)."""
    from shadowcheck.truth import variant

    mi = variant.mitsuba()
    return (mi.UInt32(np.ascontiguousarray(P, np.uint32).reshape(-1)), mi.UInt32(np.ascontiguousarray(V, np.uint32).reshape(-1)),
            mi.UInt64(np.ascontiguousarray(W, np.uint64).reshape(-1)), mi.UInt64(np.ascontiguousarray(S, np.uint64).reshape(-1)))


def _ratio(k, sa, sb, saa, sab, sbb):
    """R = sum a / sum b and its delta-method standard error from K replicates:
    sqrt(sum (a - R b)^2 / (K (K - 1))) / mean(b); nan where sum b = 0."""
    with np.errstate(divide="ignore", invalid="ignore"):
        r = sa / sb
        q = np.maximum(saa - 2.0 * r * sab + r * r * sbb, 0.0)
        se = np.sqrt(q / (k * (k - 1.0))) / (sb / k)
    se = np.where(k >= 2, se, SINGLE_REPLICATE_STDERR)
    ok = sb > 0
    return np.where(ok, r, np.nan), np.where(ok, se, np.nan)


@dataclass
class _Output:
    state: np.ndarray
    vis: np.ndarray
    vis_se: np.ndarray
    irr: np.ndarray
    irr_se: np.ndarray
    samples: np.ndarray

    @classmethod
    def empty(cls, n: int) -> "_Output":
        nan = lambda: np.full(n, np.nan, np.float32)  # noqa: E731
        return cls(np.full(n, BACKGROUND, np.uint8), nan(), nan(), nan(), nan(), np.zeros(n, np.int32))

    def store(self, idx, acc: _Accumulator, samples: int) -> None:
        vis, vis_se, irr, irr_se = acc.estimates()
        facing = acc.potential == 0
        self.state[idx] = np.where(facing, FACING_AWAY, np.where(
            acc.visible == acc.potential, LIT, np.where(acc.visible == 0, UMBRA, PENUMBRA)))
        for name, x in (("vis", vis), ("vis_se", vis_se), ("irr", irr), ("irr_se", irr_se)):
            getattr(self, name)[idx] = np.where(facing, np.nan, x).astype(np.float32)
        self.samples[idx] = acc.samples


# --------------------------------------------------------------------------- emitter data
#: Emitters with at most this many triangles pick them by comparisons and selects (no gathers).
SELECT_TRIANGLES = 4


def _emitter_arrays(emitter: AreaEmitter) -> dict[str, np.ndarray]:
    """float64 (T, 3) first corners, edges (of the float64 corners) and unit normals rounded
    to float32 (what the kernels gather), the (T,) area CDF, the centroid."""
    tri = emitter.triangles
    return {"v0": tri[:, 0], "e1": tri[:, 1] - tri[:, 0], "e2": tri[:, 2] - tri[:, 0],
            "n": emitter.normals.astype(np.float32).astype(np.float64),
            "cdf": np.asarray(emitter.cdf, np.float64), "c": emitter.centroid}


def _guide_table(cdf: np.ndarray) -> tuple[np.ndarray, int, int]:
    """A guide table for the triangle search: G (a power of two >= 2 T) buckets,
    guide[g] = the triangle holding g / G (G + 1 entries), so the triangle of u in
    bucket g lies in [guide[g], guide[g + 1]]; and the bisection steps that settle the
    widest bucket. Returns (guide uint32, G, steps)."""
    T = len(cdf)
    size = 1 << int(np.ceil(np.log2(2 * T)))
    guide = np.searchsorted(cdf[:-1], np.arange(size + 1) / size, side="right").astype(np.uint32)
    span = int(np.max(guide[1:] - guide[:-1])) + 1  # candidates in the widest bucket
    return guide, size, int(np.ceil(np.log2(span))) if span > 1 else 0


def _radical_inverses(m: int) -> tuple[np.ndarray, np.ndarray]:
    """(radical_inverse_2(j), radical_inverse_3(j)) for j < m, float64 (the second and
    third coordinates of the 3D Hammersley set)."""
    j = np.arange(m)
    phi3 = np.zeros(m)
    scale, rest = 1.0 / 3.0, j.copy()
    while np.any(rest):
        phi3 += (rest % 3) * scale
        rest //= 3
        scale /= 3.0
    return radical_inverse2(j), phi3


def _d2_floor(emitter: AreaEmitter) -> float:
    """Lower limit of |p - centroid|^2 in G_ref (a receiver at the centroid itself)."""
    return (1e-6 * max(emitter.extent, 1e-30)) ** 2


# --------------------------------------------------------------------------- numpy reference
def _end_zone_rays(p, o, dv, y, end_rel):
    """The unit-direction shadow rays of test (c) for `TruthScene._shadow_hits`: (o, d,
    maxt = |y - o| (1 - end_rel)), float64 numpy (the same in both implementations)."""
    length = np.sqrt(dv[:, 0] * dv[:, 0] + dv[:, 1] * dv[:, 1] + dv[:, 2] * dv[:, 2])
    return o, dv / length[:, None], length * (1.0 - end_rel)


class _NumpyRounds:
    """The reference implementation of one round (numpy float64 around TruthScene's
    `occluded` and `_shadow_hits`)."""

    def __init__(self, ts, emitter: AreaEmitter, seed: int, sizes: list[int]):
        self.ts, self.seed, self.sizes = ts, int(seed), list(sizes)
        self.em = _emitter_arrays(emitter)
        self.d2_floor = _d2_floor(emitter)
        self.base = ts.shadow_ray_base_ulps * _HALF_ULP
        self.end_rel = ts.shadow_ray_end_rel

    def close(self) -> None:
        pass

    def samples(self, pixels, pos32, nrm32, kb):
        """Every lane of a round, flat in (pixel, replicate, slot) order: a dict of float64
        arrays (the formulas of the module docstring, in the order the kernels use)."""
        K, M = len(self.sizes), self.sizes[0]
        n = len(pixels)
        em = self.em
        m = np.asarray(self.sizes, np.int64)
        j = np.arange(M)
        slot = np.broadcast_to(j[None, None, :] < m[None, :, None], (n, K, M))
        rot = hash_uniform(self.seed, np.asarray(pixels, np.int64)[:, None, None], (kb + np.arange(K))[None, :, None],
                           np.arange(3)[None, None, :], AREA_STREAM)  # (n, K, 3)
        inv_m = np.array([1.0 / float(x) for x in self.sizes])
        phi2, phi3 = _radical_inverses(M)
        u0 = (j[None, None, :] + 0.5) * inv_m[None, :, None] + rot[..., 0:1]
        u1 = phi2[None, None, :] + rot[..., 1:2]
        u2 = phi3[None, None, :] + rot[..., 2:3]
        u0 = u0 - np.floor(u0)
        u1 = u1 - np.floor(u1)
        u2 = u2 - np.floor(u2)
        t = np.searchsorted(em["cdf"][:-1], u0, side="right")
        su = np.sqrt(u1.astype(np.float32))
        u2f = u2.astype(np.float32)
        a = (su * (1 - u2f)).astype(np.float64)
        b = (su * u2f).astype(np.float64)
        y = [em["v0"][t, c] + a * em["e1"][t, c] + b * em["e2"][t, c] for c in range(3)]
        pp = [pos32[:, c].astype(np.float64)[:, None, None] for c in range(3)]
        nn = [nrm32[:, c].astype(np.float64)[:, None, None] for c in range(3)]
        reach_p = np.maximum(np.maximum(np.abs(pp[0]), np.abs(pp[1])), np.abs(pp[2]))
        s = self.base * reach_p
        o = [pp[c] + s * nn[c] for c in range(3)]
        cen = em["c"]
        q0, q1, q2 = pp[0] - cen[0], pp[1] - cen[1], pp[2] - cen[2]
        d2 = np.maximum(q0 * q0 + q1 * q1 + q2 * q2, self.d2_floor)
        dv = [y[c] - o[c] for c in range(3)]
        len2 = dv[0] * dv[0] + dv[1] * dv[1] + dv[2] * dv[2]
        cr = nn[0] * dv[0] + nn[1] * dv[1] + nn[2] * dv[2]
        ne = [em["n"][t, c] for c in range(3)]
        ce = -(ne[0] * dv[0] + ne[1] * dv[1] + ne[2] * dv[2])
        pot = slot & (cr > 0.0) & (ce > 0.0)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            x = (cr * ce) * (d2 / (len2 * len2))
            q = np.where(pot, np.minimum(x, WEIGHT_CLAMP) * _Q_SCALE, 0.0).astype(np.uint64)
            reach = np.maximum(reach_p, np.maximum(np.maximum(np.abs(y[0]), np.abs(y[1])), np.abs(y[2])))
            g = ((CORE_ULPS * _HALF_ULP) * reach).astype(np.float32)
            sa = g / cr.astype(np.float32)
            sb = np.float32(1.0 - self.end_rel) - g / ce.astype(np.float32)
        shape = (n, K, M)

        def flat3(x):
            return np.stack([np.broadcast_to(c, shape).reshape(-1) for c in x], -1)

        def flat(x):
            return np.broadcast_to(x, shape).reshape(-1)
        return {"p": flat3(pp), "o": flat3(o), "dv": flat3(dv), "y": flat3(y), "pot": flat(pot), "q": flat(q),
                "sa": flat(sa), "sb": flat(sb), "shape": shape}

    def round(self, pixels, pos32, nrm32, kb):
        """Counts (P, V) and weight sums (W, S) per (pixel, replicate) of replicates kb .. kb+K-1."""
        L = self.samples(pixels, pos32, nrm32, kb)
        n, K, M = L["shape"]
        lanes = n * K
        grid = lambda x: x.reshape(lanes, M, *x.shape[1:])  # noqa: E731  (lane, slot, ...)
        pot, o, dv, sa, sb = (grid(L[k]) for k in ("pot", "o", "dv", "sa", "sb"))
        core_ok = sb > sa
        full_m = np.float32(1.0 - self.end_rel)
        H = np.zeros(lanes, np.int64)  # full-ray hits and tested rays so far, per lane
        T = np.zeros(lanes, np.int64)
        occluded = np.zeros((lanes, M), bool)
        undecided = np.zeros((lanes, M), bool)

        def trace(active, use_core):
            out = np.zeros(lanes, bool)
            sel = np.flatnonzero(active)
            if sel.size:
                cs = use_core[sel]
                oo, dd = o[sel, j], dv[sel, j]
                origin = np.where(cs[:, None], oo + sa[sel, j, None].astype(np.float64) * dd, oo)
                maxt = np.where(cs, sb[sel, j] - sa[sel, j], full_m)
                out[sel] = self.ts.occluded(origin, dd, maxt)
            return out

        for j in range(M):  # the slots in order: each lane's test order follows its history
            pj, ok = pot[:, j], core_ok[:, j]
            core_first = (H + H) > T
            first_active = pj & (~core_first | ok)
            first = trace(first_active, core_first)
            hit_full, hit_core = ~core_first & first, core_first & first
            second_active = (hit_full & ok) | (core_first & pj & ~hit_core)
            second = trace(second_active, ~core_first)
            occluded[:, j] = hit_core | (hit_full & second)
            undecided[:, j] = (hit_full & ~second) | (core_first & pj & ~hit_core & second)
            H += occluded[:, j] | undecided[:, j]
            T += pj
        occluded = occluded.reshape(-1)
        und = np.flatnonzero(undecided.reshape(-1))  # slot order
        if und.size:  # (c)
            ro, rd, rm = _end_zone_rays(L["p"][und], L["o"][und], L["dv"][und], L["y"][und], self.end_rel)
            occluded[und] = self.ts._shadow_hits(L["p"][und], ro, rd, rm, targets=L["y"][und]).hit
        vis = (L["pot"] & ~occluded).reshape(L["shape"])
        q = L["q"].reshape(L["shape"])
        P = L["pot"].reshape(L["shape"]).sum(axis=2)
        V = vis.sum(axis=2)
        W = q.sum(axis=2, dtype=np.uint64)
        S = np.where(vis, q, np.uint64(0)).sum(axis=2, dtype=np.uint64)
        return _upload_counts(P, V, W, S)


# --------------------------------------------------------------------------- Dr.Jit implementation
class _DrJitRounds:
    """One round in Dr.Jit, with the reference's float64 (and float32) operations in its
    order.

    One kernel per chunk: one lane per (pixel, replicate) and a symbolic loop over the
    replicate's slots. What depends on the pixel (receiver, origin, G_ref, rotation) is
    made once per lane; per slot the sample, tests (a) and (b) in the lane's order (two
    `ray_test` calls, the second masked to the rays the first left open) and the counts
    and fixed-point weights added to loop registers (no atomics, nothing stored per
    slot). Slots left for (c) are appended to a buffer (stream compaction), then re-made
    (`_flat`, the same operations), read back and traced by `TruthScene._shadow_hits`;
    the visible ones are added to the counts. Lanes that provably serve no potentially
    visible sample (the emitter's bounding sphere behind the tangent plane, or the
    receiver behind a flat emitter) skip their loop. Scene and seed constants are opaque,
    so one compiled kernel serves every chunk, seed and round of a given (N, K, T)."""

    def __init__(self, ts, emitter: AreaEmitter, seed: int, sizes: list[int]):
        import drjit as dr

        from shadowcheck.truth import variant

        self.dr = dr
        self.mi = mi = variant.mitsuba()
        self.ts, self.sizes = ts, list(sizes)
        em = _emitter_arrays(emitter)
        F64, F32, U64 = mi.Float64, mi.Float, mi.UInt64
        T = self.tri_count = len(em["cdf"])
        tri = emitter.triangles
        exact32 = np.array_equal(tri.astype(np.float32).astype(np.float64), tri)
        n32 = emitter.normals.astype(np.float32)
        self.flat_normal = [dr.opaque(F64, float(x)) for x in n32[0]] if np.all(n32 == n32[0]) else None
        if T <= SELECT_TRIANGLES:  # per-triangle constants as opaque scalars
            self.tri = {k: [[dr.opaque(F64, float(x)) for x in np.atleast_1d(row)] for row in np.asarray(em[k])]
                        for k in ("v0", "e1", "e2", "n", "cdf")}
            self.corners32 = None
        else:
            self.tri = {"cdf": F64(np.ascontiguousarray(em["cdf"]))}
            guide, self.guide_size, self.guide_steps = _guide_table(em["cdf"])
            self.tri["guide"] = mi.UInt32(guide)
            if exact32:  # the shape's float32 vertices: gather float32, subtract in float64 (= em's e1, e2)
                self.corners32 = F32(np.ascontiguousarray(tri.astype(np.float32).reshape(-1)))
            else:
                self.corners32 = None
                for k in ("v0", "e1", "e2"):
                    self.tri[k] = F64(np.ascontiguousarray(em[k].reshape(-1)))
            if self.flat_normal is None:
                self.tri["n32"] = F32(np.ascontiguousarray(n32.reshape(-1)))
        self.centroid = [dr.opaque(F64, float(x)) for x in em["c"]]
        self.d2_floor = dr.opaque(F64, _d2_floor(emitter))
        # lanes that no sample can serve (the emitter's bounding sphere behind the tangent
        # plane, or the receiver behind a flat emitter) skip their loop: a conservative test
        corners = tri.reshape(-1, 3)
        radius = float(np.max(np.linalg.norm(corners - em["c"], axis=-1)))
        margin = SKIP_MARGIN_REL * (float(np.max(np.abs(corners))) + radius)
        self.skip = {"radius": dr.opaque(F64, radius * (1.0 + 1e-6)), "margin": dr.opaque(F64, margin)}
        if self.flat_normal is not None:
            depth = float(np.max(np.abs((corners - em["c"]) @ n32[0].astype(np.float64))))
            self.skip["depth"] = dr.opaque(F64, depth + margin)
        self.inv_m = [dr.opaque(F64, 1.0 / float(x)) for x in sorted(set(self.sizes), reverse=True)]
        self.phi2, self.phi3 = (F64(x) for x in _radical_inverses(self.sizes[0]))
        with np.errstate(over="ignore"):
            h0 = int(_mix64(np.uint64(seed) * _GOLDEN + np.uint64(0x632BE59BD9B4E019)))
        self.h0 = dr.opaque(U64, h0)
        self.base = ts.shadow_ray_base_ulps * _HALF_ULP
        self.end_rel = ts.shadow_ray_end_rel
        self.maxt = dr.opaque(F32, float(np.float32(1.0 - self.end_rel)))

    def close(self) -> None:
        self.tri = self.corners32 = None

    def _hash(self, *keys):
        dr, U64, F64 = self.dr, self.mi.UInt64, self.mi.Float64
        hh = U64(self.h0)
        for k in keys:
            hh = _mix64_dr(dr, U64, hh ^ (k * U64(int(_GOLDEN)) + U64(1)))
        return F64(hh >> 11) * (1.0 / (1 << 53))

    def _rotations(self, pixels, kb):
        """The Cranley-Patterson rotations of replicates kb .. kb+K-1 of the pixels, evaluated:
        Float64 [(pixel, replicate, dim)] = hash(seed, pixel, kb + k, dim, AREA_STREAM)."""
        dr, mi = self.dr, self.mi
        U32, U64 = mi.UInt32, mi.UInt64
        K = len(self.sizes)
        i = dr.arange(U32, len(pixels) * K * 3)
        pix_d = U64(np.asarray(pixels, np.uint64))
        rot = self._hash(dr.gather(U64, pix_d, i // (3 * K)), U64((i // 3) % K) + U64(dr.opaque(U32, kb)),
                         U64(i % 3), U64(AREA_STREAM))
        dr.eval(rot)
        return rot

    # -- the two parts of a sample: what depends on (pixel, replicate), and on the slot

    def _lane(self, p, k, px, nr, rot):
        """Per (pixel p, replicate k) of the chunk (UInt32 arrays): receiver, origin, G_ref,
        rotation, slot count and 1 / M_k."""
        dr, mi = self.dr, self.mi
        F64, F32, U32 = mi.Float64, mi.Float, mi.UInt32
        K = len(self.sizes)
        N = int(np.sum(self.sizes))
        longer = k < (N % K)  # replicate k has M slots, the others M - 1 (when N % K != 0)
        mk = U32(N // K) + dr.select(longer, U32(1), U32(0))
        inv_m = self.inv_m[0] if len(self.inv_m) == 1 else dr.select(longer, self.inv_m[0], self.inv_m[1])
        pk = p * K + k
        pp = [F64(dr.gather(F32, px[c], p)) for c in range(3)]
        nn = [F64(dr.gather(F32, nr[c], p)) for c in range(3)]
        reach_p = dr.maximum(dr.maximum(dr.abs(pp[0]), dr.abs(pp[1])), dr.abs(pp[2]))
        s = self.base * reach_p
        o = [pp[c] + s * nn[c] for c in range(3)]
        q0, q1, q2 = (pp[c] - self.centroid[c] for c in range(3))
        d2 = dr.maximum(q0 * q0 + q1 * q1 + q2 * q2, self.d2_floor)
        r = [dr.gather(F64, rot, pk * 3 + c) for c in range(3)]
        # may a sample be potentially visible? (false only where provably none is)
        oc = [self.centroid[c] - o[c] for c in range(3)]
        tol = self.skip["margin"] + SKIP_MARGIN_REL * reach_p
        maybe = (nn[0] * oc[0] + nn[1] * oc[1] + nn[2] * oc[2]) + self.skip["radius"] > -tol
        if self.flat_normal is not None:
            ne = self.flat_normal
            maybe &= -(ne[0] * oc[0] + ne[1] * oc[1] + ne[2] * oc[2]) > -(self.skip["depth"] + tol)
        return {"pp": pp, "nn": nn, "reach_p": reach_p, "o": o, "d2": d2, "rot": r, "mk": mk, "inv_m": inv_m, "pk": pk,
                "maybe": maybe}

    def _triangle(self, u0):
        """Triangle t = #{cdf[i] <= u0, i < T - 1} and getters of its float64 data."""
        dr, mi = self.dr, self.mi
        F64, F32, U32 = mi.Float64, mi.Float, mi.UInt32
        tri, T = self.tri, self.tri_count
        if T <= SELECT_TRIANGLES:
            t = U32(0)
            for i in range(T - 1):
                t += dr.select(tri["cdf"][i][0] <= u0, U32(1), U32(0))

            def get(name, c):
                rows = tri[name]
                val = F64(rows[0][c])
                for i in range(1, T):
                    val = dr.select(t == i, rows[i][c], val)
                return val
            return get
        cdf, guide = tri["cdf"], tri["guide"]
        g = U32(u0 * float(self.guide_size))  # exact: the size is a power of two
        lo = dr.gather(U32, guide, g)  # t lies in [guide[g], guide[g + 1]]
        hi = dr.gather(U32, guide, g + 1)
        for _ in range(self.guide_steps):
            mid = (lo + hi) >> 1
            right = dr.gather(F64, cdf, mid) <= u0
            lo = dr.select(right, mid + 1, lo)
            hi = dr.select(right, hi, mid)
        t = lo
        corners = None
        if self.corners32 is not None:
            corners = [[F64(dr.gather(F32, self.corners32, t * 9 + 3 * v + c)) for c in range(3)] for v in range(3)]

        def get(name, c):
            if name == "n":
                return F64(dr.gather(F32, tri["n32"], t * 3 + c))
            if corners is not None:
                return corners[0][c] if name == "v0" else corners[1 if name == "e1" else 2][c] - corners[0][c]
            return dr.gather(F64, tri[name], t * 3 + c)
        return get

    def _sample(self, lane, j):
        """Slot j (UInt32) of the lanes: the sample y, the ray o -> y (direction y - o,
        unnormalised), potentially visible or not, its fixed-point weight q, and the
        quantities of test (b)."""
        dr, mi = self.dr, self.mi
        F64, F32 = mi.Float64, mi.Float
        u0 = (F64(j) + 0.5) * lane["inv_m"] + lane["rot"][0]
        u1 = dr.gather(F64, self.phi2, j) + lane["rot"][1]
        u2 = dr.gather(F64, self.phi3, j) + lane["rot"][2]
        u0 = u0 - dr.floor(u0)
        u1 = u1 - dr.floor(u1)
        u2 = u2 - dr.floor(u2)
        get = self._triangle(u0)
        su = dr.sqrt(F32(u1))
        u2f = F32(u2)
        a = F64(su * (1 - u2f))
        b = F64(su * u2f)
        y = [get("v0", c) + a * get("e1", c) + b * get("e2", c) for c in range(3)]
        o, nn = lane["o"], lane["nn"]
        dv = [y[c] - o[c] for c in range(3)]
        len2 = dv[0] * dv[0] + dv[1] * dv[1] + dv[2] * dv[2]
        cr = nn[0] * dv[0] + nn[1] * dv[1] + nn[2] * dv[2]
        ne = self.flat_normal if self.flat_normal is not None else [get("n", c) for c in range(3)]
        ce = -(ne[0] * dv[0] + ne[1] * dv[1] + ne[2] * dv[2])
        pot = (j < lane["mk"]) & (cr > 0.0) & (ce > 0.0)
        x = (cr * ce) * (lane["d2"] / (len2 * len2))
        q = mi.UInt64(dr.minimum(x, WEIGHT_CLAMP) * _Q_SCALE)
        return {"y": y, "dv": dv, "pot": pot, "q": q, "cr": cr, "ce": ce}

    def _core(self, lane, smp):
        """Test (b)'s parameters (float32): the core is sa < s < sb along dv."""
        dr, F32 = self.dr, self.mi.Float
        y = smp["y"]
        reach = dr.maximum(lane["reach_p"], dr.maximum(dr.maximum(dr.abs(y[0]), dr.abs(y[1])), dr.abs(y[2])))
        g = F32((CORE_ULPS * _HALF_ULP) * reach)
        return g / F32(smp["cr"]), F32(self.maxt) - g / F32(smp["ce"])

    def _rays(self, lane, smp):
        mi = self.mi
        F32 = mi.Float
        o, dv = lane["o"], smp["dv"]
        d32 = mi.Vector3f(*(F32(c) for c in dv))
        ray = mi.Ray3f(mi.Point3f(*(F32(c) for c in o)), d32)
        ray.maxt = F32(self.maxt)
        sa, sb = self._core(lane, smp)
        sa64 = mi.Float64(sa)
        core = mi.Ray3f(mi.Point3f(*(F32(o[c] + sa64 * dv[c]) for c in range(3))), d32)
        core.maxt = sb - sa
        return ray, core, sb > sa

    def _flat(self, r, px, nr, rot):
        """Slots r (UInt32, (pixel K + k) M + j): their lane and sample, for test (c)."""
        K, M = len(self.sizes), self.sizes[0]
        lk = r // M
        lane = self._lane(lk // K, lk % K, px, nr, rot)
        return lane, self._sample(lane, r % M)

    def _compact(self, cap: int):
        """A counter and a UInt32 buffer of `cap` entries for stream compaction."""
        dr, U32 = self.dr, self.mi.UInt32
        return dr.zeros(U32, 1), dr.empty(U32, cap)

    def _push(self, counter, buffer, value, active) -> None:
        """Append `value` where `active` (in an order that varies from run to run)."""
        dr, U32 = self.dr, self.mi.UInt32
        dr.scatter(buffer, value, dr.scatter_inc(counter, U32(0), active), active)

    def round(self, pixels, pos32, nrm32, kb):
        dr, mi = self.dr, self.mi
        F32, U32, U64 = mi.Float, mi.UInt32, mi.UInt64
        K, M = len(self.sizes), self.sizes[0]
        n = len(pixels)
        px = [F32(np.ascontiguousarray(pos32[:, c])) for c in range(3)]
        nr = [F32(np.ascontiguousarray(nrm32[:, c])) for c in range(3)]
        rot = self._rotations(pixels, kb)
        lk = dr.arange(U32, n * K)
        lane = self._lane(lk // K, lk % K, px, nr, rot)
        undecided, und_slots = self._compact(n * K * M)
        scene, zero, one = self.ts.mi_scene, U32(0), U32(1)

        def pick(cond, a, b):
            ray = mi.Ray3f(mi.Point3f(*(dr.select(cond, a.o[c], b.o[c]) for c in range(3))),
                           mi.Vector3f(*(dr.select(cond, a.d[c], b.d[c]) for c in range(3))))
            ray.maxt = dr.select(cond, a.maxt, b.maxt)
            return ray

        def body(j, P, V, W, S, H, T):
            smp = self._sample(lane, j)
            pot, q = smp["pot"], smp["q"]
            full, core_ray, core_ok = self._rays(lane, smp)
            # Tests (a) and (b), in the order this lane's history favours: "full first"
            # (a miss is final) while at most half of its rays hit, else "core first" (a
            # core hit is final); the numpy reference follows the same order.
            core_first = (H + H) > T
            first_active = pot & (~core_first | core_ok)
            first = scene.ray_test(pick(core_first, core_ray, full), active=first_active) & first_active
            hit_full = ~core_first & first  # (a) hit
            hit_core = core_first & first  # (b) hit
            second_active = (hit_full & core_ok) | (core_first & pot & ~hit_core)
            second = scene.ray_test(pick(core_first, full, core_ray), active=second_active) & second_active
            occluded = hit_core | (hit_full & second)
            open_ = hit_full & ~second | (core_first & pot & ~hit_core & second)  # for test (c)
            seen = pot & ~occluded & ~open_
            self._push(undecided, und_slots, lk * M + j, open_)
            return (j + 1, P + dr.select(pot, one, zero), V + dr.select(seen, one, zero),
                    W + dr.select(pot, q, U64(0)), S + dr.select(seen, q, U64(0)),
                    H + dr.select(occluded | open_, one, zero), T + dr.select(pot, one, zero))

        zeros = lambda t: dr.zeros(t, n * K)  # noqa: E731
        state = (zeros(U32), zeros(U32), zeros(U32), zeros(U64), zeros(U64), zeros(U32), zeros(U32))
        maybe = lane["maybe"]
        _, P, V, W, S, _, _ = dr.while_loop(state, lambda j, *_: (j < M) & maybe, body,
                                            labels=("j", "P", "V", "W", "S", "H", "T"), mode="symbolic")
        dr.eval(P, V, W, S, undecided, und_slots)
        lane = state = maybe = None  # (names the loop body read: released, not deleted)
        n_und = int(undecided[0])
        if n_und:  # test (c) in numpy, for the slots (sorted: the compaction order varies)
            und = np.sort(np.array(und_slots, np.uint32)[:n_und])
            free = self._end_zone(U32(und), px, nr, rot)
            if free[0].size:
                at = U32(free[0].astype(np.uint32))
                dr.scatter_reduce(dr.ReduceOp.Add, V, dr.full(U32, 1, free[0].size), at)
                dr.scatter_reduce(dr.ReduceOp.Add, S, U64(free[1]), at)
        undecided = und_slots = rot = px = nr = None
        return P, V, W, S

    def _end_zone(self, slots, px, nr, rot):
        """Test (c) for the slots (UInt32, sorted): re-made, read back, traced by
        `TruthScene._shadow_hits`. Returns the (pixel, replicate) lane and the weight q of
        each slot found visible (numpy int64, uint64)."""
        dr = self.dr
        lane, smp = self._flat(slots, px, nr, rot)
        parts = [*lane["pp"], *lane["o"], *smp["dv"], *smp["y"]]
        dr.eval(*parts, smp["q"], lane["pk"])
        a = np.stack([np.array(x, np.float64) for x in parts], -1)
        ro, rd, rm = _end_zone_rays(a[:, 0:3], a[:, 3:6], a[:, 6:9], a[:, 9:12], self.end_rel)
        free = ~self.ts._shadow_hits(a[:, 0:3], ro, rd, rm, targets=a[:, 9:12]).hit
        return np.array(lane["pk"], np.int64)[free], np.array(smp["q"], np.uint64)[free]
