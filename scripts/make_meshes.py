#!/usr/bin/env python3
"""Writes the meshes that the bundled scenes reference (scenes/meshes/*.ply).

The project generates its own meshes so that nothing is copied from elsewhere.
Run it again after changing a generator; the files are committed.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

OUT = Path(__file__).resolve().parent.parent / "scenes" / "meshes"


def torus(major=1.0, minor=0.3, n_major=96, n_minor=48):
    """A torus around the y axis: (V, 3) float32 vertices, (F, 3) int32 faces, outward winding."""
    u = np.linspace(0, 2 * np.pi, n_major, endpoint=False)
    v = np.linspace(0, 2 * np.pi, n_minor, endpoint=False)
    uu, vv = np.meshgrid(u, v, indexing="ij")
    r = major + minor * np.cos(vv)
    verts = np.stack([r * np.cos(uu), minor * np.sin(vv), r * np.sin(uu)], -1).reshape(-1, 3)
    i, j = np.meshgrid(np.arange(n_major), np.arange(n_minor), indexing="ij")
    a = i * n_minor + j
    b = ((i + 1) % n_major) * n_minor + j
    c = ((i + 1) % n_major) * n_minor + (j + 1) % n_minor
    d = i * n_minor + (j + 1) % n_minor
    faces = np.concatenate([np.stack([a, d, c], -1).reshape(-1, 3), np.stack([a, c, b], -1).reshape(-1, 3)])
    return verts.astype(np.float32), faces.astype(np.int32)


def stairs(steps=6, width=1.0, rise=0.12, run=0.2):
    """A staircase of closed boxes (many touching faces and shadow-casting edges)."""
    verts, faces = [], []
    cube_v = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], np.float32)
    cube_f = np.array(
        [[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1], [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]],
        np.int32,
    )
    for k in range(steps):
        scale = np.array([width, rise * (k + 1), run], np.float32)
        offset = np.array([0.0, 0.0, run * k], np.float32)
        faces.append(cube_f + len(verts) * 8)
        verts.append(cube_v * scale + offset)
    return np.concatenate(verts), np.concatenate(faces)


def sliver_floor(half=4.0, per_side=256, collinear=64, repeated=32):
    """Hard case (scenes/hard/degenerate.xml): the square [-half, half]^2 at y = 0 as a fan
    of 4 * per_side sliver triangles around its centre (apex angle 90/per_side degrees),
    plus `collinear` exactly zero-area triangles (three consecutive perimeter vertices on
    one side) and `repeated` triangles with a repeated vertex. Normal +y."""
    t = np.linspace(-half, half, per_side + 1)[:-1]
    sides = [
        np.stack([t, np.zeros_like(t), np.full_like(t, half)], -1),  # z = +half, x rising
        np.stack([np.full_like(t, half), np.zeros_like(t), -t], -1),  # x = +half, z falling
        np.stack([-t, np.zeros_like(t), np.full_like(t, -half)], -1),  # z = -half, x falling
        np.stack([np.full_like(t, -half), np.zeros_like(t), t], -1),  # x = -half, z rising
    ]
    rim = np.concatenate(sides)
    verts = np.concatenate([np.zeros((1, 3)), rim])
    n = len(rim)
    k = np.arange(n)
    fan = np.stack([np.zeros(n, int), 1 + (k + 1) % n, 1 + k], -1)
    side = np.arange(collinear) % 4 * per_side + np.arange(collinear) // 4 * 3  # three vertices on one side
    flat = np.stack([1 + side, 1 + side + 1, 1 + side + 2], -1)
    rep = np.stack([np.zeros(repeated, int), np.zeros(repeated, int), 1 + np.arange(repeated) * 7], -1)
    return verts.astype(np.float32), np.concatenate([fan, flat, rep]).astype(np.int32)


def sliver_fan(centre=(0.5, 1.0, 0.0), radius=0.6, segments=512, needles=8):
    """Hard case: a disk standing in the plane z = centre z made of `segments` fan slivers
    (every shadow ray through its middle meets hundreds of shared edges), a few repeated-
    vertex triangles, and `needles` triangles 3 units long and 1e-4 wide beside it."""
    c = np.asarray(centre, np.float64)
    phi = 2 * np.pi * np.arange(segments) / segments
    rim = c + radius * np.stack([np.cos(phi), np.sin(phi), np.zeros_like(phi)], -1)
    verts = [c[None], rim]
    k = np.arange(segments)
    faces = [np.stack([np.zeros(segments, int), 1 + k, 1 + (k + 1) % segments], -1)]
    faces.append(np.stack([np.zeros(4, int), 1 + 4 * np.arange(4), 1 + 4 * np.arange(4)], -1))  # repeated vertex
    base = 1 + segments
    for j in range(needles):
        y = 0.4 + 0.15 * j
        z = -1.5 - 0.1 * j
        verts.append(np.array([[-2.5, y, z], [0.5, y, z], [-1.0, y + 1e-4, z]]))
        faces.append(np.array([[base, base + 1, base + 2]]))
        base += 3
    return np.concatenate(verts).astype(np.float32), np.concatenate(faces).astype(np.int32)


def write_ply(path: Path, verts: np.ndarray, faces: np.ndarray) -> None:
    """Binary little-endian PLY with float vertices and uchar/int face lists."""
    header = (
        "ply\nformat binary_little_endian 1.0\n"
        f"element vertex {len(verts)}\nproperty float x\nproperty float y\nproperty float z\n"
        f"element face {len(faces)}\nproperty list uchar int vertex_indices\nend_header\n"
    ).encode("ascii")
    face_rec = np.zeros(len(faces), dtype=[("n", "u1"), ("idx", "<i4", (3,))])
    face_rec["n"], face_rec["idx"] = 3, faces
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    tmp.write_bytes(header + verts.astype("<f4").tobytes() + face_rec.tobytes())
    tmp.replace(path)


def main() -> int:
    OUT.mkdir(parents=True, exist_ok=True)
    write_ply(OUT / "torus.ply", *torus())
    write_ply(OUT / "stairs.ply", *stairs())
    write_ply(OUT / "sliver_floor.ply", *sliver_floor())
    write_ply(OUT / "sliver_fan.ply", *sliver_fan())
    print(f"wrote torus.ply, stairs.ply, sliver_floor.ply and sliver_fan.ply to {OUT}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
