"""Issue 16, item 1: end-to-end hard-light truth against a bare Mitsuba loop, and its memory.

Time: `TruthScene.gbuffer` + `TruthScene.light` (one view, one light) against the
bare loop over the same rays: one primary ray per pixel (coherent) and one shadow ray
per traced pixel (the reference's `_shadow_rays_of`), prebuilt as float32 Dr.Jit
arrays, `ray_intersect_preliminary` + `dr.eval` + `dr.sync_thread` (truth_limit.py's
rule). Both are timed in the same process, interleaved, median of `--reps` after a
warm-up; the ratio is the figure to read on a shared machine. Also the BVH build
(`TruthScene(...)`), which both a bare loop and the truth pay.

Memory: one fresh process per (code, film size) traces gbuffer + light once; peak
resident set (VmHWM, reset through /proc/self/clear_refs after the scene and its BVH
are built) minus the resident set at that point = the truth's working set beyond the
scene, outputs included, per pixel.

Before/after in one run: `--before REV` exports the package at git revision REV into
a temporary folder and runs the same children against it (the "before" code), so both
sides are measured on the same machine minutes apart.

    .venv/bin/python benchmarks/truth_e2e.py [--before REV] [--quick] [--parts speed,ao,memory] --out FILE.json
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import common  # noqa: E402

GOAL = 1.5


def _vm(field: str) -> int:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(field + ":"):
            return int(line.split()[1]) * 1024
    return -1


def _sync():
    import drjit as dr

    dr.sync_thread()


def shadow_rays_of(ts, p, n, light):
    """The traced receivers' shadow rays (o, d, maxt) as the truth makes them (the same
    light-kind calls as `TruthScene._shadow_rays_of`, which the "before" code lacks)."""
    import numpy as np

    from shadowcheck.lights import light_kind
    from shadowcheck.truth import trace

    kind = light_kind(light)
    to_light, _ = kind.to_light(light, p)
    with np.errstate(invalid="ignore"):
        facing = ~(np.einsum("ij,ij->i", n, to_light) > 0.0)
        outside = ~facing & kind.outside(light, to_light)
    traced = ~facing & ~outside
    pt = p[traced]
    o = pt + (trace.SHADOW_RAY_BASE_ULPS * trace._HALF_ULP * trace._absmax3(pt))[:, None] * n[traced]
    d, maxt = kind.shadow_rays(light, o, to_light, traced, reach=2.0 * ts.scale + 1.0, end_rel=trace.SHADOW_RAY_END_REL)
    return o, d, maxt


def child(args) -> dict:
    """Runs in a fresh process (PYTHONPATH selects the code under test)."""
    import numpy as np

    from shadowcheck.truth.loader import load_scene
    from shadowcheck.truth.trace import TruthScene

    w, h = (int(x) for x in args.size.split("x"))
    scene = load_scene(str(args.scene))
    view = scene.view(0).resized(w, h)
    light = scene.light(args.light)
    t0 = time.perf_counter()
    ts = TruthScene(scene)
    _sync()
    build_s = time.perf_counter() - t0
    out = {"size": [w, h], "pixels": w * h, "triangles": int(len(ts.triangles)), "build_s": build_s}
    if args.ao:
        out.update(ao_child(ts, view, args))
        ts.close()
        return out
    if args.memory:
        Path("/proc/self/clear_refs").write_text("5")  # VmHWM := VmRSS
        rss0 = _vm("VmRSS")
        t0 = time.perf_counter()
        gb = ts.gbuffer(view)
        lt = ts.light(gb, light)
        out.update(passes_s=time.perf_counter() - t0, rss_before=rss0, peak=_vm("VmHWM"),
                   shadowed=int((lt.state == 4).sum()))
        out["beyond_bytes_per_px"] = (out["peak"] - rss0) / (w * h)
        ts.close()
        return out
    import drjit as dr

    mi = ts.mitsuba
    gb = ts.gbuffer(view)
    # the bare loop's rays: primary (camera.primary_rays, as the G-buffer traces them)
    # and shadow (the reference's set-up), prebuilt
    from shadowcheck.model import camera

    origins, dirs, t_min, t_max = camera.primary_rays(view)
    prim_rays = ts._rays((origins + dirs * t_min[..., None]).reshape(-1, 3), dirs.reshape(-1, 3),
                         (t_max - t_min).reshape(-1))
    cov = gb.shape_id >= 0
    o, d, maxt = shadow_rays_of(ts, gb.position[cov].astype(np.float64), gb.normal[cov].astype(np.float64), light)
    shadow_rays = ts._rays(o, d, maxt)
    del origins, dirs, t_min, t_max, o, d, maxt
    dr.eval(prim_rays, shadow_rays)
    _sync()

    def bare():
        for ray, coherent in ((prim_rays, True), (shadow_rays, False)):
            pi = ts.mi_scene.ray_intersect_preliminary(ray, coherent=mi.Bool(coherent))
            dr.eval(pi.t, pi.prim_index, pi.prim_uv)
            _sync()

    def passes():
        ts.light(ts.gbuffer(view), light)

    laps = {"bare": [], "truth": [], "gbuffer": [], "light": []}
    bare(), passes()  # warm-up (kernel compilation)
    for _ in range(args.reps):
        t0 = time.perf_counter()
        bare()
        laps["bare"].append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        g = ts.gbuffer(view)
        t1 = time.perf_counter()
        ts.light(g, light)
        t2 = time.perf_counter()
        laps["truth"].append(t2 - t0)
        laps["gbuffer"].append(t1 - t0)
        laps["light"].append(t2 - t1)
    out.update({k: statistics.median(v) for k, v in laps.items()}, samples=laps,
               primary_rays=int(w * h), shadow_rays=int(dr.width(shadow_rays.o.x)))
    out["ratio"] = out["truth"] / out["bare"]
    out["ratio_with_build"] = (out["truth"] + build_s) / (out["bare"] + build_s)
    ts.close()
    return out


def ao_child(ts, view, args) -> dict:
    """AO truth (`TruthScene.ao`) against a bare `ray_test` loop over its very rays
    (captured from the numpy reference, `fast=False`, which traces the same rays)."""
    import drjit as dr
    import numpy as np

    gb = ts.gbuffer(view)
    rays = []
    real = ts.occluded

    def capture(o, d, maxt):
        rays.append((np.asarray(o, np.float32).copy(), np.asarray(d, np.float32).copy(), float(maxt)))
        return real(o, d, maxt)

    ts.occluded = capture
    ts.ao(gb, radius=args.ao_radius, samples=args.ao_samples, fast=False)
    del ts.occluded
    built = []
    for o, d, m in rays:
        r = ts._rays(o, d, np.full(len(o), m, np.float32))
        dr.eval(r)
        built.append(r)
    _sync()

    def bare():
        for r in built:
            hit = ts.mi_scene.ray_test(r)
            dr.eval(hit)
            _sync()

    def passes():
        ts.ao(gb, radius=args.ao_radius, samples=args.ao_samples)

    laps = {"bare": [], "truth": []}
    bare(), passes()
    for _ in range(args.reps):
        for name, fn in (("bare", bare), ("truth", passes)):
            t0 = time.perf_counter()
            fn()
            laps[name].append(time.perf_counter() - t0)
    out = {k: statistics.median(v) for k, v in laps.items()}
    out.update(samples=laps, rays=int(sum(len(o) for o, _, _ in rays)), ao_samples=args.ao_samples,
               ao_radius=args.ao_radius)
    out["ratio"] = out["truth"] / out["bare"]
    return out


def run_child(pythonpath: str, extra: list[str]) -> dict:
    env = dict(os.environ, PYTHONPATH=pythonpath)
    cmd = [sys.executable, str(Path(__file__).resolve()), "--child", *extra]
    res = subprocess.run(cmd, env=env, capture_output=True, text=True, cwd=common.ROOT)
    if res.returncode:
        raise RuntimeError(f"{' '.join(cmd)} failed:\n{res.stderr[-3000:]}")
    return json.loads(res.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--memory", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--ao", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--ao-radius", type=float, default=0.5)
    ap.add_argument("--ao-samples", type=int, default=64)
    ap.add_argument("--size", default="2048x1536")
    ap.add_argument("--scene", default=str(common.SCENES / "spot_box_sphere.xml"))
    ap.add_argument("--light", type=int, default=0)
    ap.add_argument("--reps", type=int, default=5)
    ap.add_argument("--before", default=None, help="git revision whose package is the 'before' code")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--parts", default="speed,ao,memory", help="comma-separated: speed, ao, memory")
    ap.add_argument("--out", default=None)
    args = ap.parse_args(argv)
    if args.child:
        print(json.dumps(child(args)))
        return 0
    codes = {"after": str(common.ROOT)}
    tmp = None
    if args.before:
        tmp = tempfile.TemporaryDirectory(prefix="truth_e2e_before_")
        subprocess.run(f"git archive {args.before} shadowcheck | tar -x -C {tmp.name}", shell=True, check=True,
                       cwd=common.ROOT)
        codes = {"before": tmp.name, **codes}
    load0, t_start = common.loadavg(), time.time()
    scenes = [args.scene] if args.quick else [args.scene, str(common.SCENES / "sun_box_sphere.xml"),
                                              str(common.SCENES / "room_point.xml")]
    speed_sizes = ["1024x768"] if args.quick else ["1024x768", "2048x1536"]
    mem_sizes = ["1024x768"] if args.quick else ["1024x768", "2048x1536", "4096x3072"]
    result = {"speed": [], "memory": [], "machine": common.cpu_model(), "cores": os.cpu_count()}
    parts = set(args.parts.split(","))
    for scene in scenes if "speed" in parts else []:
        for size in speed_sizes:
            for code, path in codes.items():  # interleaved: before, after, per scene and size
                r = run_child(path, ["--scene", scene, "--size", size, "--reps", str(args.reps)])
                r.update(code=code, scene=Path(scene).name)
                result["speed"].append(r)
                print(f"{code:6s} {Path(scene).name:20s} {size:10s} truth {r['truth'] * 1e3:7.1f} ms "
                      f"(gbuffer {r['gbuffer'] * 1e3:6.1f}, light {r['light'] * 1e3:6.1f}) bare {r['bare'] * 1e3:6.1f} ms "
                      f"ratio {r['ratio']:.2f} (with BVH build {r['build_s']:.2f} s: {r['ratio_with_build']:.2f})",
                      flush=True)
    ao_size = "256x192" if args.quick else "512x384"
    for code, path in codes.items() if "ao" in parts else ():
        r = run_child(path, ["--scene", args.scene, "--size", ao_size, "--ao", "--reps", str(args.reps),
                             "--ao-samples", str(args.ao_samples)])
        r.update(code=code, scene=Path(args.scene).name)
        result.setdefault("ao", []).append(r)
        print(f"{code:6s} ao {ao_size} {r['ao_samples']} samples: truth {r['truth'] * 1e3:7.1f} ms, bare ray_test "
              f"{r['bare'] * 1e3:6.1f} ms ({r['rays']:,} rays), ratio {r['ratio']:.2f}", flush=True)
    for size in mem_sizes if "memory" in parts else []:
        for code, path in codes.items():
            r = run_child(path, ["--scene", args.scene, "--size", size, "--memory"])
            r.update(code=code, scene=Path(args.scene).name)
            result["memory"].append(r)
            print(f"{code:6s} memory {size:10s} passes {r['passes_s']:.2f} s, peak {r['peak'] / 2**20:7.0f} MiB, "
                  f"before passes {r['rss_before'] / 2**20:6.0f} MiB, beyond the scene "
                  f"{r['beyond_bytes_per_px']:.1f} B/px", flush=True)
    result.update(load=[load0[0], common.loadavg()[0]], wall_s=time.time() - t_start, versions=common.versions(),
                  command=" ".join(sys.argv))
    if args.out:
        Path(args.out).write_text(json.dumps(result, indent=1))
    if tmp is not None:
        tmp.cleanup()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
