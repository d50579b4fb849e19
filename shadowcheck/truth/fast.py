"""Dr.Jit kernels for `TruthScene.gbuffer` (the primary pass), same answer as the
numpy reference `TruthScene._gbuffer_numpy`.

Everything between the view and the G-buffer runs in Dr.Jit (multi-threaded,
no (H, W, 3) numpy temporaries): the primary rays from the pixel index in
float64 with the very operations of `camera.primary_rays` (and of numpy's
matmul there, which on BLAS builds with FMA is fma(1, m2, fma(ly, m1, lx m0)):
a probe of a few rows against `camera.primary_rays(view, rows)` picks the form
that is bit-identical, or uploads numpy's rays when none is), rounded once to
float32 as `TruthScene._rays` does; one coherent trace, and in the same kernel
hit points from float64 barycentrics, the viewer-facing float64 face normals, the
eye distance and the shape ids; then the depth-spike leak test of `_spikes`
(float64 comparison with the same padding); the few suspects (hundreds) re-traced
by `TruthScene._repair_leaks` itself in numpy (float64 rays) and their records
re-made by the same kernel code. Only the G-buffer (and the ray parameter, for the
spike test) is read back, chunk by chunk (`CHUNK_PIXELS`: the working set does not
grow with the film). View constants are opaque, so one
compiled kernel serves every view. tests/truth/test_truth_fastpaths.py compares the
result with the reference array for array (bit-identical on the test scenes).
Perspective views only; `gbuffer` uses the reference for the others. In a scene with
cut-outs every chunk is traced first, then the rays whose first hit lies on a cut-out
triangle go through the holes in the reference's loop (one batch for the whole image,
as the reference has it), then the spike tests run.
"""

from __future__ import annotations

import numpy as np

from shadowcheck.model import camera
from shadowcheck.model.buffers import GBuffer
from shadowcheck.truth.hits import LEAK_DEPTH_JUMP, RayHits

PROBE_ROWS = 3


def _buffers(ts):
    """Per-TruthScene Dr.Jit copies of the triangles, face normals and shape ids, and in a
    scene with cut-outs each triangle's cut-out ("cut", -1: opaque; the light and AO kernels
    set aside the rays that hit one)."""
    cache = ts.__dict__.get("_fast_buffers")
    if cache is None:
        mi = ts.mitsuba
        cache = {
            "tri": mi.Float(np.ascontiguousarray(ts.triangles.reshape(-1))),
            "nrm": mi.Float64(np.ascontiguousarray(ts.face_normals.reshape(-1))),
            "ids": mi.Int32(np.ascontiguousarray(ts.shape_ids)),
        }
        if ts.cutouts is not None:
            cache["cut"] = mi.Int32(np.ascontiguousarray(ts.cutouts.tri_cutout, np.int32))
        ts.__dict__["_fast_buffers"] = cache
    return cache


def _world_dir(dr, m, lx, ly, row, fused):
    """Row `row` of local @ m3.T with local = (lx, ly, 1)."""
    if fused:  # what BLAS with FMA computes: acc = fma(x_k, m_k, acc), acc = x_0 m_0
        return dr.fma(1.0, m[row][2], dr.fma(ly, m[row][1], lx * m[row][0]))
    return lx * m[row][0] + ly * m[row][1] + m[row][2]


def _view_constants(ts, view):
    """The view's float64 constants as one opaque Dr.Jit array (one upload per call,
    and no kernel is recompiled for another view)."""
    mt = view.to_world
    tx, ty = camera.tan_half_fov(view)
    ox, oy = view.principal_point
    vals = [mt[r, c] for r in range(3) for c in range(4)] + [tx, ty, ox, oy, view.width, view.height, view.near, view.far]
    return ts.mitsuba.Float64(np.asarray(vals, np.float64))


def _film_tables(ts, view, consts):
    """The film-plane x of each column and y of each row (evaluated Float64 arrays), with
    camera.primary_rays' operations. lx depends on the column only, ly on the row only:
    these tables spare each ray two float64 divisions, which cost as much as the rest of
    its set-up."""
    import drjit as dr

    mi = ts.mitsuba
    F64, U32 = mi.Float64, mi.UInt32

    def cst(k):
        return dr.gather(F64, consts, U32(k))

    tx, ty, ox, oy, wf, hf = (cst(12 + k) for k in range(6))
    col, row = F64(dr.arange(U32, view.width)), F64(dr.arange(U32, view.height))
    lx_of = (1.0 - 2.0 * ((col + 0.5) / wf + ox)) * tx
    ly_of = (1.0 - 2.0 * ((row + 0.5) / hf + oy)) * ty
    dr.eval(lx_of, ly_of)
    return lx_of, ly_of


def _perspective_rays(ts, view, rows_idx, fused, consts=None, tables=None):
    """float64 rays (o, d, maxt) of the given flat pixel indices (UInt32), as
    camera.primary_rays + gbuffer compute them: o = eye + d t_min, maxt = t_max - t_min.
    tables: the view's `_film_tables` (made here when not given)."""
    import drjit as dr

    mi = ts.mitsuba
    F64, U32 = mi.Float64, mi.UInt32
    if consts is None:
        consts = _view_constants(ts, view)
    lx_of, ly_of = tables if tables is not None else _film_tables(ts, view, consts)

    def cst(k):
        return dr.gather(F64, consts, U32(k))

    m = [[cst(4 * r + c) for c in range(3)] for r in range(3)]
    eye = [cst(4 * r + 3) for r in range(3)]
    wf, near, far = cst(16), cst(18), cst(19)
    # row and column without an integer division (AVX has none: it runs lane by lane):
    # (index + 1/2) / width lies at least 1/(2 width) from an integer, and the product
    # with the rounded reciprocal is within 2^-51 (index + 1) / width of it
    j = U32(dr.floor((F64(rows_idx) + 0.5) * (1.0 / wf)))
    i = rows_idx - j * U32(wf)
    lx = dr.gather(F64, lx_of, i)
    ly = dr.gather(F64, ly_of, j)
    wx, wy, wz = (_world_dir(dr, m, lx, ly, r, fused) for r in range(3))
    per_z = dr.sqrt(wx * wx + wy * wy + wz * wz)
    d = [wx / per_z, wy / per_z, wz / per_z]
    t_min = near * per_z
    t_max = far * per_z
    o = [eye[r] + d[r] * t_min for r in range(3)]
    return o, d, t_max - t_min


_FORMS = [True, False]  # the form that matched last is tried first


def _pick_ray_form(ts, view, consts=None, tables=None):
    """True/False: the fused/plain form reproduces camera.primary_rays bit for bit on
    probe rows; None: neither does (then numpy's rays are uploaded)."""
    import drjit as dr

    mi = ts.mitsuba
    h, w = view.height, view.width
    rows = np.unique(np.linspace(0, h - 1, PROBE_ROWS).astype(np.int64))
    origins, dirs, t_min, t_max = camera.primary_rays(view, rows)
    ref_o = (origins + dirs * t_min[..., None]).reshape(-1, 3)
    ref_d = dirs.reshape(-1, 3)
    ref_m = (t_max - t_min).reshape(-1)
    flat = (rows[:, None] * w + np.arange(w)[None, :]).reshape(-1).astype(np.uint32)
    for fused in list(_FORMS):
        o, d, maxt = _perspective_rays(ts, view, mi.UInt32(flat), fused, consts, tables)
        dr.eval(o, d, maxt)
        same = (np.array_equal(np.stack([np.array(c) for c in o], -1), ref_o)
                and np.array_equal(np.stack([np.array(c) for c in d], -1), ref_d)
                and np.array_equal(np.array(maxt), ref_m))
        if same:
            if _FORMS[0] != fused:
                _FORMS.reverse()
            return fused
    return None


# Pixels per chunk (a power of two): bounds the Dr.Jit working set beyond the whole-image
# results (12 bytes per pixel of the chunk: the hits' triangle and barycentrics, kept for
# its leak repair). 2^18 would save ~15 B/px at 1024x768 and cost 10-20 % of the G-buffer's
# time (a repair and its sync per chunk).
CHUNK_PIXELS = 1 << 20


def _hit_records(mi, buf, consts, d, t, prim, b1, b2):
    """The G-buffer of hits (float32 t, Int32 prim (-1: none), float32 barycentrics) of
    rays with float64 directions d: positions from float64 barycentrics on the float32
    triangle, the face normal turned to the viewer, the eye distance, the shape id.
    A symbolic branch: SIMD packets of misses only (sky) skip the records' float64 work."""
    import drjit as dr

    F64, F32, U32, I32 = mi.Float64, mi.Float, mi.UInt32, mi.Int32
    hit = prim >= 0

    def records(d0, d1, d2, prim, b1, b2):
        pidx = U32(dr.select(hit, prim, 0))
        c1, c2 = F64(b1), F64(b2)
        v = [[F64(dr.gather(F32, buf["tri"], pidx * 9 + (3 * k + c), hit)) for c in range(3)] for k in range(3)]
        pos = [(1.0 - c1 - c2) * v[0][c] + c1 * v[1][c] + c2 * v[2][c] for c in range(3)]
        nrm = [dr.gather(F64, buf["nrm"], pidx * 3 + c, hit) for c in range(3)]
        flip = (nrm[0] * d0 + nrm[1] * d1 + nrm[2] * d2) > 0.0
        nrm = [dr.select(hit, F32(dr.select(flip, -x, x)), 0.0) for x in nrm]
        rel = [pos[c] - dr.gather(F64, consts, U32(4 * c + 3)) for c in range(3)]  # view.eye = to_world[:3, 3]
        depth = dr.select(hit, F32(dr.sqrt(rel[0] * rel[0] + rel[1] * rel[1] + rel[2] * rel[2])), dr.inf)
        pos = [dr.select(hit, F32(x), dr.nan) for x in pos]
        sid = dr.select(hit, dr.gather(I32, buf["ids"], pidx, hit), -1)
        return depth, mi.Vector3f(*pos), mi.Vector3f(*nrm), sid

    def misses(d0, d1, d2, prim, b1, b2):  # what `records` gives a lane without a hit
        return F32(dr.inf), mi.Vector3f(dr.nan), mi.Vector3f(0.0), I32(-1)

    return dr.if_stmt(args=(d[0], d[1], d[2], prim, b1, b2), cond=hit, true_fn=records, false_fn=misses)


def _store(dr, whole, rec, t, at):
    """Scatters hit records (and ray parameters t, if given) of the pixels at flat
    indices `at` into the whole-image arrays: xyz interleaved, as (H, W, 3) reads them."""
    depth, pos, nrm, sid = rec
    dr.scatter(whole["depth"], depth, at)
    dr.scatter(whole["sid"], sid, at)
    # one scatter of a 3-vector per target: three scalar scatters into one target
    # would each get a kernel of their own (recomputing the records)
    dr.scatter(whole["pos"], pos, at)
    dr.scatter(whole["nrm"], nrm, at)
    if t is not None:
        dr.scatter(whole["t"], t, at)


def gbuffer(ts, view) -> GBuffer:
    """`TruthScene.gbuffer` in Dr.Jit kernels (perspective views), in chunks of pixels.

    Chunks are ranges of flat pixel indices that start at multiples of CHUNK_PIXELS (a
    power of two), so Embree meets the very ray packets of one whole-image trace (exact
    ties, as between coplanar triangles, are decided by the packet: other packets could
    pick the other triangle). Per chunk one kernel makes the rays, traces them, turns
    the raw hits into the G-buffer and scatters it into whole-image Dr.Jit arrays (from
    Dr.Jit's allocator: no numpy copy per chunk, no fresh pages to fault in, which cost
    as much as the kernels: docs/benchmarks.md 1b, fourth pass); once the next chunk's
    ray parameters are stored, a second kernel finds the chunk's depth spikes
    (`trace._spikes`); their few rays are repaired by `TruthScene._repair_leaks` and
    their records re-made by the same kernel code. The G-buffer is numpy views of
    those arrays."""
    import drjit as dr

    mi = ts.mitsuba
    F64, F32, U32, I32 = mi.Float64, mi.Float, mi.UInt32, mi.Int32
    h, w = view.height, view.width
    n = h * w
    buf = _buffers(ts)
    consts = _view_constants(ts, view)
    tables = _film_tables(ts, view, consts)  # once per view, not per chunk
    form = _pick_ray_form(ts, view, consts, tables)
    # a power of two, and more than the two rows the spike test reads around a pixel
    chunk = 1 << (max(int(CHUNK_PIXELS), 2 * (w + 1)) - 1).bit_length()
    # every pixel is written by its chunk's kernel; t: ray parameters, for the spike test
    whole = {"depth": dr.empty(F32, n), "pos": dr.empty(F32, 3 * n), "nrm": dr.empty(F32, 3 * n),
             "sid": dr.empty(I32, n), "t": dr.empty(F32, n)}

    def trace(a, b):
        if form is None:  # numpy's rays of the rows that hold [a, b), uploaded
            ra, rb = a // w, -(-b // w)
            origins, dirs, t_min, t_max = camera.primary_rays(view, np.arange(ra, rb))
            cut = slice(a - ra * w, b - ra * w)
            o64 = (origins + dirs * t_min[..., None]).reshape(-1, 3)[cut]
            d64 = dirs.reshape(-1, 3)[cut]
            o_all = [F64(np.ascontiguousarray(o64[:, c])) for c in range(3)]
            d_all = [F64(np.ascontiguousarray(d64[:, c])) for c in range(3)]
            m_all = F64(np.ascontiguousarray((t_max - t_min).reshape(-1)[cut]))
            del origins, dirs, t_min, t_max, o64, d64
            dr.eval(o_all, d_all, m_all)

            def rays_of(sel):  # sel: UInt32 indices into [a, b)
                return ([dr.gather(F64, c, sel) for c in o_all], [dr.gather(F64, c, sel) for c in d_all],
                        dr.gather(F64, m_all, sel))
        else:
            base = dr.opaque(U32, a)  # opaque: one compiled kernel for every chunk

            def rays_of(sel):  # recomputed (the same operations, so the same values)
                return _perspective_rays(ts, view, sel + base, form, consts, tables)

        local = dr.arange(U32, b - a)
        o, d, maxt = rays_of(local)
        ray = mi.Ray3f(mi.Point3f(*(F32(c) for c in o)), mi.Vector3f(*(F32(c) for c in d)))
        ray.maxt = F32(maxt)
        pi = ts.mi_scene.ray_intersect_preliminary(ray, coherent=mi.Bool(True))
        valid = dr.isfinite(pi.t)
        t = dr.select(valid, F32(pi.t), dr.inf)
        prim = dr.select(valid, I32(pi.prim_index), -1)
        b1 = dr.select(valid, F32(pi.prim_uv.x), 0.0)
        b2 = dr.select(valid, F32(pi.prim_uv.y), 0.0)
        _store(dr, whole, _hit_records(mi, buf, consts, d, t, prim, b1, b2), t, local + dr.opaque(U32, a))
        dr.eval(prim, b1, b2)  # one kernel: the trace, the records and their scatters
        del pi, ray, o, d, maxt, t
        return a, b, rays_of, (prim, b1, b2)  # kept for the chunk's leak repair (t: in whole["t"])

    def repair(a, b, rays_of, raw):
        # _spikes on [a, b): t > max(p, q) * (1 + ratio) in float64 for an opposite
        # pair (p, q) of neighbours, inf outside the image
        win = whole["t"]
        idx = dr.arange(I32, b - a) + dr.opaque(I32, a)
        ii, jj = idx % w, idx // w
        t64 = F64(dr.gather(F32, win, U32(idx)))

        def nb(di, dj):
            ni, nj = ii + di, jj + dj
            inside = (ni >= 0) & (ni < w) & (nj >= 0) & (nj < h)
            v = F64(dr.gather(F32, win, U32(dr.select(inside, nj * w + ni, 0)), inside))
            return dr.select(inside, v, dr.inf)

        suspect = mi.Bool(False)
        for dy, dx in ((-1, 0), (0, -1), (-1, -1), (-1, 1)):  # trace._OPPOSITE
            suspect |= t64 > dr.maximum(nb(dx, dy), nb(-dx, -dy)) * (1.0 + LEAK_DEPTH_JUMP)
        sidx = U32(dr.compress(suspect))  # indices into [a, b)
        count = dr.width(sidx)
        if not count:
            return
        so, sd, sm = rays_of(sidx)
        t_of = dr.gather(F32, whole["t"], sidx + dr.opaque(U32, a))  # (the chunk's t is stored there)
        g = [*so, *sd, sm, t_of] + [dr.gather(type(c), c, sidx) for c in raw]
        dr.eval(*g)
        g = [np.array(x) for x in g]
        hits = RayHits(g[7], g[8].astype(np.int64), np.stack(g[9:11], -1).astype(np.float32))
        fixed = ts._repair_leaks(np.stack(g[0:3], -1), np.stack(g[3:6], -1), g[6], hits, np.ones(count, bool))
        fix = _hit_records(mi, buf, consts, sd, F32(fixed.t.astype(np.float32)), I32(fixed.prim.astype(np.int32)),
                           F32(fixed.uv[:, 0].astype(np.float32)), F32(fixed.uv[:, 1].astype(np.float32)))
        _store(dr, whole, fix, None, sidx + dr.opaque(U32, a))
        dr.eval()

    def through_holes(chunks):
        # Cut-outs (truth/cutout.py): the rays whose first hit lies on a cut-out triangle, of
        # the whole image in pixel order (the reference's own batch), go on through the holes
        # in `TruthCutouts.intersect` from the first layer's hits; their records and ray
        # parameters are re-made before any spike test reads them.
        cut = ts.cutouts
        parts = []  # per chunk with such rays: (a, raw, their indices into it, their float64 directions)
        o, d, m, t0, prim, uv = [], [], [], [], [], []
        for a, b, rays_of, raw in chunks:
            p = raw[0].numpy()
            loc = np.flatnonzero(cut.is_cutout(p))
            if not loc.size:
                continue
            sel = U32(loc.astype(np.uint32))
            so, sd, sm = rays_of(sel)
            got = [*so, *sd, sm, dr.gather(F32, whole["t"], sel + dr.opaque(U32, a)),
                   dr.gather(F32, raw[1], sel), dr.gather(F32, raw[2], sel)]
            dr.eval(*got)
            parts.append((a, raw, sel, got[3:6]))
            got = [np.array(x) for x in got]
            o.append(np.stack(got[0:3], -1)), d.append(np.stack(got[3:6], -1)), m.append(got[6])
            t0.append(got[7]), prim.append(p[loc]), uv.append(np.stack(got[8:10], -1))
        if not parts:
            return
        first = RayHits(np.concatenate(t0), np.concatenate(prim).astype(np.int64), np.concatenate(uv).astype(np.float32))
        final = cut.intersect(ts, np.concatenate(o), np.concatenate(d), np.concatenate(m), coherent=True, first=first)
        start = 0
        for a, raw, sel, sd in parts:
            k = slice(start, start + dr.width(sel))
            start += dr.width(sel)
            tk, pk = F32(final.t[k].astype(np.float32)), I32(final.prim[k].astype(np.int32))
            u1, u2 = F32(final.uv[k, 0].astype(np.float32)), F32(final.uv[k, 1].astype(np.float32))
            _store(dr, whole, _hit_records(mi, buf, consts, sd, tk, pk, u1, u2), tk, sel + dr.opaque(U32, a))
            for arr, v in zip(raw, (pk, u1, u2)):  # the chunk's leak repair reads the final hits
                dr.scatter(arr, v, sel)
            dr.eval()

    if ts.cutouts is None:
        pending = None  # the chunk traced last: its spike test waits for the next chunk's ray parameters
        for a in range(0, n, chunk):
            done = trace(a, min(n, a + chunk))
            if pending is not None:
                repair(*pending)
            pending = done
        if pending is not None:
            repair(*pending)
        del pending
    else:  # every chunk first, then the holes of the whole image, then the spike tests
        chunks = [trace(a, min(n, a + chunk)) for a in range(0, n, chunk)]
        through_holes(chunks)
        for done in chunks:
            repair(*done)
        del chunks
    dr.eval()  # every scatter done before numpy reads the arrays
    out = {k: v.numpy() for k, v in whole.items() if k != "t"}
    return GBuffer(depth=out["depth"].reshape(h, w), position=out["pos"].reshape(h, w, 3),
                   normal=out["nrm"].reshape(h, w, 3), shape_id=out["sid"].reshape(h, w))
