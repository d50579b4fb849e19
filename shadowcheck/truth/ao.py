"""Ray-traced ambient-occlusion truth (Mitsuba / Dr.Jit).

Definition (docs/ao.md, design.md):

    AO_R(x) = (1/pi) * integral over the hemisphere of n of V_R(x, w) cos(theta) dw

with n the geometric normal turned towards the viewer and V_R(x, w) = 1 when a
ray from x along w travels R scene units without a hit. No falloff.

Estimator. Directions are drawn with density cos(theta)/pi, so the estimate is
the plain mean of the 0/1 visibilities. The N samples of a pixel are split into
K = min(AO_REPLICATES, N) independent *replicates*; replicate k is a 2D
Hammersley set of M_k ~ N/K points ((j + 1/2)/M_k, radical_inverse_2(j)) under
its own Cranley-Patterson rotation (a uniform shift mod 1 drawn from a
counter-based hash of (seed, pixel, k)), mapped to the hemisphere by
r = sqrt(u1), phi = 2 pi u2. Each replicate is an unbiased randomised-QMC
estimate; the pixel's AO is the mean of the K replicate means.

Standard error: the spread of the K independent replicate means,
stderr = std(replicate means, ddof=1) / sqrt(K). E[stderr^2] is exactly the
variance of the estimate, whatever the stratification gains (the plain sample
variance of the N visibilities would overstate the error of a stratified set).
With N = 1 there is nothing to compare; the stderr is then the Bernoulli
worst case 0.5.

Ray origins are x + eps * n with eps = AO_EPSILON_REL * (scene bounding-box
diagonal), not `spawn_ray` (whose offset grows with |x|). The loader re-centres
scenes on their bounding box, so |x| <= the extent and eps stays far above
float32 rounding of the hit points (~6e-8 * extent).

Rays are deterministic and independent of chunking: every random number is a
hash of (seed, pixel index, replicate or sample, dimension); they are traced in
chunks of at most `chunk_rays` rays. Two implementations of one estimator:
`_trace_ao_drjit` (the default for a TruthScene or a Mitsuba scene with the
'stratified' sequence) makes the rays, traces them and counts the unoccluded
ones per (pixel, replicate) in one Dr.Jit kernel (a lane per (pixel, replicate),
a loop over its rays), with the same float64 operations
in the same order as the numpy reference `_trace_ao_numpy` (used for occlusion
callables, the 'independent' sequence and `fast=False`; in a scene with cut-outs the
rays that meet one go through the holes in numpy, `_through_holes`): the same hash in
UInt64, Hammersley points by bit reversal, float64 directions rounded once to
float32, and the replicate means count / M_k and their statistics (a second, small
kernel: numpy's float64 operations in numpy's summation order, `_replicate_stats_dr`).
tests/truth/test_truth_fastpaths.py checks both array for array. (Dr.Jit's float64
sin/cos may differ from libm's by an ulp of float64; rounded to float32 such a
difference almost never survives: 0 of 2e6 rounded values differed.)
"""

from __future__ import annotations

import math
from typing import Callable

import numpy as np

from shadowcheck.model.buffers import AOTruth, GBuffer
from shadowcheck.truth.hits import RayHits

# Independent Cranley-Patterson rotations per pixel (replicates of the point set).
AO_REPLICATES = 8
# Ray-origin offset along the normal, as a fraction of the scene's bounding-box diagonal.
AO_EPSILON_REL = 1.0e-5
# Rays per traced chunk (pixels x samples); keeps the working set to a few hundred MB.
AO_CHUNK_RAYS = 1 << 22
# Standard error reported when a pixel has a single sample (std of a Bernoulli variable at p = 1/2).
SINGLE_SAMPLE_STDERR = 0.5

SEQUENCES = ("stratified", "independent")

# An occlusion query: (origins (n, 3) float32, unit directions (n, 3) float32, tmax) -> (n,) bool hit.
Occluder = Callable[[np.ndarray, np.ndarray, float], np.ndarray]


# --------------------------------------------------------------------------- random numbers
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_GOLDEN = np.uint64(0x9E3779B97F4A7C15)


def _mix64(x: np.ndarray) -> np.ndarray:
    """splitmix64's finaliser on uint64 arrays (wraps mod 2^64)."""
    x = (x ^ (x >> np.uint64(30))) * _M1
    x = (x ^ (x >> np.uint64(27))) * _M2
    return x ^ (x >> np.uint64(31))


def hash_uniform(seed: int, *keys) -> np.ndarray:
    """Uniform float64 numbers in [0, 1), a pure function of (seed, keys...).

    keys: integer arrays that broadcast together (pixel index, replicate, dimension, ...).
    Counter-based, so a pixel's numbers do not depend on how the work is chunked.
    """
    with np.errstate(over="ignore"):
        h = _mix64(np.uint64(seed) * _GOLDEN + np.uint64(0x632BE59BD9B4E019))
        for k in keys:
            h = _mix64(h ^ (np.asarray(k).astype(np.uint64) * _GOLDEN + np.uint64(1)))
    return (h >> np.uint64(11)).astype(np.float64) * (1.0 / (1 << 53))


def radical_inverse2(j: np.ndarray) -> np.ndarray:
    """Van der Corput radical inverse in base 2 of non-negative integers (float64)."""
    j = np.asarray(j, np.uint64)
    out = np.zeros(j.shape, np.float64)
    scale = 0.5
    while np.any(j):
        out += (j & np.uint64(1)).astype(np.float64) * scale
        j = j >> np.uint64(1)
        scale *= 0.5
    return out


def hammersley(m: int) -> np.ndarray:
    """The m-point 2D Hammersley set ((j + 1/2)/m, radical_inverse_2(j)), (m, 2) float64."""
    j = np.arange(m)
    return np.stack([(j + 0.5) / m, radical_inverse2(j)], axis=-1)


def replicate_sizes(samples: int) -> list[int]:
    """Samples per replicate: K = min(AO_REPLICATES, samples) sizes that differ by at most one."""
    k = min(AO_REPLICATES, samples)
    return [samples // k + (1 if i < samples % k else 0) for i in range(k)]


def sample_square(seed: int, pixels: np.ndarray, samples: int, sequence: str = "stratified") -> np.ndarray:
    """The (P, N, 2) unit-square samples of the given pixel indices.

    stratified: replicate k occupies columns [sum(M_<k), sum(M_<=k)) and is the
    Hammersley set of M_k points under the rotation hash(seed, pixel, k).
    independent: i.i.d. uniform numbers hash(seed, pixel, sample, dim), for comparison.
    """
    pixels = np.asarray(pixels, np.int64)
    if sequence == "independent":
        s = np.arange(samples)
        return hash_uniform(seed, pixels[:, None, None], s[None, :, None], np.arange(2)[None, None, :], 7)
    if sequence != "stratified":
        raise ValueError(f"sequence {sequence!r}: choose from {SEQUENCES}")
    out = np.empty((len(pixels), samples, 2), np.float64)
    start = 0
    for k, m in enumerate(replicate_sizes(samples)):
        rot = hash_uniform(seed, pixels[:, None], k, np.arange(2)[None, :])  # (P, 2)
        pts = hammersley(m)[None, :, :] + rot[:, None, :]
        out[:, start:start + m] = pts - np.floor(pts)
        start += m
    return out


# --------------------------------------------------------------------------- geometry
def cosine_directions(u: np.ndarray) -> np.ndarray:
    """Unit-square samples (..., 2) -> local directions (..., 3) with density cos(theta)/pi
    about +z (r = sqrt(u1), phi = 2 pi u2)."""
    r = np.sqrt(u[..., 0])
    phi = 2.0 * np.pi * u[..., 1]
    z = np.sqrt(np.maximum(0.0, 1.0 - u[..., 0]))
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=-1)


def orthonormal_basis(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Tangent and bitangent of unit normals (..., 3) (Duff et al. 2017, branchless)."""
    nx, ny, nz = n[..., 0], n[..., 1], n[..., 2]
    sign = np.where(nz >= 0.0, 1.0, -1.0)
    a = -1.0 / (sign + nz)
    b = nx * ny * a
    t = np.stack([1.0 + sign * nx * nx * a, sign * b, -sign * nx], axis=-1)
    bt = np.stack([b, sign + ny * ny * a, -ny], axis=-1)
    return t, bt


def ray_epsilon(extent: float) -> float:
    """Ray-origin offset along the normal for a scene whose bounding-box diagonal is `extent`."""
    return AO_EPSILON_REL * max(float(extent), 1e-30)


def mitsuba_occluder(mi_scene) -> Occluder:
    """An `Occluder` that traces shadow rays (`Scene.ray_test`) in a Mitsuba scene."""
    from shadowcheck.truth import variant

    mi = variant.mitsuba()

    def occluded(origins: np.ndarray, directions: np.ndarray, tmax: float) -> np.ndarray:
        o = np.ascontiguousarray(origins, np.float32)
        d = np.ascontiguousarray(directions, np.float32)
        ray = mi.Ray3f(mi.Point3f(o[:, 0], o[:, 1], o[:, 2]), mi.Vector3f(d[:, 0], d[:, 1], d[:, 2]))
        ray.maxt = mi.Float(np.float32(tmax))
        return np.array(mi_scene.ray_test(ray), dtype=bool)

    return occluded


def scene_extent(mi_scene) -> float:
    """Bounding-box diagonal of a Mitsuba scene (scene units)."""
    bbox = mi_scene.bbox()
    return float(np.linalg.norm(np.array(bbox.max, np.float64) - np.array(bbox.min, np.float64)))


# --------------------------------------------------------------------------- the estimator
def trace_ao(
    target,
    gb: GBuffer,
    *,
    radius: float,
    samples: int,
    seed: int = 0,
    extent: float | None = None,
    sequence: str = "stratified",
    chunk_rays: int = AO_CHUNK_RAYS,
    fast: bool = True,
) -> AOTruth:
    """AO_R truth at the primary hits of a G-buffer.

    Parameters
    ----------
    target : TruthScene, mitsuba Scene or Occluder
        What occludes, in the G-buffer's scene frame: a `TruthScene` (its
        `occluded` any-hit query, extent = its `scale`), a Mitsuba scene (traced
        with `ray_test`, extent from its bounding box) or a callable
        `occluded(origins, directions, tmax) -> bool` (then `extent` is required).
    gb : GBuffer
        Positions (H, W, 3) and viewer-facing geometric normals of the primary hits.
    radius : float
        R, in scene units: a ray that travels R without a hit sees the sky.
    samples : int
        N directions per pixel.
    seed : int
        Sequence seed; the result is a deterministic function of (inputs, seed).
    extent : float, optional
        Scene bounding-box diagonal (sets the ray-origin offset `ray_epsilon`).
    sequence : {'stratified', 'independent'}
        'stratified' (default): replicated, rotated Hammersley sets; 'independent':
        i.i.d. directions, only for measuring what stratification gains.
    chunk_rays : int
        At most this many rays are generated and traced at once.
    fast : bool
        Use the Dr.Jit implementation where it applies (a TruthScene or a Mitsuba
        scene, 'stratified'); False forces the numpy reference (same answer).

    Returns
    -------
    AOTruth
        ao (H, W) float32 in [0, 1] and stderr (H, W) float32 (std of the K
        replicate means / sqrt(K)); both nan on background pixels (and on pixels
        without a unit normal).
    """
    if not (radius > 0 and math.isfinite(radius)):
        raise ValueError(f"radius {radius}: must be a finite number > 0")
    if not (isinstance(samples, (int, np.integer)) and samples >= 1):
        raise ValueError(f"samples {samples}: must be an integer >= 1")
    mi_scene = None  # what the Dr.Jit path traces
    through = None  # a TruthScene with cut-outs: its rays that meet one go through the holes in numpy
    if hasattr(target, "occluded") and hasattr(target, "scale"):  # a TruthScene
        occluded = target.occluded
        if extent is None:
            extent = float(target.scale)
        if len(getattr(target, "triangles", ())) and hasattr(target, "mi_scene"):
            mi_scene = target.mi_scene
            through = target if getattr(target, "cutouts", None) is not None else None
    elif hasattr(target, "ray_test"):
        occluded = mitsuba_occluder(target)
        if extent is None:
            extent = scene_extent(target)
        mi_scene = target
    else:
        occluded = target
        if extent is None:
            raise ValueError("extent is required when target is an occlusion callable")
    eps = ray_epsilon(extent)
    if fast and sequence == "stratified" and mi_scene is not None:
        return _trace_ao_drjit(mi_scene, gb, radius=radius, samples=samples, seed=seed, eps=eps, chunk_rays=chunk_rays,
                               through=through)
    return _trace_ao_numpy(occluded, gb, radius=radius, samples=samples, seed=seed, eps=eps, sequence=sequence,
                           chunk_rays=chunk_rays)


def _covered_pixels_reference(gb: GBuffer) -> np.ndarray:
    """`_covered_pixels` as first written (the reference its tests compare with)."""
    normal_ok = np.linalg.norm(np.nan_to_num(gb.normal.astype(np.float64)), axis=-1) > 0.5  # unit normals
    covered = gb.covered & np.all(np.isfinite(gb.position), axis=-1) & normal_ok
    return np.flatnonzero(covered.ravel())


def _covered_pixels(gb: GBuffer) -> np.ndarray:
    """Flat indices of the pixels that get AO: covered, finite position, unit normal.

    The reference's |nan_to_num(n)| > 0.5 with np.linalg.norm's operations
    (sqrt(add.reduce(n * n, axis=-1)), a 3-term row summed one by one: (x^2 + y^2) + z^2)
    by columns, without the nan_to_num pass: where n is finite nan_to_num changes
    nothing, and the rows that are not finite get the reference's formula on just them."""
    n = gb.normal.reshape(-1, 3)
    x, y, z = (n[:, c].astype(np.float64) for c in range(3))
    norm = np.sqrt((x * x + y * y) + z * z)
    bad = ~np.isfinite(norm)
    if bad.any():
        with np.errstate(over="ignore"):  # inf -> the largest float64, squared
            norm[bad] = np.linalg.norm(np.nan_to_num(n[bad].astype(np.float64)), axis=-1)
    pos = gb.position.reshape(-1, 3)
    covered = gb.covered.reshape(-1) & np.isfinite(pos[:, 0]) & np.isfinite(pos[:, 1]) & np.isfinite(pos[:, 2])
    return np.flatnonzero(covered & (norm > 0.5))


def _ordered_sum(c: list):
    """The sum of 2..8 columns (numpy or Dr.Jit arrays) in numpy 2's order for a row of that
    length (np.add.reduce(a, axis=1) of a contiguous (P, K) array: its pairwise sum adds
    one by one below 8 terms and ((a0 + a1) + (a2 + a3)) + ((a4 + a5) + (a6 + a7)) at 8;
    tests/truth/test_truth_fastpaths.py holds it to numpy)."""
    if len(c) == 8:
        return ((c[0] + c[1]) + (c[2] + c[3])) + ((c[4] + c[5]) + (c[6] + c[7]))
    out = c[0] + c[1]
    for x in c[2:]:
        out = out + x
    return out


def _replicate_stats_dr(mi, seen, sizes: list[int], count: int):
    """AO and stderr (float32 Dr.Jit arrays) of `count` pixels from their unoccluded counts
    per (pixel, replicate) lane, K = len(sizes) >= 2: the numpy reference's counts / M_k,
    means.mean(axis=1) and means.std(axis=1, ddof=1) / sqrt(K) with numpy's float64
    operations in numpy's order (numpy/_core/_methods.py _mean, _var: the row sum, divided
    by K; subtract, square, the row sum, divided by K - 1, sqrt), so only two float32
    numbers per pixel are read back."""
    import drjit as dr

    F64, F32, U32 = mi.Float64, mi.Float, mi.UInt32
    k = len(sizes)
    base = dr.arange(U32, count) * k
    means = [F64(dr.gather(U32, seen, base + i)) / float(m) for i, m in enumerate(sizes)]
    mu = _ordered_sum(means) / float(k)
    dev = [(x - mu) * (x - mu) for x in means]
    std = dr.sqrt(_ordered_sum(dev) / float(k - 1))
    ao, se = F32(mu), F32(std / math.sqrt(k))
    dr.eval(ao, se)
    return ao, se


def _trace_ao_numpy(occluded: Occluder, gb: GBuffer, *, radius, samples, seed, eps, sequence, chunk_rays) -> AOTruth:
    """The reference implementation of `trace_ao` (numpy rays, any occlusion query)."""
    h, w = gb.shape
    ao = np.full((h, w), np.nan, np.float32)
    stderr = np.full((h, w), np.nan, np.float32)
    pix = _covered_pixels(gb)
    if pix.size == 0:
        return AOTruth(ao=ao, stderr=stderr, radius=float(radius), samples=int(samples), seed=int(seed))
    pos_all = gb.position.reshape(-1, 3).astype(np.float64)
    nrm_all = gb.normal.reshape(-1, 3).astype(np.float64)
    sizes = replicate_sizes(int(samples))
    bounds = np.cumsum([0] + sizes)
    per_chunk = max(1, int(chunk_rays) // int(samples))
    ao_flat = ao.reshape(-1)
    se_flat = stderr.reshape(-1)

    for start in range(0, pix.size, per_chunk):
        idx = pix[start:start + per_chunk]
        n = nrm_all[idx]
        n /= np.linalg.norm(n, axis=-1, keepdims=True)
        t, b = orthonormal_basis(n)
        local = cosine_directions(sample_square(seed, idx, samples, sequence))  # (P, N, 3)
        dirs = local[..., 0:1] * t[:, None] + local[..., 1:2] * b[:, None] + local[..., 2:3] * n[:, None]
        origins = pos_all[idx] + eps * n  # float64, rounded once to float32 below
        o = np.repeat(origins.astype(np.float32), samples, axis=0)
        hit = occluded(o, dirs.reshape(-1, 3).astype(np.float32), float(radius)).reshape(len(idx), samples)
        vis = (~hit).astype(np.float64)
        means = np.stack([vis[:, bounds[k]:bounds[k + 1]].mean(axis=1) for k in range(len(sizes))], axis=1)
        ao_flat[idx] = means.mean(axis=1)
        if len(sizes) >= 2:
            se_flat[idx] = means.std(axis=1, ddof=1) / math.sqrt(len(sizes))
        else:
            se_flat[idx] = SINGLE_SAMPLE_STDERR
    return AOTruth(ao=ao, stderr=stderr, radius=float(radius), samples=int(samples), seed=int(seed))


# --------------------------------------------------------------------------- Dr.Jit implementation
def _mix64_dr(dr, U64, x):
    """`_mix64` on Dr.Jit UInt64 (wraps mod 2^64)."""
    x = (x ^ (x >> 30)) * U64(int(_M1))
    x = (x ^ (x >> 27)) * U64(int(_M2))
    return x ^ (x >> 31)


def _reverse_bits32(v):
    """Bit reversal of UInt32 values (radical inverse base 2 = reverse / 2^32, exact in float64)."""
    v = ((v >> 1) & 0x55555555) | ((v & 0x55555555) << 1)
    v = ((v >> 2) & 0x33333333) | ((v & 0x33333333) << 2)
    v = ((v >> 4) & 0x0F0F0F0F) | ((v & 0x0F0F0F0F) << 4)
    v = ((v >> 8) & 0x00FF00FF) | ((v & 0x00FF00FF) << 8)
    return (v >> 16) | (v << 16)


def _through_holes(mi, ts, seen, counter, kept, o, samples: int, sizes: list[int], radius: float):
    """The chunk's rays set aside on cut-out triangles (`_trace_ao_drjit`), in the reference's
    ray order, through the holes (`TruthCutouts.intersect` from their first hits, as
    `TruthScene.occluded` answers the reference); their lanes' counts gain the unoccluded."""
    n = int(counter.numpy()[0])
    if n == 0:
        return seen
    key = kept["key"].numpy()[:n].astype(np.int64)
    order = np.argsort(key)  # the slots' order varies from run to run; the reference's does not
    key = key[order]
    d = kept["d"].numpy()[:3 * n].reshape(n, 3)[order]
    first = RayHits(kept["t"].numpy()[:n][order], kept["prim"].numpy()[:n][order].astype(np.int64),
                    kept["uv"].numpy()[:2 * n].reshape(n, 2)[order])
    pixel, sample = key // samples, key % samples
    origins = np.stack([np.asarray(c.numpy()) for c in (o.x, o.y, o.z)], -1)  # per lane (pixel, replicate)
    K = len(sizes)
    replicate = np.searchsorted(np.cumsum(sizes), sample, side="right")
    lane = pixel * K + replicate
    final = ts.cutouts.intersect(ts, origins[lane], d, radius, first=first)
    counts = seen.numpy().astype(np.int64)
    np.add.at(counts, lane, (~final.hit).astype(np.int64))
    return mi.UInt32(counts.astype(np.uint32))


def _trace_ao_drjit(mi_scene, gb: GBuffer, *, radius, samples, seed, eps, chunk_rays, through=None) -> AOTruth:
    """`trace_ao` ('stratified') with rays made, traced and counted in one Dr.Jit kernel.

    One lane per (pixel p, replicate k) of a chunk, lane = p * K + k: it makes what its
    M_k rays share once (the rotation hash(seed, pixel, k), the normal normalised, its
    basis, the origin x + eps n rounded once to float32), then a symbolic loop over
    j < M_k makes ray j (Hammersley point + rotation mod 1, cosine direction, the basis
    product rounded once to float32), traces it and counts it when unoccluded. Every
    float64 operation is the numpy reference's, in its order (sample_square,
    cosine_directions, orthonormal_basis, the basis product); count / M_k is exactly
    numpy's mean of the 0/1 visibilities, and the replicate statistics are numpy's
    (`_replicate_stats_dr`). (The per-ray form, one lane per ray with a scatter-add of the
    counts, made the shared values once per ray: ~20 % slower end to end.)

    through: a TruthScene with cut-outs (truth/cutout.py). Its rays are then traced for
    their closest hit: none is unoccluded, one on an opaque triangle occluded, and one on a
    cut-out triangle is set aside (its key, direction and hit) and, after the chunk, goes
    through the holes in `TruthCutouts.intersect(..., first=...)` with the others of its
    chunk in the reference's ray order (pixel, then sample), the numpy reference's own batch;
    the unoccluded ones are added to their lanes' counts.
    """
    import drjit as dr

    from shadowcheck.truth import variant

    mi = variant.mitsuba()
    F64, F32, U32, U64 = mi.Float64, mi.Float, mi.UInt32, mi.UInt64
    h, w = gb.shape
    ao = np.full((h, w), np.nan, np.float32)
    stderr = np.full((h, w), np.nan, np.float32)
    pix = _covered_pixels(gb)
    if pix.size == 0:
        return AOTruth(ao=ao, stderr=stderr, radius=float(radius), samples=int(samples), seed=int(seed))
    samples = int(samples)
    sizes = replicate_sizes(samples)
    K = len(sizes)
    m_per_col = np.asarray(sizes, np.float64)
    with np.errstate(over="ignore"):
        h0 = int(_mix64(np.uint64(seed) * _GOLDEN + np.uint64(0x632BE59BD9B4E019)))
    golden = int(_GOLDEN)
    pos_all = gb.position.reshape(-1, 3)
    nrm_all = gb.normal.reshape(-1, 3)
    per_chunk = max(1, int(chunk_rays) // samples)
    ao_flat = ao.reshape(-1)
    se_flat = stderr.reshape(-1)
    # Scene constants as opaque values: one compiled kernel for every scene and seed.
    eps_d = dr.opaque(F64, float(eps))
    h0_d = dr.opaque(U64, h0)
    maxt_d = dr.opaque(F32, float(np.float32(radius)))
    sizes_d = U32(np.asarray(sizes, np.uint32))

    def hash_uniform_dr(*keys):
        hh = U64(h0_d)
        for k in keys:
            hh = _mix64_dr(dr, U64, hh ^ (k * U64(golden) + U64(1)))
        return F64(hh >> 11) * (1.0 / (1 << 53))

    for start in range(0, pix.size, per_chunk):
        idx = pix[start:start + per_chunk]
        count = len(idx)
        pos_d = [F32(np.ascontiguousarray(pos_all[idx, c])) for c in range(3)]
        nrm_d = [F32(np.ascontiguousarray(nrm_all[idx, c])) for c in range(3)]
        pix_d = U64(idx.astype(np.uint64))
        lane = dr.arange(U32, count * K)
        p = lane // K
        k = lane % K
        m_u = dr.gather(U32, sizes_d, k)
        m = F64(m_u)
        # the rotation of replicate k (sample_square's hash_uniform(seed, pixel, k, dim))
        pixel = dr.gather(U64, pix_d, p)
        k64 = U64(k)
        rot1 = hash_uniform_dr(pixel, k64, U64(0))
        rot2 = hash_uniform_dr(pixel, k64, U64(1))
        # the normal, normalised as np.linalg.norm does ((x^2 + y^2) + z^2), and its basis
        nx, ny, nz = (F64(dr.gather(F32, c, p)) for c in nrm_d)
        norm = dr.sqrt(nx * nx + ny * ny + nz * nz)
        nx, ny, nz = nx / norm, ny / norm, nz / norm
        sign = dr.select(nz >= 0.0, 1.0, -1.0)
        a = -1.0 / (sign + nz)
        bb = nx * ny * a
        tx, ty, tz = 1.0 + sign * nx * nx * a, sign * bb, -sign * nx
        bx, by, bz = bb, sign + ny * ny * a, -ny
        px, py, pz = (F64(dr.gather(F32, c, p)) for c in pos_d)
        o = mi.Point3f(F32(px + eps_d * nx), F32(py + eps_d * ny), F32(pz + eps_d * nz))
        maxt = F32(maxt_d)

        if through is not None:
            from shadowcheck.truth.fast import _buffers

            cut_d = _buffers(through)["cut"]  # per triangle: its cut-out (-1: opaque)
            slots = count * samples  # at most every ray of the chunk (pages are touched only when written)
            counter = dr.zeros(U32, 1)
            kept = {"key": dr.empty(U32, slots), "d": dr.empty(F32, 3 * slots), "t": dr.empty(F32, slots),
                    "prim": dr.empty(mi.Int32, slots), "uv": dr.empty(F32, 2 * slots)}
            first_sample = dr.gather(U32, U32(np.cumsum([0] + sizes[:-1]).astype(np.uint32)), k)
            dr.eval(o)  # the lanes' origins, read back for the rays set aside

        def ray_j(j, seen):
            # sample_square: Hammersley ((j + 1/2) / M_k, radical_inverse_2(j)) + rotation, mod 1
            u1 = (F64(j) + 0.5) / m + rot1
            u2 = F64(_reverse_bits32(j)) * (1.0 / 4294967296.0) + rot2
            u1 = u1 - dr.floor(u1)
            u2 = u2 - dr.floor(u2)
            # cosine_directions, then the basis product
            rr = dr.sqrt(u1)
            phi = float(2.0 * np.pi) * u2  # the reference's (2 pi) * u2, a Python float (not np.float64 * array)
            lx, ly, lz = rr * dr.cos(phi), rr * dr.sin(phi), dr.sqrt(dr.maximum(0.0, 1.0 - u1))
            d = mi.Vector3f(F32(lx * tx + ly * bx + lz * nx), F32(lx * ty + ly * by + lz * ny),
                            F32(lx * tz + ly * bz + lz * nz))
            ray = mi.Ray3f(o, d)
            ray.maxt = maxt
            if through is None:
                hit = mi_scene.ray_test(ray)
                return j + 1, seen + dr.select(hit, U32(0), U32(1))
            pi = mi_scene.ray_intersect_preliminary(ray, coherent=mi.Bool(False))
            hit = dr.isfinite(pi.t)
            prim = dr.select(hit, mi.Int32(pi.prim_index), -1)
            aside = hit & (dr.gather(mi.Int32, cut_d, U32(dr.select(hit, prim, 0)), hit) >= 0)
            at = dr.scatter_inc(counter, U32(0), aside)
            dr.scatter(kept["key"], p * samples + first_sample + j, at, aside)  # the reference's ray index
            dr.scatter(kept["d"], d, at, aside)
            dr.scatter(kept["t"], F32(pi.t), at, aside)
            dr.scatter(kept["prim"], prim, at, aside)
            dr.scatter(kept["uv"], mi.Point2f(pi.prim_uv), at, aside)
            return j + 1, seen + dr.select(hit, U32(0), U32(1))  # set aside: occluded until numpy says

        _, seen = dr.while_loop(state=(U32(0), dr.zeros(U32, count * K)), cond=lambda j, seen: j < m_u, body=ray_j)
        dr.eval(seen)
        if through is not None:
            seen = _through_holes(mi, through, seen, counter, kept, o, samples, sizes, float(radius))
        if K >= 2:
            ao_d, se_d = _replicate_stats_dr(mi, seen, sizes, count)
            ao_flat[idx] = ao_d.numpy()
            se_flat[idx] = se_d.numpy()
        else:
            ao_flat[idx] = np.array(seen, dtype=np.float64) / m_per_col[0]
            se_flat[idx] = SINGLE_SAMPLE_STDERR
        del seen
    return AOTruth(ao=ao, stderr=stderr, radius=float(radius), samples=int(samples), seed=int(seed))
