"""The trimesh + embreex side of truth_vs_embree.py (runs in benchmarks/.venv-peers).

    benchmarks/.venv-peers/bin/python benchmarks/peer_embree.py RAYS.npz OUT.npz [--repeats 3]

RAYS.npz: triangles (N, 3, 3) float32 and, per batch B in {primary, shadow},
B_o, B_d (n, 3) float32 and B_maxt (n,) float32. OUT.npz: per batch the
embreex answers (B_prim int32 (-1 none), B_t float32, B_occluded bool) and
timings as JSON text under 'timings'.

Two ways of calling it are timed, on the same float32 triangles and rays:
- embreex directly (`EmbreeScene.run`, tfar = maxt): closest hit with
  output=1 for primary rays, query='OCCLUDED' for shadow rays; once as one call
  (what users do; embreex loops rtcIntersect1 on one thread) and once split
  over os.cpu_count() Python threads (embreex releases the GIL in its loop);
- trimesh's `RayMeshIntersector(scale_to_box=False)`: `intersects_first` and
  `intersects_any` (float64 in, no maxt: rays run to infinity).
"""

from __future__ import annotations

import json
import os
import statistics
import sys
import threading
import time

import numpy as np


def timed(fn, repeats):
    fn()
    samples = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        samples.append(time.perf_counter() - t0)
    return {"median": statistics.median(samples), "min": min(samples), "max": max(samples), "samples": samples}


def threaded(run, o, d, m, threads, **kw):
    parts = np.array_split(np.arange(len(o)), threads)
    out = [None] * threads

    def work(k):
        idx = parts[k]
        out[k] = run(o[idx], d[idx], dists=m[idx], **kw)

    ts = [threading.Thread(target=work, args=(k,)) for k in range(threads)]
    for t in ts:
        t.start()
    for t in ts:
        t.join()
    return out


def main(argv):
    import embreex
    import trimesh
    from embreex import rtcore_scene
    from embreex.mesh_construction import TriangleMesh

    src, dst = argv[0], argv[1]
    repeats = int(argv[argv.index("--repeats") + 1]) if "--repeats" in argv else 3
    data = np.load(src)
    tris = np.ascontiguousarray(data["triangles"], np.float32)
    timings = {"versions": {"trimesh": trimesh.__version__, "embreex": getattr(embreex, "__version__", "?"),
                            "numpy": np.__version__}, "threads": os.cpu_count()}
    t0 = time.perf_counter()
    scene = rtcore_scene.EmbreeScene()
    TriangleMesh(scene, tris)
    scene.run(np.zeros((1, 3), np.float32), np.ones((1, 3), np.float32))  # BVH is built on first use
    timings["embreex_build_s"] = time.perf_counter() - t0
    mesh = trimesh.Trimesh(vertices=tris.reshape(-1, 3), faces=np.arange(3 * len(tris)).reshape(-1, 3), process=False)
    t0 = time.perf_counter()
    rmi = trimesh.ray.ray_pyembree.RayMeshIntersector(mesh, scale_to_box=False)
    rmi.intersects_any(np.zeros((1, 3)), np.ones((1, 3)))
    timings["trimesh_build_s"] = time.perf_counter() - t0
    out = {}
    threads = os.cpu_count() or 1
    for batch in ("primary", "shadow"):
        o = np.ascontiguousarray(data[f"{batch}_o"], np.float32)
        d = np.ascontiguousarray(data[f"{batch}_d"], np.float32)
        m = np.ascontiguousarray(data[f"{batch}_maxt"], np.float32)
        o64, d64 = o.astype(np.float64), d.astype(np.float64)
        if batch == "primary":
            r = scene.run(o, d, dists=m, output=1)
            prim = np.where(r["geomID"] >= 0, r["primID"], -1).astype(np.int32)
            out[f"{batch}_prim"] = prim
            out[f"{batch}_t"] = np.where(prim >= 0, r["tfar"], np.inf).astype(np.float32)
            timings[f"{batch}_embreex_s"] = timed(lambda: scene.run(o, d, dists=m, output=1), repeats)
            timings[f"{batch}_embreex_threads_s"] = timed(lambda: threaded(scene.run, o, d, m, threads, output=1), repeats)
            out[f"{batch}_trimesh_prim"] = rmi.intersects_first(o64, d64).astype(np.int32)
            timings[f"{batch}_trimesh_s"] = timed(lambda: rmi.intersects_first(o64, d64), repeats)
            timings[f"{batch}_trimesh_call"] = "RayMeshIntersector.intersects_first"
        else:
            occ = scene.run(o, d, dists=m, query="OCCLUDED") != -1
            out[f"{batch}_occluded"] = occ
            timings[f"{batch}_embreex_s"] = timed(lambda: scene.run(o, d, dists=m, query="OCCLUDED"), repeats)
            timings[f"{batch}_embreex_threads_s"] = timed(lambda: threaded(scene.run, o, d, m, threads, query="OCCLUDED"), repeats)
            out[f"{batch}_trimesh_occluded"] = rmi.intersects_any(o64, d64)
            timings[f"{batch}_trimesh_s"] = timed(lambda: rmi.intersects_any(o64, d64), repeats)
            timings[f"{batch}_trimesh_call"] = "RayMeshIntersector.intersects_any"
        timings[f"{batch}_rays"] = int(len(o))
    np.savez(dst, timings=json.dumps(timings), **out)


if __name__ == "__main__":
    main(sys.argv[1:])
