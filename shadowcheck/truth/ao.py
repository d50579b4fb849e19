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

Rays are generated in numpy (deterministic, independent of chunking: every
random number is a hash of (seed, pixel index, replicate or sample, dimension))
and traced in chunks of at most `chunk_rays` rays.
"""

from __future__ import annotations

import math
from typing import Callable

import numpy as np

from shadowcheck.buffers import AOTruth, GBuffer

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
    if hasattr(target, "occluded") and hasattr(target, "scale"):  # a TruthScene
        occluded = target.occluded
        if extent is None:
            extent = float(target.scale)
    elif hasattr(target, "ray_test"):
        occluded = mitsuba_occluder(target)
        if extent is None:
            extent = scene_extent(target)
    else:
        occluded = target
        if extent is None:
            raise ValueError("extent is required when target is an occlusion callable")
    eps = ray_epsilon(extent)

    h, w = gb.shape
    ao = np.full((h, w), np.nan, np.float32)
    stderr = np.full((h, w), np.nan, np.float32)
    normal_ok = np.linalg.norm(np.nan_to_num(gb.normal.astype(np.float64)), axis=-1) > 0.5  # unit normals
    covered = gb.covered & np.all(np.isfinite(gb.position), axis=-1) & normal_ok
    pix = np.flatnonzero(covered.ravel())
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
