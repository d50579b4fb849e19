"""Issue 8, item 1: truth throughput against the limit.

Rays per second of the truth passes (primary `TruthScene.gbuffer`, shadow
`TruthScene.light`, AO `TruthScene.ao`) against a bare Mitsuba loop that traces
the *identical* ray batches, prebuilt as Dr.Jit arrays, with nothing around
them: `mi_scene.ray_intersect_preliminary` (closest hit, what gbuffer and light
need) or `mi_scene.ray_test` (any hit, what AO needs), then `dr.eval` +
`dr.sync_thread` (Dr.Jit's LLVM backend launches kernels asynchronously, so
without the sync a "trace" looks free and its cost moves into the readback).

The identical rays are captured from the passes themselves: `TruthScene.intersect`
and `.occluded` are wrapped to record their (origins, directions, maxt) on
one run, so the bare loop traces exactly what the pass traced (the first call
of gbuffer/light: one ray per pixel; leak-repair re-traces are overhead).

Overhead breakdown (`Instrument`): the passes run as they are, with their
helpers wrapped by timers (camera.primary_rays, TruthScene._rays, intersect,
_repair_leaks, hit_points, the neighbour tests, the AO samplers, ...) and the
Mitsuba scene behind a proxy that evaluates and syncs each trace, so every
millisecond has a name without copying code that others keep changing.

Prototypes (`fast_gbuffer`: numpy float32; `drjit_gbuffer`: Dr.Jit kernels):
the plan for trace.py, proved here.
Primary rays generated in numpy float32 from a float64 per-row/per-column
factorisation (no (H, W, 3) float64 temporaries), leak suspects by the
"depth spike" test (a pixel farther than *both* neighbours of some opposite
pair, instead of farther than *any* neighbour, which flags every pixel on a
receding floor), hit points and depth in float32 from barycentrics, fewer
float64 round trips. Outputs are compared with the real passes (shape ids,
depth, states) so the speed-up is not bought with a different answer.

    .venv/bin/python benchmarks/truth_limit.py [--quick] --out FILE.json
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import common  # noqa: E402

GOAL = 1.25


class Capture:
    """Wrap TruthScene.intersect / .occluded to record the rays they are given."""

    def __init__(self, ts):
        self.ts = ts
        self.calls: list[tuple[str, np.ndarray, np.ndarray, np.ndarray]] = []
        self._orig = {}

    def __enter__(self):
        ts = self.ts
        for name in ("intersect", "occluded"):
            fn = getattr(ts, name)
            self._orig[name] = fn

            def wrapped(origins, directions, maxt, *a, _fn=fn, _name=name, **k):
                o = np.asarray(origins).reshape(-1, 3)
                m = np.broadcast_to(np.asarray(maxt, np.float64), (len(o),))
                self.calls.append((_name, np.asarray(o, np.float32).copy(),
                                   np.asarray(directions, np.float32).reshape(-1, 3).copy(), np.asarray(m, np.float32).copy()))
                return _fn(origins, directions, maxt, *a, **k)

            setattr(ts, name, wrapped)
        return self

    def __exit__(self, *exc):
        for name in self._orig:
            delattr(self.ts, name)


def sync():
    import drjit as dr

    dr.sync_thread()


def prebuilt(ts, o, d, m):
    """Dr.Jit rays from float32 numpy, evaluated (outside any timing)."""
    import drjit as dr

    from shadowcheck.truth.trace import MAX_WAVEFRONT

    rays = []
    for a in range(0, len(o), MAX_WAVEFRONT):
        b = min(len(o), a + MAX_WAVEFRONT)
        r = ts._rays(o[a:b], d[a:b], m[a:b])
        dr.eval(r)
        rays.append(r)
    sync()
    return rays


def bare_closest(ts, rays, coherent: bool, readback: bool = False):
    import drjit as dr

    mi = ts.mitsuba
    for ray in rays:
        pi = ts.mi_scene.ray_intersect_preliminary(ray, coherent=mi.Bool(coherent))
        dr.eval(pi.t, pi.prim_index, pi.prim_uv)
        sync()
        if readback:
            np.array(pi.t), np.array(pi.prim_index), np.array(pi.prim_uv.x), np.array(pi.prim_uv.y)


def bare_any(ts, rays, readback: bool = False):
    import drjit as dr

    for ray in rays:
        hit = ts.mi_scene.ray_test(ray)
        dr.eval(hit)
        sync()
        if readback:
            np.array(hit)


class Laps:
    def __init__(self):
        self.t = time.perf_counter()
        self.laps: dict[str, float] = {}

    def __call__(self, name: str):
        now = time.perf_counter()
        self.laps[name] = self.laps.get(name, 0.0) + now - self.t
        self.t = now


# --------------------------------------------------------------------------- instrumented breakdown


class _SceneProxy:
    """Stands in for the Mitsuba scene: its tracing calls are evaluated and synced
    inside, so that they are timed as 'trace' and nothing else."""

    def __init__(self, real, inst):
        self._real = real
        self._inst = inst

    def __getattr__(self, name):
        attr = getattr(self._real, name)
        if name not in ("ray_intersect_preliminary", "ray_test", "ray_intersect"):
            return attr

        def traced(*a, **k):
            import drjit as dr

            with self._inst.timer("trace (Embree kernel; the bare loop)"):
                out = attr(*a, **k)
                dr.eval(out)
                sync()
            return out

        return traced


class Instrument:
    """Times named functions of a running pass by wrapping them (not by copying the
    pass's code, which others keep changing): every wrapped call's *self* time
    (its wall time minus that of wrapped calls inside it) is added to its label;
    what is left of the pass's wall time is the pass's own numpy code."""

    # (owner attribute path, label) — only those that exist are wrapped.
    TS_METHODS = {
        "_rays": "numpy -> Dr.Jit (ray arrays)",
        "intersect": "Dr.Jit -> numpy (hits, masks)",
        "occluded": "Dr.Jit -> numpy (hits, masks)",
        "_repair_leaks": "leak repair (_repair_leaks, float64)",
        "_nudged": "leak repair (_repair_leaks, float64)",
        "hit_points": "hit_points (float64 barycentrics)",
        "_shadow_hits": "shadow-ray skip loop (_shadow_hits)",
        "_through_receiver": "receiver-plane test (_through_receiver)",
        "offset_origins": "ray origins (offset_origins)",
    }
    MODULE_FUNCS = {
        ("shadowcheck.camera", "primary_rays"): "camera.primary_rays (numpy float64)",
        ("shadowcheck.camera", "eye_depth"): "camera.eye_depth",
        ("shadowcheck.truth.trace", "_spikes"): "leak suspects (neighbour tests)",
        ("shadowcheck.truth.trace", "_differs_from_a_neighbour"): "leak suspects (neighbour tests)",
        ("shadowcheck.truth.ao", "sample_square"): "AO samples (sample_square: hash + Hammersley)",
        ("shadowcheck.truth.ao", "cosine_directions"): "AO directions (cosine_directions)",
        ("shadowcheck.truth.ao", "orthonormal_basis"): "AO directions (orthonormal_basis)",
    }

    def __init__(self, ts):
        self.ts = ts
        self.selfs: dict[str, float] = {}
        self.calls: dict[str, int] = {}
        self._stack: list[float] = []  # child time accumulated per open frame
        self._undo = []

    def timer(self, label):
        import contextlib

        @contextlib.contextmanager
        def cm():
            self._stack.append(0.0)
            t0 = time.perf_counter()
            try:
                yield
            finally:
                wall = time.perf_counter() - t0
                children = self._stack.pop()
                self.selfs[label] = self.selfs.get(label, 0.0) + wall - children
                self.calls[label] = self.calls.get(label, 0) + 1
                if self._stack:
                    self._stack[-1] += wall

        return cm()

    def _wrap(self, fn, label):
        def wrapped(*a, **k):
            with self.timer(label):
                return fn(*a, **k)

        return wrapped

    def __enter__(self):
        import importlib

        ts = self.ts
        for name, label in self.TS_METHODS.items():
            if hasattr(ts, name):
                setattr(ts, name, self._wrap(getattr(ts, name), label))
                self._undo.append(lambda n=name: delattr(ts, n))
        for (mod, name), label in self.MODULE_FUNCS.items():
            m = importlib.import_module(mod)
            if hasattr(m, name):
                orig = getattr(m, name)
                setattr(m, name, self._wrap(orig, label))
                self._undo.append(lambda m=m, n=name, o=orig: setattr(m, n, o))
        real = ts._mi_scene
        ts._mi_scene = _SceneProxy(real, self)
        self._undo.append(lambda: setattr(ts, "_mi_scene", real))
        return self

    def __exit__(self, *exc):
        for undo in reversed(self._undo):
            undo()
        self._undo.clear()


def breakdown(ts, fn, reps: int) -> dict:
    """Median self time per label over `reps` instrumented runs of fn, plus the
    pass's own code ('rest')."""
    runs = []
    for _ in range(reps):
        with Instrument(ts) as inst:
            t0 = time.perf_counter()
            fn()
            total = time.perf_counter() - t0
        laps = dict(inst.selfs)
        laps["the pass's own numpy code (rest)"] = total - sum(inst.selfs.values())
        runs.append((total, laps, inst.calls))
    keys = sorted({k for _, laps, _ in runs for k in laps})
    laps = {k: float(np.median([r[1].get(k, 0.0) for r in runs])) for k in keys}
    laps = dict(sorted(laps.items(), key=lambda kv: -kv[1]))
    return {"total": float(np.median([r[0] for r in runs])), "laps": laps, "calls": runs[-1][2]}


# --------------------------------------------------------------------------- prototype fast path


def _spike(t: np.ndarray, ratio: float) -> np.ndarray:
    """Leak suspects by the depth-spike test: farther (or missing) than *both*
    neighbours of some opposite pair (horizontal, vertical, two diagonals), by
    `ratio`. A leak is a hole a pixel wide along an edge, so it is farther than
    both neighbours across that edge; a receding floor (t grows steadily) or a
    silhouette (near on one side, far on the other) is not."""
    pad = np.pad(t, 1, constant_values=np.inf)
    h, w = t.shape
    out = np.zeros(t.shape, bool)
    lim = t / np.float32(1.0 + ratio)
    for (ay, ax), (by, bx) in (((0, 1), (2, 1)), ((1, 0), (1, 2)), ((0, 0), (2, 2)), ((0, 2), (2, 0))):
        a = pad[ay:ay + h, ax:ax + w]
        b = pad[by:by + h, bx:bx + w]
        out |= (np.maximum(a, b) < lim)
    return out


def fast_primary(view):
    """Primary rays as float32 (N, 3) origins/directions and (N,) maxt, from a
    float64 factorisation: the direction of pixel (j, i) is normalise(cx[i] + cy[j] + c0)
    with cx, cy the per-column / per-row terms of local @ m3.T, so only one
    (H, W, 3) float64 array exists."""
    from shadowcheck import camera

    if view.kind != "perspective":
        o, d, t0, t1 = camera.primary_rays(view)
        return ((o + d * t0[..., None]).reshape(-1, 3).astype(np.float32), d.reshape(-1, 3).astype(np.float32),
                (t1 - t0).reshape(-1).astype(np.float32))
    w, h = view.width, view.height
    m = view.to_world
    m3 = m[:3, :3]
    tx, ty = camera.tan_half_fov(view)
    ox, oy = view.principal_point
    sx = (np.arange(w, dtype=np.float64) + 0.5) / w
    sy = (np.arange(h, dtype=np.float64) + 0.5) / h
    cx = np.outer((1.0 - 2.0 * (sx + ox)) * tx, m3[:, 0])  # (W, 3)
    cy = np.outer((1.0 - 2.0 * (sy + oy)) * ty, m3[:, 1])  # (H, 3)
    world = cy[:, None, :] + (cx + m3[:, 2])[None, :, :]  # (H, W, 3) float64
    per_unit_z = np.sqrt(np.einsum("...i,...i->...", world, world))
    world /= per_unit_z[..., None]
    eye = m[:3, 3]
    o = (eye + world * (view.near * per_unit_z)[..., None]).reshape(-1, 3).astype(np.float32)
    maxt = ((view.far - view.near) * per_unit_z).reshape(-1).astype(np.float32)
    return o, world.reshape(-1, 3).astype(np.float32), maxt


def _to_dr(mi, a32: np.ndarray):
    """(N, 3) float32 numpy -> three Dr.Jit Floats (column copies)."""
    return [mi.Float(np.ascontiguousarray(a32[:, k])) for k in range(3)]


def _trace32(ts, o32, d32, m32, coherent):
    import drjit as dr

    from shadowcheck.truth.trace import RayHits

    mi = ts.mitsuba
    ray = mi.Ray3f(mi.Point3f(*_to_dr(mi, o32)), mi.Vector3f(*_to_dr(mi, d32)))
    ray.maxt = mi.Float(np.ascontiguousarray(m32))
    pi = ts.mi_scene.ray_intersect_preliminary(ray, coherent=mi.Bool(coherent))
    hit_t = dr.select(dr.isfinite(pi.t), pi.t, dr.inf)
    prim = dr.select(dr.isfinite(pi.t), mi.Int32(pi.prim_index), -1)
    dr.eval(hit_t, prim, pi.prim_uv)
    t = np.array(hit_t)
    p = np.array(prim).astype(np.int64)
    uv = np.stack([np.array(pi.prim_uv.x), np.array(pi.prim_uv.y)], -1)
    return RayHits(t, p, uv)


def fast_gbuffer(ts, view):
    """Prototype of a faster TruthScene.gbuffer (same outputs)."""
    from shadowcheck.buffers import GBuffer
    from shadowcheck.truth.trace import LEAK_DEPTH_JUMP

    h, w = view.height, view.width
    o, d, maxt = fast_primary(view)
    hits = _trace32(ts, o, d, maxt, True)
    suspect = _spike(hits.t.reshape(h, w), LEAK_DEPTH_JUMP).reshape(-1)
    hits = ts._repair_leaks(o, d, maxt, hits, suspect)
    hit = hits.hit
    ph = hits.prim[hit]
    tri = ts.triangles[ph]  # float32 (n, 3, 3)
    b1 = hits.uv[hit, 0:1]
    b2 = hits.uv[hit, 1:2]
    pos = np.full((h * w, 3), np.nan, np.float32)
    ph_pos = tri[:, 0] + b1 * (tri[:, 1] - tri[:, 0]) + b2 * (tri[:, 2] - tri[:, 0])
    pos[hit] = ph_pos
    nrm = ts.face_normals[ph].astype(np.float32)
    flip = np.einsum("ij,ij->i", nrm, d[hit]) > 0.0
    nrm[flip] *= -1.0
    normal = np.zeros((h * w, 3), np.float32)
    normal[hit] = nrm
    depth = np.full(h * w, np.inf, np.float32)
    rel = ph_pos - view.eye.astype(np.float32)
    depth[hit] = np.sqrt(np.einsum("ij,ij->i", rel, rel)) if view.kind == "perspective" else rel @ view.forward.astype(np.float32)
    shape_id = np.full(h * w, -1, np.int32)
    shape_id[hit] = ts.shape_ids[ph]
    return GBuffer(depth=depth.reshape(h, w), position=pos.reshape(h, w, 3), normal=normal.reshape(h, w, 3),
                   shape_id=shape_id.reshape(h, w)), int(suspect.sum())


def drjit_gbuffer(ts, view, ratio=None):
    """Prototype: TruthScene.gbuffer done in Dr.Jit kernels (multi-threaded, no
    (H, W, 3) numpy temporaries). Primary rays in Float64 from the pixel index and
    rounded once to float32 (as camera.primary_rays + TruthScene._rays do), one
    trace, the depth-spike leak test by gathering the 8 neighbours' t, the few
    suspects re-traced by TruthScene._repair_leaks in numpy and scattered back,
    then hit points (Float64 barycentrics, as hit_points), viewer-facing normals,
    eye depth and shape ids in one more kernel; only the G-buffer is read back."""
    import drjit as dr

    from shadowcheck import camera
    from shadowcheck.buffers import GBuffer
    from shadowcheck.truth.trace import LEAK_DEPTH_JUMP, RayHits

    mi = ts.mitsuba
    F64, F32, U32, I32 = mi.Float64, mi.Float, mi.UInt32, mi.Int32
    ratio = LEAK_DEPTH_JUMP if ratio is None else ratio
    w, h = view.width, view.height
    n = w * h
    if view.kind != "perspective":
        raise NotImplementedError("prototype: perspective views only")
    cache = ts.__dict__.setdefault("_bench_buffers", {})
    if "tri" not in cache:
        cache["tri"] = F32(np.ascontiguousarray(ts.triangles.reshape(-1)))
        cache["nrm"] = F32(np.ascontiguousarray(ts.face_normals.astype(np.float32).reshape(-1)))
        cache["ids"] = I32(np.ascontiguousarray(ts.shape_ids))
    m = view.to_world
    tx, ty = camera.tan_half_fov(view)
    ox, oy = view.principal_point
    idx = dr.arange(U32, n)
    i, j = idx % w, idx // w
    sx = (F64(i) + 0.5) / w
    sy = (F64(j) + 0.5) / h
    lx = (1.0 - 2.0 * (sx + ox)) * tx
    ly = (1.0 - 2.0 * (sy + oy)) * ty
    wx = lx * float(m[0, 0]) + ly * float(m[0, 1]) + float(m[0, 2])
    wy = lx * float(m[1, 0]) + ly * float(m[1, 1]) + float(m[1, 2])
    wz = lx * float(m[2, 0]) + ly * float(m[2, 1]) + float(m[2, 2])
    per_z = dr.sqrt(wx * wx + wy * wy + wz * wz)
    dx, dy, dz = wx / per_z, wy / per_z, wz / per_z
    tn = view.near * per_z
    o = mi.Point3f(F32(m[0, 3] + dx * tn), F32(m[1, 3] + dy * tn), F32(m[2, 3] + dz * tn))
    d = mi.Vector3f(F32(dx), F32(dy), F32(dz))
    ray = mi.Ray3f(o, d)
    ray.maxt = F32((view.far - view.near) * per_z)
    pi = ts.mi_scene.ray_intersect_preliminary(ray, coherent=mi.Bool(True))
    valid = dr.isfinite(pi.t)
    t = dr.select(valid, pi.t, dr.inf)
    prim = dr.select(valid, I32(pi.prim_index), -1)
    b1, b2 = F32(pi.prim_uv.x), F32(pi.prim_uv.y)
    dr.eval(t, prim, b1, b2, ray)
    # depth-spike leak test: farther than both neighbours of an opposite pair
    lim = t / (1.0 + ratio)
    ii, jj = I32(i), I32(j)

    def nb(di, dj):
        ni, nj = ii + di, jj + dj
        inside = (ni >= 0) & (ni < w) & (nj >= 0) & (nj < h)
        return dr.gather(F32, t, U32(dr.select(inside, nj * w + ni, 0)), inside) + dr.select(inside, 0.0, dr.inf)

    suspect = mi.Bool(False)
    for (ai, aj), (bi, bj) in (((0, -1), (0, 1)), ((-1, 0), (1, 0)), ((-1, -1), (1, 1)), ((1, -1), (-1, 1))):
        suspect |= dr.maximum(nb(ai, aj), nb(bi, bj)) < lim
    sidx = dr.compress(suspect)
    count = dr.width(sidx)
    if count:
        g = [dr.gather(type(c), c, sidx) for c in (ray.o.x, ray.o.y, ray.o.z, ray.d.x, ray.d.y, ray.d.z, ray.maxt, t, prim, b1, b2)]
        dr.eval(*g)  # one kernel for all of the suspects' data
        g = [np.array(x) for x in g]
        so, sd, sm = np.stack(g[0:3], -1), np.stack(g[3:6], -1), g[6]
        sh = RayHits(g[7], g[8].astype(np.int64), np.stack(g[9:11], -1))
        fixed = ts._repair_leaks(so, sd, sm, sh, np.ones(count, bool))
        changed = np.flatnonzero(fixed.prim != sh.prim)
        if changed.size:
            where = dr.gather(U32, sidx, U32(changed.astype(np.uint32)))
            dr.scatter(t, F32(fixed.t[changed]), where)
            dr.scatter(prim, I32(fixed.prim[changed].astype(np.int32)), where)
            dr.scatter(b1, F32(fixed.uv[changed, 0]), where)
            dr.scatter(b2, F32(fixed.uv[changed, 1]), where)
    hit = prim >= 0
    p3 = U32(dr.select(hit, prim, 0)) * 3
    v0 = mi.Point3d(dr.gather(mi.Point3f, cache["tri"], p3, hit))
    v1 = mi.Point3d(dr.gather(mi.Point3f, cache["tri"], p3 + 1, hit))
    v2 = mi.Point3d(dr.gather(mi.Point3f, cache["tri"], p3 + 2, hit))
    c1, c2 = F64(b1), F64(b2)
    p64 = (1.0 - c1 - c2) * v0 + c1 * v1 + c2 * v2
    rel = p64 - mi.Point3d(*[float(x) for x in view.eye])
    depth = dr.select(hit, F32(dr.norm(rel)), dr.inf)
    pos = dr.select(hit, mi.Point3f(p64), dr.nan)
    nrm = dr.gather(mi.Vector3f, cache["nrm"], U32(dr.select(hit, prim, 0)), hit)
    nrm = dr.select(dr.dot(nrm, ray.d) > 0.0, -nrm, nrm)
    nrm = dr.select(hit, nrm, 0.0)
    sid = dr.select(hit, dr.gather(I32, cache["ids"], U32(dr.select(hit, prim, 0)), hit), -1)
    dr.eval(depth, pos, nrm, sid)

    def vec(a):
        return np.stack([np.array(a.x), np.array(a.y), np.array(a.z)], -1).reshape(h, w, 3)

    gb = GBuffer(depth=np.array(depth).reshape(h, w), position=vec(pos), normal=vec(nrm),
                 shape_id=np.array(sid).reshape(h, w))
    return gb, int(count)


def _mix64_dr(mi, x):
    """splitmix64's finaliser on Dr.Jit UInt64 (wraps mod 2^64, as shadowcheck.truth.ao._mix64)."""
    U64 = mi.UInt64
    x = (x ^ (x >> 30)) * U64(0xBF58476D1CE4E5B9)
    x = (x ^ (x >> 27)) * U64(0x94D049BB133111EB)
    return x ^ (x >> 31)


def _hash_uniform_dr(mi, seed: int, *keys):
    """shadowcheck.truth.ao.hash_uniform in Dr.Jit (keys: UInt64 arrays or ints)."""
    import numpy as _np

    U64 = mi.UInt64
    golden = 0x9E3779B97F4A7C15
    with _np.errstate(over="ignore"):
        h0 = int(_mix64_np(_np.uint64(seed) * _np.uint64(golden) + _np.uint64(0x632BE59BD9B4E019)))
    h = U64(h0)
    for k in keys:
        k = U64(k) if not isinstance(k, int) else U64(k)
        h = _mix64_dr(mi, h ^ (k * U64(golden) + U64(1)))
    return mi.Float64(h >> 11) * (1.0 / (1 << 53))


def _mix64_np(x):
    from shadowcheck.truth.ao import _mix64

    return _mix64(np.asarray(x, np.uint64))


def drjit_ao(ts, gb, radius: float, samples: int, seed: int = 0):
    """Prototype: TruthScene.ao (trace_ao, stratified) with the rays made in Dr.Jit.

    Ray r serves pixel r // N, sample s = r % N of replicate k (sizes as
    ao.replicate_sizes); its unit-square point is the Hammersley point
    ((j + 1/2) / M_k, radical_inverse_2(j)) rotated by hash(seed, pixel, k, dim), the
    same counter-based hash in UInt64; directions and origins in Float64, rounded
    once to float32 as trace_ao does. Visibilities are summed per (pixel,
    replicate) by scatter-add; only those P x K means come back to numpy."""
    import math

    import drjit as dr

    from shadowcheck.buffers import AOTruth
    from shadowcheck.truth import ao as tao

    mi = ts.mitsuba
    F64, F32, U32 = mi.Float64, mi.Float, mi.UInt32
    h, w = gb.shape
    normal_ok = np.linalg.norm(np.nan_to_num(gb.normal.astype(np.float64)), axis=-1) > 0.5
    covered = gb.covered & np.all(np.isfinite(gb.position), axis=-1) & normal_ok
    pix = np.flatnonzero(covered.ravel())
    sizes = tao.replicate_sizes(int(samples))
    bounds = np.cumsum([0] + sizes)
    K = len(sizes)
    eps = tao.ray_epsilon(ts.scale)
    P = len(pix)
    pos = gb.position.reshape(-1, 3)[pix]
    nrm = gb.normal.reshape(-1, 3)[pix]
    pos_d = [F32(np.ascontiguousarray(pos[:, c])) for c in range(3)]
    nrm_d = [F32(np.ascontiguousarray(nrm[:, c])) for c in range(3)]
    pix_d = mi.UInt64(pix.astype(np.uint64))
    ao_flat = np.full(h * w, np.nan, np.float32)
    se_flat = np.full(h * w, np.nan, np.float32)
    per_chunk = max(1, tao.AO_CHUNK_RAYS // int(samples))
    for start in range(0, P, per_chunk):
        count = min(per_chunk, P - start)
        r = dr.arange(U32, count * samples)
        p_local = r // samples
        s = r % samples
        p = p_local + start
        k = U32(0)
        for b in bounds[1:-1]:
            k += dr.select(s >= int(b), 1, 0)
        kb = dr.gather(U32, U32(bounds[:-1].astype(np.uint32)), k)
        m = F64(dr.gather(U32, U32(np.asarray(sizes, np.uint32)), k))
        jj = s - kb
        # radical inverse base 2 of j (exact in float64 for j < 2^32)
        rev = dr.reverse_bits(jj) if hasattr(dr, "reverse_bits") else None
        if rev is None:
            v = jj
            v = ((v >> 1) & 0x55555555) | ((v & 0x55555555) << 1)
            v = ((v >> 2) & 0x33333333) | ((v & 0x33333333) << 2)
            v = ((v >> 4) & 0x0F0F0F0F) | ((v & 0x0F0F0F0F) << 4)
            v = ((v >> 8) & 0x00FF00FF) | ((v & 0x00FF00FF) << 8)
            rev = (v >> 16) | (v << 16)
        u1 = (F64(jj) + 0.5) / m
        u2 = F64(rev) * (1.0 / 4294967296.0)
        pixel = dr.gather(mi.UInt64, pix_d, p)
        k64 = mi.UInt64(k)
        u1 = u1 + _hash_uniform_dr(mi, seed, pixel, k64, mi.UInt64(0))
        u2 = u2 + _hash_uniform_dr(mi, seed, pixel, k64, mi.UInt64(1))
        u1 = u1 - dr.floor(u1)
        u2 = u2 - dr.floor(u2)
        nx, ny, nz = (F64(dr.gather(F32, c, p)) for c in nrm_d)
        inv = 1.0 / dr.sqrt(nx * nx + ny * ny + nz * nz)
        nx, ny, nz = nx * inv, ny * inv, nz * inv
        sign = dr.select(nz >= 0.0, 1.0, -1.0)
        a = -1.0 / (sign + nz)
        bb = nx * ny * a
        tx, ty, tz = 1.0 + sign * nx * nx * a, sign * bb, -sign * nx
        bx, by, bz = bb, sign + ny * ny * a, -ny
        rr = dr.sqrt(u1)
        phi = 2.0 * math.pi * u2
        lx, ly, lz = rr * dr.cos(phi), rr * dr.sin(phi), dr.sqrt(dr.maximum(0.0, 1.0 - u1))
        d = mi.Vector3f(F32(lx * tx + ly * bx + lz * nx), F32(lx * ty + ly * by + lz * ny), F32(lx * tz + ly * bz + lz * nz))
        px, py, pz = (F64(dr.gather(F32, c, p)) for c in pos_d)
        o = mi.Point3f(F32(px + eps * nx), F32(py + eps * ny), F32(pz + eps * nz))
        ray = mi.Ray3f(o, d)
        ray.maxt = F32(float(radius))
        hit = ts.mi_scene.ray_test(ray)
        vis = dr.select(hit, 0.0, 1.0) / m
        sums = dr.zeros(F64, count * K)
        dr.scatter_reduce(dr.ReduceOp.Add, sums, vis, p_local * K + k)
        dr.eval(sums)
        means = np.array(sums).reshape(count, K)
        idx = pix[start:start + count]
        ao_flat[idx] = means.mean(axis=1)
        se_flat[idx] = means.std(axis=1, ddof=1) / math.sqrt(K) if K >= 2 else tao.SINGLE_SAMPLE_STDERR
    return AOTruth(ao=ao_flat.reshape(h, w), stderr=se_flat.reshape(h, w), radius=float(radius), samples=int(samples), seed=int(seed))


def compare_gbuffers(a, b) -> dict:
    same = (a.shape_id == b.shape_id)
    both = same & (a.shape_id >= 0)
    rel = np.abs(a.depth[both].astype(np.float64) - b.depth[both]) / np.maximum(a.depth[both], 1e-30)
    return {"shape_id_mismatches": int((~same).sum()), "depth_rel_max": float(rel.max()) if rel.size else 0.0}


# --------------------------------------------------------------------------- the benchmark


def run(args) -> dict:
    from shadowcheck.truth.loader import load_scene
    from shadowcheck.truth.trace import TruthScene

    rec = common.Recorder("truth_limit")
    rec["mitsuba"] = common.mitsuba_info()
    reps = max(3, args.repeats)
    scene_path = common.SCENES / "spot_box_sphere.xml"
    w, h = (512, 384) if args.quick else (1024, 768)
    # AO: the default truth sample count (AOTruthConfig.samples = 64) at a smaller film
    ao_w, ao_h = (256, 192) if args.quick else (512, 384)
    ao_samples = 16 if args.quick else 64
    ao_radius = 0.5
    scene = load_scene(str(scene_path))
    view = scene.view(0).resized(w, h)
    light = scene.light(0)
    rec["setup"] = {"scene": "scenes/spot_box_sphere.xml", "triangles": int(len(scene.triangles()[0])), "width": w,
                    "height": h, "light": f"{light.kind} {light.name}", "ao_radius": ao_radius, "ao_samples": ao_samples,
                    "ao_width": ao_w, "ao_height": ao_h,
                    "repeats": reps}
    passes = {}
    with TruthScene(scene) as ts:
        gb = ts.gbuffer(view)  # warm-up (kernel compilation)
        with Capture(ts) as cap:
            gb = ts.gbuffer(view)
        primary_calls = list(cap.calls)
        with Capture(ts) as cap:
            lt = ts.light(gb, light)
        shadow_calls = list(cap.calls)
        gb_ao = ts.gbuffer(scene.view(0).resized(ao_w, ao_h))
        ts.ao(gb_ao, radius=ao_radius, samples=ao_samples)  # warm-up
        with Capture(ts) as cap:
            ao_ref = ts.ao(gb_ao, radius=ao_radius, samples=ao_samples)
        ao_calls = list(cap.calls)

        def pass_entry(name, fn, calls, kind, coherent):
            main = calls[0]
            rays_count = len(main[1]) if kind == "closest" else sum(len(c[1]) for c in calls)
            t_pass = common.measure(fn, repeats=reps)
            batches = [main] if kind == "closest" else calls
            rays = []
            for _, o, d, m in batches:
                rays += prebuilt(ts, o, d, m)
            if kind == "closest":
                bare = common.measure(lambda: bare_closest(ts, rays, coherent), repeats=reps)
                bare_rb = common.measure(lambda: bare_closest(ts, rays, coherent, readback=True), repeats=reps)
                anyhit = common.measure(lambda: bare_any(ts, rays), repeats=reps)
            else:
                bare = common.measure(lambda: bare_any(ts, rays), repeats=reps)
                bare_rb = common.measure(lambda: bare_any(ts, rays, readback=True), repeats=reps)
                anyhit = None
            del rays
            entry = {
                "rays": rays_count,
                "extra_rays_traced": int(sum(len(c[1]) for c in calls) - rays_count) if kind == "closest" else 0,
                "pass_s": t_pass,
                "bare_s": bare,
                "bare_readback_s": bare_rb,
                "pass_rays_per_s": common.rate(rays_count, t_pass["median"]),
                "bare_rays_per_s": common.rate(rays_count, bare["median"]),
                "overhead_ratio": t_pass["median"] / bare["median"],
                "overhead_ratio_vs_bare_readback": t_pass["median"] / bare_rb["median"],
                "bare_op": "ray_intersect_preliminary" + (" (coherent)" if coherent else "") if kind == "closest" else "ray_test",
            }
            if anyhit is not None:
                entry["bare_any_hit_s"] = anyhit
            passes[name] = entry
            print(f"[truth_limit] {name}: pass {common.fmt_s(t_pass['median'])}, bare {common.fmt_s(bare['median'])}, "
                  f"ratio {entry['overhead_ratio']:.2f}", file=sys.stderr)

        pass_entry("primary (gbuffer)", lambda: ts.gbuffer(view), primary_calls, "closest", True)
        pass_entry("shadow (light)", lambda: ts.light(gb, light), shadow_calls, "closest", False)
        pass_entry("ao", lambda: ts.ao(gb_ao, radius=ao_radius, samples=ao_samples), ao_calls, "any", False)
        del primary_calls, shadow_calls, ao_calls
        rec["passes"] = passes

        # -- breakdowns: median self time per step over the repeats
        rec["breakdown"] = {
            "primary (gbuffer)": breakdown(ts, lambda: ts.gbuffer(view), reps),
            "shadow (light)": breakdown(ts, lambda: ts.light(gb, light), reps),
            "ao": breakdown(ts, lambda: ts.ao(gb_ao, radius=ao_radius, samples=ao_samples), reps),
        }

        # -- prototypes of the faster path (same answers, checked)
        bare_primary = passes["primary (gbuffer)"]["bare_s"]["median"]
        bare_primary_rb = passes["primary (gbuffer)"]["bare_readback_s"]["median"]
        proto = {}
        for name, fn in (("numpy float32", fast_gbuffer), ("Dr.Jit kernels", drjit_gbuffer)):
            fg, suspects = fn(ts, view)
            t_fast = common.measure(lambda: fn(ts, view), repeats=reps)
            lt_fast = ts.light(fg, light)
            proto[name] = {
                "gbuffer_s": t_fast,
                "rays_per_s": common.rate(w * h, t_fast["median"]),
                "overhead_ratio": t_fast["median"] / bare_primary,
                "overhead_ratio_vs_bare_readback": t_fast["median"] / bare_primary_rb,
                "speedup_vs_gbuffer": passes["primary (gbuffer)"]["pass_s"]["median"] / t_fast["median"],
                "leak_suspects": suspects,
                "vs_gbuffer": compare_gbuffers(gb, fg),
                "light_state_mismatches": int((lt_fast.state != lt.state).sum()),
            }
            print(f"[truth_limit] prototype {name}: {common.fmt_s(t_fast['median'])}, ratio "
                  f"{proto[name]['overhead_ratio']:.2f}, {proto[name]['vs_gbuffer']}", file=sys.stderr)
        proto["leak_suspects_current"] = passes["primary (gbuffer)"]["extra_rays_traced"]
        fa = drjit_ao(ts, gb_ao, ao_radius, ao_samples)
        t_ao = common.measure(lambda: drjit_ao(ts, gb_ao, ao_radius, ao_samples), repeats=reps)
        fin = np.isfinite(ao_ref.ao)
        proto["AO in Dr.Jit"] = {
            "ao_s": t_ao,
            "rays_per_s": common.rate(passes["ao"]["rays"], t_ao["median"]),
            "overhead_ratio": t_ao["median"] / passes["ao"]["bare_s"]["median"],
            "speedup_vs_ao": passes["ao"]["pass_s"]["median"] / t_ao["median"],
            "same_pixels": bool(np.array_equal(fin, np.isfinite(fa.ao))),
            "ao_max_abs_diff": float(np.nanmax(np.abs(fa.ao - ao_ref.ao))) if fin.any() else 0.0,
            "pixels_differing": int((np.abs(fa.ao - ao_ref.ao)[fin] > 0).sum()),
            "stderr_max_abs_diff": float(np.nanmax(np.abs(fa.stderr - ao_ref.stderr))) if fin.any() else 0.0,
        }
        print(f"[truth_limit] prototype AO in Dr.Jit: {common.fmt_s(t_ao['median'])}, ratio "
              f"{proto['AO in Dr.Jit']['overhead_ratio']:.2f}, differing pixels {proto['AO in Dr.Jit']['pixels_differing']}",
              file=sys.stderr)
        rec["prototype"] = proto
    rec["goal_ratio"] = GOAL
    return rec.save(args.out)


if __name__ == "__main__":
    run(common.standard_args(__doc__.splitlines()[0]).parse_args())
