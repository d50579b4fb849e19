"""Issue 18, speed: shadow volumes against the uniform shadow map at 2048^2 and 4096^2 on the
same scenes, as ratios.

Scene: a UV sphere of N triangles (`model.tessellate.unit_sphere`, closed: the silhouette
path) standing on a ground plane, lit by a spot light from above and the side, seen by a
perspective camera; the same `Scene` for every technique, its G-buffer drawn once and
given to every call (so no technique pays for it).

- against triangles: N = 10^3 .. 10^6 (as far as --max-triangles allows) at 256x192;
- against resolution: films 128x96 .. 1024x768 at N = 10^4.

Per run (median of --repeats after one warm-up, interleaved so that every technique sees
the same load): the technique's own passes from `ShadowRaster.timings` (volumes:
'silhouette', the CPU silhouette / extrusion / upload, and 'volumes', the counting pass;
maps: 'shadow' and 'resolve'), and the wall time of the whole `RasterScene.shadow` call
(passes, readbacks, the per-pixel report). GL passes are timed as shadowcheck times them
(`GL.measure`: wall clock after glFinish on llvmpipe). Ratios: volumes / map, < 1 where
volumes are faster.

    .venv/bin/python benchmarks/shadow_volumes.py [--max-triangles 1000000] [--repeats 3] --out FILE.json
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import common  # noqa: E402

TRIANGLES = (1_000, 10_000, 100_000, 1_000_000)
FILMS = ((128, 96), (256, 192), (512, 384), (1024, 768))
MAP_SIZES = (2048, 4096)


def sphere_scene(triangles: int, width: int, height: int):
    """The benchmark scene with a sphere of about `triangles` triangles."""
    from shadowcheck.model.camera import mitsuba_look_at
    from shadowcheck.model.scene import Light, Mesh, Scene, View
    from shadowcheck.model.tessellate import unit_sphere

    rings = max(2, int(round(np.sqrt(triangles / 4.0))) + 1)  # F = 2 s (r - 1) with s = 2 (r - 1)
    verts, faces = unit_sphere(2 * (rings - 1), rings)
    ball = Mesh("ball", 1, (verts + [0.0, 0.0, 1.0]).astype(np.float32)[:, [0, 2, 1]], faces, "sphere")
    g = 6.0
    ground = Mesh("ground", 0, np.array([[-g, 0, -g], [g, 0, -g], [g, 0, g], [-g, 0, g]], np.float32),
                  np.array([[0, 2, 1], [0, 3, 2]], np.int32), "rectangle")
    eye = np.array([0.0, 4.0, 7.0])
    view = View("cam", "perspective", mitsuba_look_at(eye, [0.0, 0.5, 0.0], [0.0, 1.0, 0.0]), width, height, 0.1,
                100.0, fov_x_deg=50.0)
    pos = np.array([3.0, 6.0, 2.0])
    spot = Light(0, "spot", "spot", position=pos, direction=-pos / np.linalg.norm(pos), cutoff_deg=40.0)
    return Scene("sphere-on-ground", (ground, ball), (view,), (spot,)), view, spot


def passes(timings: dict, names: tuple[str, ...]) -> float:
    return float(sum(timings.get(n, 0.0) for n in names))


def measure_scene(gl, scene, view, light, repeats: int) -> dict:
    """{technique: {'passes', 'call', and per pass}} medians for volumes and the maps."""
    from shadowcheck.catalogue import ShadowConfig
    from shadowcheck.raster.gbuffer import RasterScene

    configs = {"shadow-volume": (ShadowConfig(method="shadow-volume"), ("silhouette", "volumes"))}
    for size in MAP_SIZES:
        configs[f"uniform-{size}"] = (ShadowConfig(method="uniform", resolution=size), ("shadow", "resolve"))
    out = {name: {"passes": [], "call": [], "timings": []} for name in configs}
    with RasterScene(gl, scene) as rs:
        gbuffer = rs.gbuffer(view)
        for name, (cfg, _) in configs.items():  # warm-up: shader compiles, adjacency, first uploads
            rs.shadow(view, light, cfg, gbuffer)
        cost = None
        for _ in range(repeats):
            for name, (cfg, names) in configs.items():
                t0 = time.perf_counter()
                sr = rs.shadow(view, light, cfg, gbuffer)
                out[name]["call"].append(time.perf_counter() - t0)
                out[name]["passes"].append(passes(sr.timings, names))
                out[name]["timings"].append(dict(sr.timings))
                if sr.cost:
                    cost = sr.cost
    result = {}
    for name, (cfg, names) in configs.items():
        r = out[name]
        result[name] = {"passes_s": float(np.median(r["passes"])), "call_s": float(np.median(r["call"])),
                        **{f"{n}_s": float(np.median([t.get(n, 0.0) for t in r["timings"]])) for n in names}}
    result["shadow-volume"]["cost"] = cost
    for size in MAP_SIZES:
        m = result[f"uniform-{size}"]
        result[f"ratio_volume_vs_{size}"] = {"passes": result["shadow-volume"]["passes_s"] / m["passes_s"],
                                             "call": result["shadow-volume"]["call_s"] / m["call_s"],
                                             "gl_pass": result["shadow-volume"]["volumes_s"] / m["passes_s"]}
    return result


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--max-triangles", type=int, default=1_000_000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args(argv)
    from shadowcheck.raster.context import gl_context

    rec = common.Recorder("shadow_volumes")
    with gl_context() as gl:
        rec.data["machine"]["gl_renderer"] = gl.device
        rows = []
        for n in [t for t in TRIANGLES if t <= args.max_triangles]:
            scene, view, light = sphere_scene(n, 256, 192)
            t0 = time.perf_counter()
            r = measure_scene(gl, scene, view, light, args.repeats)
            r.update(triangles=int(sum(len(m.faces) for m in scene.meshes)), width=256, height=192,
                     seconds=time.perf_counter() - t0, load=round(common.loadavg()[0], 2))
            rows.append(r)
            print(f"triangles {r['triangles']}: volume {r['shadow-volume']['passes_s'] * 1e3:.1f} ms "
                  f"(silhouette {r['shadow-volume']['silhouette_s'] * 1e3:.1f}, pass {r['shadow-volume']['volumes_s'] * 1e3:.1f}); "
                  + "; ".join(f"map {s}: {r[f'uniform-{s}']['passes_s'] * 1e3:.1f} ms, ratio {r[f'ratio_volume_vs_{s}']['passes']:.2f}"
                              for s in MAP_SIZES), flush=True)
        rec.data["against_triangles"] = rows
        rows = []
        for w, h in FILMS:
            scene, view, light = sphere_scene(10_000, w, h)
            r = measure_scene(gl, scene, view, light, args.repeats)
            r.update(triangles=int(sum(len(m.faces) for m in scene.meshes)), width=w, height=h,
                     load=round(common.loadavg()[0], 2))
            rows.append(r)
            print(f"film {w}x{h}: volume {r['shadow-volume']['passes_s'] * 1e3:.1f} ms "
                  f"(silhouette {r['shadow-volume']['silhouette_s'] * 1e3:.1f}, pass {r['shadow-volume']['volumes_s'] * 1e3:.1f}, "
                  f"fill {r['shadow-volume']['cost']['fill_fragments']}); "
                  + "; ".join(f"map {s}: {r[f'uniform-{s}']['passes_s'] * 1e3:.1f} ms, ratio {r[f'ratio_volume_vs_{s}']['passes']:.2f}"
                              for s in MAP_SIZES), flush=True)
        rec.data["against_resolution"] = rows
    rec.save(args.out)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
