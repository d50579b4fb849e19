"""The truth through cut-out surfaces (`truth/cutout.py`) against closed forms.

The checkerboard mask of tests/cutout_scenes.py: the expected shape ids and states come
from its hand-computed crossings, without the code under test. Pixels whose crossing
lies within UV_MARGIN of a cell edge are left out (float32 barycentrics decide those).

A fully transparent mask (constant opacity 0) changes nothing: AO and area-light truths
are identical to the scene without it (same samples, same rays).
"""

from __future__ import annotations

import numpy as np
import pytest

from shadowcheck.model.buffers import LIT, SHADOWED
from shadowcheck.model.scene import AreaEmitter, Cutout, Mesh, Scene, area_light
from shadowcheck.truth.trace import TruthScene

from cutout_scenes import FLOOR_HALF, HALF, HEIGHT, LIGHT_DIR, checker_scene, down_view, mask_at, pixel_points, quad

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
