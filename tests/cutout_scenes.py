"""A checkerboard cut-out scene with a closed-form answer, shared by the truth and raster
tests of cut-out surfaces (tests/truth/test_cutout_truth.py, tests/raster/test_cutout_raster.py).

An 8 x 8 nearest-filtered 0/1 texture on a square at height HEIGHT over a floor, seen by
an orthographic camera straight down (`down_view`), lit by a directional light at an
angle: a pixel sees the floor exactly where its vertical line crosses the square in a hole
(or misses it), and that floor point is lit exactly where its line towards the light
crosses the square in a hole (or misses it). `pixel_points` and `mask_at` compute both
crossings by hand (the square's uv is an affine function of x and z).
"""

from __future__ import annotations

import numpy as np

from shadowcheck.model.camera import mitsuba_look_at
from shadowcheck.model.scene import Cutout, Light, Mesh, Scene, View

UV_MARGIN = 1e-4
CELLS = 8
HALF = 1.0  # the mask square spans x, z in [-HALF, HALF]
HEIGHT = 0.5
FLOOR_HALF = 2.0
LIGHT_DIR = np.array([0.3, -1.0, 0.2]) / np.linalg.norm([0.3, -1.0, 0.2])


def checker() -> np.ndarray:
    i = np.arange(CELLS)
    return ((i[:, None] + i[None, :]) % 2).astype(np.float32)  # texel (row i, column j): 1 = opaque


def quad(name, sid, half, y, uvs=False, cutout=None):
    v = np.array([[-half, y, -half], [half, y, -half], [half, y, half], [-half, y, half]], np.float32)
    uv = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], np.float32) if uvs else None
    return Mesh(name, sid, v, np.array([[0, 1, 2], [0, 2, 3]], np.int32), "rectangle", uvs=uv, cutout=cutout)


def down_view(width=96, height=96, half=FLOOR_HALF):
    m = mitsuba_look_at([0, 3, 0], [0, 0, 0], [0, 0, -1]) @ np.diag([half, half, 1.0, 1.0])
    return View("top", "orthographic", m, width, height, 0.1, 10.0)


def pixel_points(view: View):
    """World (x, z) of every pixel centre of `down_view` (row 0 = top), by hand: the film
    spans [-half, half]^2; Mitsuba's camera x points left (image right = -left), image up
    is the look_at up (-z)."""
    w, h = view.width, view.height
    half = view.to_world[0, 0] ** 2 + view.to_world[1, 0] ** 2 + view.to_world[2, 0] ** 2
    half = np.sqrt(half)
    left, up = view.to_world[:3, 0] / half, view.to_world[:3, 1] / half
    sx = 1.0 - 2.0 * (np.arange(w) + 0.5) / w  # +1 at the left edge
    sy = 1.0 - 2.0 * (np.arange(h) + 0.5) / h  # +1 at the top
    p = half * (sx[None, :, None] * left + sy[:, None, None] * up)
    return p[..., 0], p[..., 2]


def mask_at(x, z):
    """(opaque, clear): where the line at (x, z) crosses the mask square: an opaque cell,
    and whether it is UV_MARGIN clear of every cell edge and of the square's border."""
    u, v = (x + HALF) / (2 * HALF), (z + HALF) / (2 * HALF)
    inside = (u >= 0) & (u < 1) & (v >= 0) & (v < 1)
    cu, cv = u * CELLS, v * CELLS
    opaque = inside & (((np.floor(cu) + np.floor(cv)) % 2) == 1)
    clear = (np.abs(cu - np.round(cu)) > UV_MARGIN * CELLS) & (np.abs(cv - np.round(cv)) > UV_MARGIN * CELLS)
    return opaque, clear


def checker_scene(view):
    cut = Cutout(opacity=checker(), filter="nearest")
    meshes = (quad("floor", 0, FLOOR_HALF, 0.0), quad("mask", 1, HALF, HEIGHT, uvs=True, cutout=cut))
    sun = Light(0, "sun", "directional", direction=LIGHT_DIR)
    return Scene("checker", meshes, (view,), (sun,))
