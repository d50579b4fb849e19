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


def write_ply(path: Path, verts: np.ndarray, faces: np.ndarray) -> None:
    """Binary little-endian PLY with float vertices and uchar/int face lists."""
    header = (
        "ply\nformat binary_little_endian 1.0\n"
        f"element vertex {len(verts)}\nproperty float x\nproperty float y\nproperty float z\n"
        f"element face {len(faces)}\nproperty list uchar int vertex_indices\nend_header\n"
    ).encode("ascii")
    face_rec = np.zeros(len(faces), dtype=[("n", "u1"), ("idx", "<i4", (3,))])
    face_rec["n"], face_rec["idx"] = 3, faces
    tmp = path.with_suffix(".tmp")
    tmp.write_bytes(header + verts.astype("<f4").tobytes() + face_rec.tobytes())
    tmp.replace(path)


def main() -> int:
    OUT.mkdir(parents=True, exist_ok=True)
    write_ply(OUT / "torus.ply", *torus())
    write_ply(OUT / "stairs.ply", *stairs())
    print(f"wrote {OUT / 'torus.ply'} and {OUT / 'stairs.ply'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
