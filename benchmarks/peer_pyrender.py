"""The pyrender side of pyrender_accuracy.py (runs in benchmarks/.venv-peers, EGL).

    PYOPENGL_PLATFORM=egl benchmarks/.venv-peers/bin/python benchmarks/peer_pyrender.py IN.npz OUT.npz [--repeats 3]

IN.npz: per shape k `tris_k` (n, 3, 3) float32 (scene frame), `shape_ids`,
`camera_pose` (4x4, GL eye frame -> scene frame), `intrinsics` (fx, fy, cx, cy),
`size` (W, H), `clip` (znear, zfar), `light_pos`, `light_dir`, `cone` (outer,
inner) in radians.

What it does: one pyrender Scene (no ambient light), every shape a mesh with a
white, non-metallic, rough material, flat normals; an IntrinsicsCamera with
the view's fx, fy, cx, cy; a SpotLight at the light's position and direction.
It renders

- SEG: shape id + 1 in the red channel (alignment of the shapes);
- depth (pyrender's linear eye-space z, for the depth alignment check);
- colour with RenderFlags.SHADOWS_SPOT and colour without shadows, at two
  intensities (a low one that saturates no pixel and a 64x brighter one for
  dim pixels), since pyrender only returns 8-bit sRGB-ish colour (it writes
  pow(c, 1/2.2), clamped).

Visibility per pixel = (with / without) ** 2.2 from the brightest unsaturated
pair (the shadow term multiplies the unshadowed radiance: pyrender computes
res * (1 - shadow)). Pixels whose unshadowed value is below MIN_VALUE in both
pairs (no light reaches them: facing away, outside the cone) are nan.

Timings: one render with SHADOWS_SPOT (its shadow pass at SHADOW_TEX_SZ =
2048, the main pass, colour + depth readback), median of `repeats`.
"""

from __future__ import annotations

import json
import os
import statistics
import sys
import time

os.environ.setdefault("PYOPENGL_PLATFORM", "egl")

import numpy as np  # noqa: E402

MIN_VALUE = 24  # 8-bit value below which a ratio is too coarse to classify
GAIN = 64.0


def main(argv):
    import pyrender
    import trimesh
    from pyrender.constants import SHADOW_TEX_SZ

    src, dst = argv[0], argv[1]
    repeats = int(argv[argv.index("--repeats") + 1]) if "--repeats" in argv else 3
    data = np.load(src)
    w, h = (int(x) for x in data["size"])
    fx, fy, cx, cy = (float(x) for x in data["intrinsics"])
    znear, zfar = (float(x) for x in data["clip"])
    outer, inner = (float(x) for x in data["cone"])
    ids = [int(x) for x in data["shape_ids"]]

    scene = pyrender.Scene(ambient_light=[0.0, 0.0, 0.0], bg_color=[0.0, 0.0, 0.0, 0.0])
    material = pyrender.MetallicRoughnessMaterial(baseColorFactor=[1.0, 1.0, 1.0, 1.0], metallicFactor=0.0,
                                                  roughnessFactor=1.0, doubleSided=True)
    seg_map = {}
    for k in ids:
        tris = data[f"tris_{k}"].astype(np.float64)
        mesh = trimesh.Trimesh(vertices=tris.reshape(-1, 3), faces=np.arange(3 * len(tris)).reshape(-1, 3), process=False)
        node = scene.add(pyrender.Mesh.from_trimesh(mesh, material=material, smooth=False))
        seg_map[node] = [k + 1, 0, 0]
    cam = pyrender.IntrinsicsCamera(fx=fx, fy=fy, cx=cx, cy=cy, znear=znear, zfar=zfar)
    scene.add(cam, pose=data["camera_pose"])
    z = -np.asarray(data["light_dir"], np.float64)
    z /= np.linalg.norm(z)
    helper = np.array([0.0, 1.0, 0.0]) if abs(z[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    lpose = np.eye(4)
    lpose[:3, 0], lpose[:3, 1], lpose[:3, 2], lpose[:3, 3] = x, y, z, data["light_pos"]
    light = pyrender.SpotLight(color=[1.0, 1.0, 1.0], intensity=1.0, innerConeAngle=inner, outerConeAngle=outer)
    lnode = scene.add(light, pose=lpose)
    r = pyrender.OffscreenRenderer(w, h)
    seg, _ = r.render(scene, flags=pyrender.RenderFlags.SEG, seg_node_map=seg_map)
    seg_id = seg[..., 0].astype(np.int32) - 1
    # calibrate: the brightest unshadowed pixel at ~240 of 255 at the low intensity
    _, depth = r.render(scene, flags=pyrender.RenderFlags.NONE)
    light.intensity = 1.0
    probe, _ = r.render(scene, flags=pyrender.RenderFlags.NONE)
    peak = max(float(probe[..., 0].max()) / 255.0, 1e-6)
    light.intensity = (240.0 / 255.0 / peak) ** 2.2  # linear radiance scales with intensity; output is ^(1/2.2)
    pairs = []
    for gain in (1.0, GAIN):
        light.intensity *= gain
        with_s, _ = r.render(scene, flags=pyrender.RenderFlags.SHADOWS_SPOT)
        without, _ = r.render(scene, flags=pyrender.RenderFlags.NONE)
        pairs.append((with_s[..., 0].astype(np.float64), without[..., 0].astype(np.float64)))
    light.intensity /= GAIN
    vis = np.full((h, w), np.nan)
    for with_s, without in pairs:  # low first, then the bright pair where it is unsaturated
        ok = (without >= MIN_VALUE) & (without < 255)
        vis[ok] = np.clip(with_s[ok] / without[ok], 0.0, 1.0) ** 2.2
    times = []
    r.render(scene, flags=pyrender.RenderFlags.SHADOWS_SPOT)
    for _ in range(repeats):
        t0 = time.perf_counter()
        r.render(scene, flags=pyrender.RenderFlags.SHADOWS_SPOT)
        times.append(time.perf_counter() - t0)
    from OpenGL import GL

    info = {"renderer": GL.glGetString(GL.GL_RENDERER).decode(), "version": GL.glGetString(GL.GL_VERSION).decode()}
    r.delete()
    import OpenGL

    meta = {
        "frame_s": {"median": statistics.median(times), "min": min(times), "max": max(times), "samples": times},
        "shadow_map_size": SHADOW_TEX_SZ,
        "unknown_pixels": int(np.isnan(vis).sum()),
        "gl": info,
        "versions": {"pyrender": pyrender.__version__, "PyOpenGL": OpenGL.__version__, "trimesh": trimesh.__version__,
                     "numpy": np.__version__},
        "light_intensity": light.intensity,
        "spot_shadow_bias": "max(0.001 * (1 - n.l), 0.0001) / w, 3x3 PCF of bilinear compares (pyrender mesh.frag)",
    }
    del lnode
    np.savez(dst, vis=vis.astype(np.float32), seg=seg_id, depth=depth.astype(np.float32), meta=json.dumps(meta))


if __name__ == "__main__":
    main(sys.argv[1:])
