#!/usr/bin/env python3
"""Writes scenes/long_view.xml and scenes/lispsm_boards.xml (and the meshes they use:
scenes/meshes/icosphere.ply, scenes/meshes/long_view_ground.ply).

A long view over a ground plane under a directional light: boxes, posts and
low-poly spheres scattered from a few metres in front of the camera out to the
far plane, about as many per log-distance step (so shadow boundaries cover the
image at every depth), with a near/far ratio of 600 - the case perspective
shadow-map parameterisations (LiSPSM, cascades) exist for. The light comes from
the side, nearly perpendicular to the view direction (gamma ~ 80 degrees).

The ground is a grid whose lines sit at 0, +-1, +-2, +-4, ... +-512 units from the
camera: tiles grow with distance, so no triangle is much larger than the region of
the shadow map it crosses (a huge triangle clipped in float32 by a strongly warped
light frustum gets its depth plane shifted by a few depth slopes: docs/techniques.md).

lispsm_boards.xml is the scene of LiSPSM's parameter sweep: boards facing both the
viewer and the light at log-uniform depths 2..255 with sizes proportional to depth
(the same size on screen at every depth), each with a small box casting a shadow
edge onto it, a directional light perpendicular to the view direction, f/n = 300.
Every depth octave then carries the same share of shadow boundary on screen, the
weighting LiSPSM's n_opt balances (a ground plane puts most boundary pixels near
the viewer and so favours smaller n).

Deterministic (fixed seeds); run it again after changing it and commit the
outputs. Triangle counts stay small (llvmpipe on 2 cores): a few thousand.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from make_meshes import write_ply  # noqa: E402  (the one PLY writer of the project's generators)

ROOT = Path(__file__).resolve().parent.parent
SCENE = ROOT / "scenes" / "long_view.xml"
BOARDS = ROOT / "scenes" / "lispsm_boards.xml"
MESH = ROOT / "scenes" / "meshes" / "icosphere.ply"
GROUND = ROOT / "scenes" / "meshes" / "long_view_ground.ply"

SEED = 2004  # Wimmer, Scherzer, Purgathofer
NEAR, FAR = 1.0, 500.0  # f / n = 500
EYE = (0.0, 1.5, 0.0)
TARGET = (0.0, 0.0, -6.0)
FOV_X = 60.0
GROUND_HALF = 540.0  # the ground reaches past the far plane in every visible direction
SUN = (1.0, -0.75, 0.18)  # from the camera's left, above
OBJECTS = 100
DIST_RANGE = (1.5, 470.0)


def icosphere(subdivisions: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """Unit icosphere: (V, 3) float64 vertices on the sphere, (F, 3) int32 faces wound
    counter-clockwise from outside. 20 * 4^subdivisions faces."""
    t = (1.0 + 5.0**0.5) / 2.0
    v = [(-1, t, 0), (1, t, 0), (-1, -t, 0), (1, -t, 0), (0, -1, t), (0, 1, t), (0, -1, -t), (0, 1, -t),
         (t, 0, -1), (t, 0, 1), (-t, 0, -1), (-t, 0, 1)]
    f = [(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4), (11, 10, 2), (10, 7, 6),
         (7, 1, 8), (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8), (3, 8, 9), (4, 9, 5), (2, 4, 11), (6, 2, 10), (8, 6, 7),
         (9, 8, 1)]
    verts = [np.array(p, np.float64) / np.linalg.norm(p) for p in v]
    faces = list(f)
    for _ in range(subdivisions):
        cache: dict = {}

        def mid(a, b):
            key = (min(a, b), max(a, b))
            if key not in cache:
                m = verts[a] + verts[b]
                verts.append(m / np.linalg.norm(m))
                cache[key] = len(verts) - 1
            return cache[key]

        new = []
        for a, b, c in faces:
            ab, bc, ca = mid(a, b), mid(b, c), mid(c, a)
            new += [(a, ab, ca), (b, bc, ab), (c, ca, bc), (ab, bc, ca)]
        faces = new
    return np.array(verts), np.array(faces, np.int32)


def ground_grid(half: float) -> tuple[np.ndarray, np.ndarray]:
    """The square [-half, half]^2 at y = 0 as a grid with lines at 0, +-1, +-2, +-4, ...
    (and +-half): (V, 3) vertices, (F, 3) faces wound so the normal is +y."""
    steps = [0.0]
    e = 1.0
    while e < half:
        steps.append(e)
        e *= 2.0
    steps.append(half)
    ticks = np.array(sorted({-t for t in steps} | set(steps)))
    gx, gz = np.meshgrid(ticks, ticks, indexing="ij")
    verts = np.stack([gx, np.zeros_like(gx), gz], -1).reshape(-1, 3)
    m = len(ticks)
    i, j = np.meshgrid(np.arange(m - 1), np.arange(m - 1), indexing="ij")
    a = (i * m + j).ravel()
    b, c, d = a + m, a + m + 1, a + 1  # (i+1, j), (i+1, j+1), (i, j+1)
    faces = np.concatenate([np.stack([a, d, c], -1), np.stack([a, c, b], -1)])
    return verts, faces.astype(np.int32)


def f3(x: float) -> str:
    return f"{x:.4f}".rstrip("0").rstrip(".")


def objects(rng: np.random.Generator) -> list[str]:
    """Shape elements: distance log-uniform along the view, lateral position inside the
    view's horizontal field (with a margin), sizes growing with distance (so far ones
    still cover pixels)."""
    tan_half = np.tan(np.radians(FOV_X / 2.0))
    out = []
    for k in range(OBJECTS):
        dist = float(np.exp(rng.uniform(np.log(DIST_RANGE[0]), np.log(DIST_RANGE[1]))))
        x = float(rng.uniform(-1.3, 1.3) * tan_half * dist)
        z = -dist
        grow = 1.0 + dist / 20.0
        kind = rng.choice(["box", "post", "ball"], p=[0.6, 0.2, 0.2])
        if kind == "box":
            sx, sy, sz = (float(v) for v in rng.uniform(0.15, 0.5, 3) * grow)
            angle = float(rng.uniform(0, 90))
            out.append(
                f'    <shape type="cube" id="box{k}">\n        <transform name="to_world">\n'
                f'            <scale x="{f3(sx)}" y="{f3(sy)}" z="{f3(sz)}"/>\n'
                f'            <rotate y="1" angle="{f3(angle)}"/>\n'
                f'            <translate x="{f3(x)}" y="{f3(sy)}" z="{f3(z)}"/>\n        </transform>\n    </shape>'
            )
        elif kind == "post":
            r = float(rng.uniform(0.04, 0.1) * grow)
            hgt = float(rng.uniform(0.8, 2.0) * grow)
            out.append(
                f'    <shape type="cube" id="post{k}">\n        <transform name="to_world">\n'
                f'            <scale x="{f3(r)}" y="{f3(hgt / 2)}" z="{f3(r)}"/>\n'
                f'            <translate x="{f3(x)}" y="{f3(hgt / 2)}" z="{f3(z)}"/>\n        </transform>\n    </shape>'
            )
        else:
            r = float(rng.uniform(0.2, 0.5) * grow)
            lift = float(rng.choice([0.0, rng.uniform(0.2, 1.0) * r]))
            out.append(
                f'    <shape type="ply" id="ball{k}">\n        <string name="filename" value="meshes/icosphere.ply"/>\n'
                f'        <transform name="to_world">\n            <scale value="{f3(r)}"/>\n'
                f'            <translate x="{f3(x)}" y="{f3(r + lift)}" z="{f3(z)}"/>\n        </transform>\n    </shape>'
            )
    return out


def scene_xml() -> str:
    rng = np.random.default_rng(SEED)
    body = "\n\n".join(objects(rng))
    return f"""<!-- A long view over a ground plane under a directional light: {OBJECTS} boxes, posts and
     low-poly spheres from {DIST_RANGE[0]} to {DIST_RANGE[1]:.0f} units in front of the camera, near/far = {NEAR}/{FAR:.0f}
     (f/n = {FAR / NEAR:.0f}). The case for LiSPSM and cascaded shadow maps. Generated by
     scripts/make_long_view.py (seed {SEED}); do not edit by hand. Written for shadowcheck. -->
<scene version="3.0.0">
    <sensor type="perspective" id="camera">
        <float name="fov" value="{f3(FOV_X)}"/>
        <string name="fov_axis" value="x"/>
        <float name="near_clip" value="{f3(NEAR)}"/>
        <float name="far_clip" value="{f3(FAR)}"/>
        <transform name="to_world">
            <lookat origin="{', '.join(f3(v) for v in EYE)}" target="{', '.join(f3(v) for v in TARGET)}" up="0, 1, 0"/>
        </transform>
        <film type="hdrfilm">
            <integer name="width" value="512"/>
            <integer name="height" value="384"/>
        </film>
    </sensor>

    <emitter type="directional" id="sun">
        <vector name="direction" x="{f3(SUN[0])}" y="{f3(SUN[1])}" z="{f3(SUN[2])}"/>
        <rgb name="irradiance" value="3"/>
    </emitter>

    <shape type="ply" id="ground">
        <string name="filename" value="meshes/long_view_ground.ply"/>
    </shape>

{body}
</scene>
"""


BOARDS_SEED = 7
BOARDS_NEAR, BOARDS_FAR = 1.0, 300.0
BOARDS_COUNT = 60


def boards_xml() -> str:
    w, h = 256, 192
    eye = np.array([0.0, 1.0, 0.0])
    v = np.array([0.0, 0.0, -1.0])
    light = np.array([0.5, -1.0, 0.0]) / np.linalg.norm([0.5, -1.0, 0.0])  # perpendicular to v
    normal = -v - light
    normal /= np.linalg.norm(normal)  # the boards face both the viewer and the light
    rng = np.random.default_rng(BOARDS_SEED)
    tx = np.tan(np.radians(FOV_X / 2.0))
    ty = tx * h / w

    def vec(a):
        return ", ".join(f3(float(x)) for x in a)

    shapes = []
    for k in range(BOARDS_COUNT):
        z = float(np.exp(rng.uniform(np.log(2.0 * BOARDS_NEAR), np.log(0.85 * BOARDS_FAR))))
        sx, sy = rng.uniform(-0.75, 0.75), rng.uniform(-0.7, 0.7)
        c = eye + z * v + np.array([sx * tx * z, sy * ty * z, 0.0])
        size = 0.05 * z
        caster = c - light * (1.2 * size) + np.array([0.4 * size, 0.0, 0.0])
        shapes.append(
            f'    <shape type="cube" id="board{k}">\n        <transform name="to_world">\n'
            f'            <scale x="{f3(size)}" y="{f3(size)}" z="{f3(0.02 * size)}"/>\n'
            f'            <lookat origin="{vec(c)}" target="{vec(c + normal)}" up="0, 1, 0"/>\n        </transform>\n    </shape>\n'
            f'    <shape type="cube" id="caster{k}">\n        <transform name="to_world">\n'
            f'            <scale value="{f3(0.35 * size)}"/>\n            <translate x="{f3(caster[0])}" y="{f3(caster[1])}" z="{f3(caster[2])}"/>\n'
            f'        </transform>\n    </shape>'
        )
    body = "\n\n".join(shapes)
    return f"""<!-- LiSPSM's parameter sweep scene: {BOARDS_COUNT} boards facing the viewer and the light at log-uniform
     depths with sizes proportional to depth, each with a small box casting a shadow edge onto it;
     a directional light perpendicular to the view direction; near/far = {f3(BOARDS_NEAR)}/{f3(BOARDS_FAR)}.
     Generated by scripts/make_long_view.py (seed {BOARDS_SEED}); do not edit by hand. Written for shadowcheck. -->
<scene version="3.0.0">
    <sensor type="perspective" id="camera">
        <float name="fov" value="{f3(FOV_X)}"/>
        <string name="fov_axis" value="x"/>
        <float name="near_clip" value="{f3(BOARDS_NEAR)}"/>
        <float name="far_clip" value="{f3(BOARDS_FAR)}"/>
        <transform name="to_world">
            <lookat origin="{vec(eye)}" target="{vec(eye + v)}" up="0, 1, 0"/>
        </transform>
        <film type="hdrfilm">
            <integer name="width" value="{w}"/>
            <integer name="height" value="{h}"/>
        </film>
    </sensor>

    <emitter type="directional" id="sun">
        <vector name="direction" x="{f3(light[0])}" y="{f3(light[1])}" z="{f3(light[2])}"/>
        <rgb name="irradiance" value="3"/>
    </emitter>

{body}
</scene>
"""


def main() -> int:
    verts, faces = icosphere(2)
    write_ply(MESH, verts, faces)
    gv, gf = ground_grid(GROUND_HALF)
    write_ply(GROUND, gv, gf)
    SCENE.write_text(scene_xml())
    BOARDS.write_text(boards_xml())
    print(f"wrote {MESH.relative_to(ROOT)} ({len(faces)} faces), {GROUND.relative_to(ROOT)} ({len(gf)} faces),"
          f" {SCENE.relative_to(ROOT)} ({OBJECTS} objects) and {BOARDS.relative_to(ROOT)} ({BOARDS_COUNT} boards)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
