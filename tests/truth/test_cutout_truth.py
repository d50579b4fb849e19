"""The truth through cut-out surfaces (`truth/cutout.py`) against closed forms.

A checkerboard mask (an 8 x 8 nearest-filtered 0/1 texture on a square at height H over
a floor) seen by an orthographic camera straight down, lit by a directional light at an
angle: a pixel sees the floor exactly where its vertical line crosses the square in a
hole (or misses it), and that floor point is lit exactly where the line towards the
light crosses the square in a hole (or misses it). Both crossings are computed here by
hand (the square's uv is an affine function of x and z), so the expected shape ids and
states come without the code under test. Pixels whose crossing lies within UV_MARGIN of
a cell edge are left out (float32 barycentrics decide those).

A fully transparent mask (constant opacity 0) changes nothing: AO and area-light truths
are identical to the scene without it (same samples, same rays).
"""

from __future__ import annotations

import numpy as np
import pytest

from shadowcheck.model.buffers import LIT, SHADOWED
from shadowcheck.model.camera import mitsuba_look_at
from shadowcheck.model.scene import AreaEmitter, Cutout, Light, Mesh, Scene, View, area_light
from shadowcheck.truth.trace import TruthScene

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


def test_checkerboard_truth_matches_the_closed_form():
    view = down_view()
    scene = checker_scene(view)
    x, z = pixel_points(view)
    seen_mask, clear_a = mask_at(x, z)  # the camera's vertical line
    t = HEIGHT / -LIGHT_DIR[1]  # from the floor point to the mask plane, towards the light
    blocked, clear_b = mask_at(x - t * LIGHT_DIR[0], z - t * LIGHT_DIR[2])
    with TruthScene(scene) as ts:
        assert ts.cutouts is not None
        gb = ts.gbuffer(view)
        lt = ts.light(gb, scene.lights[0])
    np.testing.assert_array_equal(gb.shape_id[clear_a], np.where(seen_mask, 1, 0)[clear_a])
    floor = clear_a & clear_b & ~seen_mask
    assert floor.sum() > 2000 and blocked[floor].any() and (~blocked[floor]).any()
    np.testing.assert_array_equal(lt.state[floor], np.where(blocked, SHADOWED, LIT)[floor])
    np.testing.assert_array_equal(lt.state[clear_a & seen_mask], LIT)  # the mask's top sees the sky
    # occluders of the shadowed floor are the mask, H / cos away along the light
    sh = floor & blocked
    np.testing.assert_allclose(lt.occluder_distance[sh], t, rtol=1e-5)


def test_opaque_scene_takes_todays_path():
    view = down_view(16, 16)
    meshes = (quad("floor", 0, FLOOR_HALF, 0.0), quad("mask", 1, HALF, HEIGHT, uvs=True, cutout=Cutout(opacity=0.7)))
    with TruthScene(Scene("opaque", meshes, (view,), ())) as ts:
        assert ts.cutouts is None  # a constant opacity above the cutoff is opaque: no cut-out tracing


def _hole_scenes(view, light):
    floor = quad("floor", 0, FLOOR_HALF, 0.0)
    lights = () if light is None else (light,)
    plain = Scene("plain", (floor, quad("mask", 1, HALF, HEIGHT)), (view,), lights)
    holed = Scene("holed", (floor, quad("mask", 1, HALF, HEIGHT, cutout=Cutout(opacity=0.0))), (view,), lights)
    without = Scene("without", (floor,), (view,), lights)
    return plain, holed, without


def test_fully_transparent_mask_changes_no_ao():
    from shadowcheck.truth.ao import trace_ao

    view = down_view(24, 24)
    plain, holed, without = _hole_scenes(view, None)
    out = []
    for scene in (holed, without, plain):
        with TruthScene(scene) as ts:
            gb = ts.gbuffer(view)
            out.append(trace_ao(ts, gb, radius=1.0, samples=16, seed=3, fast=False, extent=6.0))
    np.testing.assert_array_equal(out[0].ao, out[1].ao)
    under = np.isfinite(out[2].ao) & (out[2].ao < 0.99)
    assert under.sum() > 50 and (out[0].ao[under] > out[2].ao[under]).all()  # the opaque square occludes


def test_fully_transparent_mask_changes_no_area_light_truth():
    view = down_view(24, 24)
    panel = quad("panel", 2, 0.4, 1.5)
    emitter = AreaEmitter.from_mesh(panel)  # its winding normal points down: it emits downwards
    light = area_light(0, "panel", emitter)
    results = []
    for scene in _hole_scenes(view, light)[1:]:
        scene = Scene(scene.path, scene.meshes + (Mesh(panel.name, len(scene.meshes), panel.vertices, panel.faces,
                                                       "rectangle"),), scene.views, scene.lights)
        with TruthScene(scene) as ts:
            gb = ts.gbuffer(view)
            results.append(ts.area_light(gb, light, samples=16, seed=1, fast=False))
    np.testing.assert_array_equal(results[0].visibility, results[1].visibility)
    vis = results[0].visibility
    assert np.isfinite(vis).sum() > 100 and np.nanmax(vis) == pytest.approx(1.0)
