"""Dr.Jit kernels for `TruthScene.light` (the hard-light shadow pass), same answer as
the numpy reference `TruthScene._light_numpy`.

Per chunk of covered pixels (`CHUNK_PIXELS`, so the working set does not grow with
the film) one kernel makes the shadow rays from the G-buffer's float32 positions and
normals in float64 with the reference's elementwise operations in its order (origin
`pt + (2^-21 |pt|_max) n`, the direction to a point light and its length, `norm3`'s
order), rounds them once to float32, traces them, and turns the hits into states and
occluder distances; only those two are read back.

Three decisions of the reference go through numpy reductions whose summation order
is build-dependent (`einsum` for n.l and for the receiver-plane distance, BLAS for the
spot cone `to_light @ axis`). The kernel evaluates them in its own order and *re-decides*
in numpy every receiver where the value lies within `MARGIN_ULPS` of the threshold (a
three-term dot product differs between summation orders by at most a few ulps of the
sum of its |terms|), so the answer does not depend on how numpy sums:

- n.l within the margin of 0, or nan (a receiver on the light),
- the spot's cos(angle) within the margin of cos(cutoff), or nan,
- a first hit whose triangle plane passes within the margin of the
  receiver-plane tolerance, or inside it: the reference's skip loop
  (`TruthScene._shadow_hits`) then decides, from the first trace on;
- a first hit on a triangle of a cut-out surface (truth/cutout.py): the reference's
  loop through the holes decides.

Those receivers (typically well under 1 %) get the reference's own code on just
them (`_shadow_rays_of`, `_shadow_hits`: row by row, so the same values). Then the
leak repair: receivers whose lit/shadowed answer differs from a neighbour's are
found over the whole image (in numpy, on one byte per pixel) and re-done with
`_repair_leaks` exactly as the reference does. tests/truth/test_truth_fastpaths.py
compares states and occluder distances with the reference on every bundled scene.
"""

from __future__ import annotations

import numpy as np

from shadowcheck.lights import light_kind
from shadowcheck.model.buffers import BACKGROUND, FACING_AWAY, LIT, OUTSIDE, SHADOWED, GBuffer, LightTruth
from shadowcheck.model.scene import Light
from shadowcheck.truth.hits import occluder_distances

# Receivers per kernel launch: bounds the Dr.Jit working set (~70 bytes per receiver
# in flight: uploaded position and normal, float32 rays, hits, the two results).
CHUNK_PIXELS = 1 << 20
# A decision is re-made in numpy when the kernel's value lies within this many
# float64 ulps (2^-53) of the sum of its terms' magnitudes from the threshold; any
# summation order of three terms, with or without FMA, is within 3 of the exact sum.
MARGIN_ULPS = 64.0
# A receiver the kernel hands to numpy (never a state of the result).
_REDO = 255


def applies(light: Light) -> bool:
    """Does the Dr.Jit pass serve this light's kind?"""
    from shadowcheck.lights.directional import DIRECTIONAL
    from shadowcheck.lights.point import POINT
    from shadowcheck.lights.spot import SPOT

    # these very kinds (a kind derived from them may answer `outside` or `shadow_rays` otherwise)
    return any(light_kind(light) is k for k in (POINT, SPOT, DIRECTIONAL))


def _plane_buffers(ts):
    """Per-TruthScene Dr.Jit copies of what the receiver-plane test reads per triangle."""
    cache = ts.__dict__.get("_fast_light_buffers")
    if cache is None:
        from shadowcheck.truth.fast import _buffers

        mi = ts.mitsuba
        v0, tri_reach = ts._plane_data()
        cache = dict(_buffers(ts))
        cache["v0"] = mi.Float64(np.ascontiguousarray(v0.reshape(-1)))
        cache["reach"] = mi.Float(np.ascontiguousarray(tri_reach))
        ts.__dict__["_fast_light_buffers"] = cache
    return cache


def _light_constants(ts, light: Light, kind) -> list[float]:
    pos = [0.0] * 3 if light.position is None else [float(x) for x in np.asarray(light.position, np.float64)]
    direction = [0.0] * 3 if light.direction is None else [float(x) for x in np.asarray(light.direction, np.float64)]
    cos_cut = float(np.cos(np.radians(light.cutoff_deg))) if kind.name == "spot" else 0.0
    return pos + direction + [cos_cut, 2.0 * ts.scale + 1.0, 1.0 - ts.shadow_ray_end_rel]


def _kernel(ts, kind, consts, P, N, S, m: int, whole, a: int):
    """States (UInt8: BACKGROUND / FACING_AWAY / OUTSIDE / LIT / SHADOWED / _REDO) and
    float32 occluder distances of m pixels (float32 positions P and normals N, flat
    xyz, and Int32 shape ids S of the G-buffer), scattered into the whole-image arrays
    `whole` (state, occ) from flat pixel a on."""
    import drjit as dr

    mi = ts.mitsuba
    F64, F32, U32, I32, B = mi.Float64, mi.Float, mi.UInt32, mi.Int32, mi.Bool
    U8 = dr.uint8_array_t(U32)
    buf = _plane_buffers(ts)
    eps = MARGIN_ULPS * 2.0**-53

    def cst(k):
        return dr.gather(F64, consts, U32(k))

    i3 = dr.arange(U32, m) * 3
    p = [F64(dr.gather(F32, P, i3 + c)) for c in range(3)]
    n = [F64(dr.gather(F32, N, i3 + c)) for c in range(3)]
    covered = S >= 0

    def receiver(S):  # a covered pixel: its state, occluder distance and redo flag
        lp = [cst(c) for c in range(3)]
        if kind.name == "directional":  # kind.to_light: -direction everywhere
            tl = [-cst(3 + c) for c in range(3)]
        else:  # point / spot: (L - p) / norm3(L - p)
            v = [lp[c] - p[c] for c in range(3)]
            dist = dr.sqrt((v[0] * v[0] + v[1] * v[1]) + v[2] * v[2])
            tl = [v[c] / dist for c in range(3)]
        terms = [n[c] * tl[c] for c in range(3)]
        ndl = (terms[0] + terms[1]) + terms[2]
        redo = dr.isnan(ndl) | (dr.abs(ndl) <= eps * (dr.abs(terms[0]) + dr.abs(terms[1]) + dr.abs(terms[2])))
        facing = ~(ndl > 0.0)
        trace = ~facing  # (lanes of this branch that are not covered get `background`'s values)
        state = dr.select(facing, U32(FACING_AWAY), U32(LIT))
        if kind.name == "spot":  # kind.outside: ~(-(to_light @ axis) >= cos(cutoff))
            ax = [cst(3 + c) * tl[c] for c in range(3)]
            cos_angle = -((ax[0] + ax[1]) + ax[2])
            cos_cut = cst(6)
            near = dr.abs(cos_angle - cos_cut) <= eps * (dr.abs(ax[0]) + dr.abs(ax[1]) + dr.abs(ax[2]))
            redo |= trace & (dr.isnan(cos_angle) | near)
            outside = trace & ~(cos_angle >= cos_cut)
            state = dr.select(outside, U32(OUTSIDE), state)
            trace &= ~outside
        active = trace & ~redo

        def traced(state, redo):
            # TruthScene._shadow_rays_of: origin off the surface, then the kind's shadow ray
            amax = dr.maximum(dr.maximum(dr.abs(p[0]), dr.abs(p[1])), dr.abs(p[2]))
            s = (ts.shadow_ray_base_ulps * ts.half_ulp) * amax
            o = [p[c] + s * n[c] for c in range(3)]
            if kind.name == "directional":  # kind.shadow_rays: to_light, reach
                d = tl
                maxt = cst(7)
            else:  # (L - o) / norm3(L - o), length * (1 - end_rel)
                dv = [lp[c] - o[c] for c in range(3)]
                length = dr.sqrt((dv[0] * dv[0] + dv[1] * dv[1]) + dv[2] * dv[2])
                d = [dv[c] / length for c in range(3)]
                maxt = length * cst(8)
            ray = mi.Ray3f(mi.Point3f(*(F32(c) for c in o)), mi.Vector3f(*(F32(c) for c in d)))
            ray.maxt = F32(maxt)
            pi = ts.mi_scene.ray_intersect_preliminary(ray, coherent=B(False), active=active)
            t = F32(pi.t)
            hit = active & dr.isfinite(t) & (maxt > 0.0)
            prim = U32(dr.select(hit, I32(pi.prim_index), 0))
            # TruthScene._through_receiver: |n_tri . (p - v0)| <= 2^-20 max(reach_tri, |p|_max)
            fn = [dr.gather(F64, buf["nrm"], prim * 3 + c, hit) for c in range(3)]
            pv = [fn[c] * (p[c] - dr.gather(F64, buf["v0"], prim * 3 + c, hit)) for c in range(3)]
            off = dr.abs((pv[0] + pv[1]) + pv[2])
            limit = (ts.shadow_ray_plane_ulps * ts.half_ulp) * dr.maximum(F64(dr.gather(F32, buf["reach"], prim, hit)), amax)
            skip = hit & (off <= limit + eps * (dr.abs(pv[0]) + dr.abs(pv[1]) + dr.abs(pv[2])))
            if "cut" in buf:  # a first hit on a cut-out triangle: the reference's loop through its holes
                skip |= hit & (dr.gather(I32, buf["cut"], prim, hit) >= 0)
            blocked = hit & ~skip
            t64 = F64(t)
            e = [o[c] + t64 * d[c] - p[c] for c in range(3)]
            occ = dr.select(blocked, F32(dr.sqrt((e[0] * e[0] + e[1] * e[1]) + e[2] * e[2])), dr.inf)
            return dr.select(blocked, U32(SHADOWED), state), occ, redo | skip

        def untraced(state, redo):  # what `traced` gives a lane that is not active
            return state, F32(dr.inf), redo

        # A symbolic branch: SIMD packets with no traced receiver (outside a spot's cone,
        # facing away, background: ~half of a spot light's packets) skip the shadow ray's
        # float64 set-up, the trace and the receiver-plane test.
        state, occ, redo = dr.if_stmt(args=(state, redo), cond=active, true_fn=traced, false_fn=untraced)
        return state, occ, redo

    def background(S):  # what `receiver` gives a pixel without a surface
        return U32(BACKGROUND), F32(dr.inf), B(False)

    # Symbolic branches (as `traced`): packets of background pixels skip everything
    state, occ, redo = dr.if_stmt(args=(S,), cond=covered, true_fn=receiver, false_fn=background)
    state = U8(dr.select(redo, U32(_REDO), state))
    at = dr.arange(U32, m) + dr.opaque(U32, a)  # opaque: one compiled kernel for every chunk
    dr.scatter(whole["state"], state, at)
    dr.scatter(whole["occ"], occ, at)
    dr.eval()


def light(ts, gb: GBuffer, light: Light) -> LightTruth:
    """`TruthScene.light` in Dr.Jit kernels (point, spot and directional lights)."""
    if gb.position.dtype != np.float32 or gb.normal.dtype != np.float32:  # the kernel reads float32 (as GBuffer says)
        return ts._light_numpy(gb, light)
    import drjit as dr

    mi = ts.mitsuba
    kind = light_kind(light)
    shape = gb.shape
    npx = int(np.prod(shape))
    # whole-image results from Dr.Jit's allocator, written by the chunk kernels (no numpy
    # copy per chunk, no fresh pages to fault in: docs/benchmarks.md 1b, fourth pass)
    whole = {"state": dr.empty(dr.uint8_array_t(mi.UInt32), npx), "occ": dr.empty(mi.Float, npx)}
    # numpy -> Dr.Jit of a contiguous array is a view (no copy)
    pos, nrm = (np.ascontiguousarray(x).reshape(-1) for x in (gb.position, gb.normal))
    sid = np.ascontiguousarray(gb.shape_id, np.int32).reshape(-1)
    consts = mi.Float64(np.asarray(_light_constants(ts, light, kind), np.float64))
    for a in range(0, npx, CHUNK_PIXELS):  # contiguous pixel ranges
        b = min(npx, a + CHUNK_PIXELS)
        _kernel(ts, kind, consts, mi.Float(pos[3 * a:3 * b]), mi.Float(nrm[3 * a:3 * b]), mi.Int32(sid[a:b]),
                b - a, whole, a)
    state_flat, occ_flat = whole["state"].numpy(), whole["occ"].numpy()
    state, occ = state_flat.reshape(shape), occ_flat.reshape(shape)
    pos, nrm = pos.reshape(-1, 3), nrm.reshape(-1, 3)

    def reference(rows, suspect: bool):
        """The reference's own code on the receivers at flat pixels `rows`."""
        p = pos[rows].astype(np.float64)
        n = nrm[rows].astype(np.float64)
        sub, trace, pt, o, d, maxt = ts._shadow_rays_of(p, n, light)
        o_sub = np.full(len(rows), np.inf)
        if trace.any():
            hits = ts._shadow_hits(pt, o, d, maxt)
            if suspect:
                hits = ts._mend_shadow_hits(pt, o, d, maxt, hits, np.ones(len(pt), bool))
            sub[trace] = np.where(hits.hit, SHADOWED, LIT).astype(np.uint8)
            o_sub[trace] = occluder_distances(pt, o, d, hits)
        state_flat[rows] = sub
        occ_flat[rows] = o_sub.astype(np.float32)

    redo = np.flatnonzero(state_flat == _REDO)
    if redo.size:
        reference(redo, False)
    # Leak repair: the reference's neighbour test on the first answers, then its repair.
    suspect = _suspects(state)
    if suspect.size:
        reference(suspect, True)
    return LightTruth(state=state, occluder_distance=occ)


# The light pass's states are BACKGROUND, FACING_AWAY, OUTSIDE, LIT and SHADOWED (its
# _REDO entries are re-made before the neighbour test): among them only a lit/shadowed
# pair XORs to LIT ^ SHADOWED, so one XOR tells a differing pair.
_STATES = (BACKGROUND, FACING_AWAY, OUTSIDE, LIT, SHADOWED)
_PAIR = LIT ^ SHADOWED
assert [(a, b) for a in _STATES for b in _STATES if a ^ b == _PAIR] == [(LIT, SHADOWED), (SHADOWED, LIT)]


def _suspects(state: np.ndarray) -> np.ndarray:
    """Flat indices of the traced pixels (LIT / SHADOWED) with a traced neighbour (of 8)
    whose lit/shadowed answer differs: `trace._differs_from_a_neighbour` on the
    reference's blocked and traced images. The relation is symmetric, so four forward
    offsets of the flat state image (right, down-left, down, down-right) mark both
    pixels of every pair; pairs that wrap from a row's end to the next row's start are
    struck out. Contiguous one-byte passes, buffers reused: ~4 ms at 2048x1536 against
    ~10 ms for 2-D slices (docs/benchmarks.md 1b, fourth pass)."""
    h, w = state.shape
    n = h * w
    flat = np.ascontiguousarray(state).reshape(-1)
    out = np.zeros(n, bool)
    x = np.empty(n, np.uint8)
    pair = x.view(bool)  # the XOR's buffer, overwritten by its own test
    for k, wraps_at in ((1, w - 1), (w - 1, 0), (w, None), (w + 1, w - 1)):
        if k <= 0 or k >= n:
            continue
        m = n - k  # pairs (p, p + k), p < m
        np.bitwise_xor(flat[:m], flat[k:], out=x[:m])
        np.equal(x[:m], _PAIR, out=pair[:m])
        if wraps_at is not None:  # p in column wraps_at: its partner is in the wrong row
            pair[wraps_at:m:w] = False
        out[:m] |= pair[:m]
        out[k:] |= pair[:m]
    return np.flatnonzero(out)
