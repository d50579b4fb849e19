"""Alpha-tested (cut-out) surfaces in the raster (`raster/cutouts.py`, variant CUTOUT of
the G-buffer and depth passes) against closed forms and the truth.

- The checkerboard mask of tests/cutout_scenes.py: the raster G-buffer sees
  the floor exactly through the holes (hand-computed per pixel), and its shadow states
  equal the truth's on every floor pixel whose light ray crosses the mask more than
  EDGE_TEXELS map texels from a cell edge.
- A bilinear random opacity texture (the GLSL twin of `Cutout.opacity_at`): shape ids
  agree with the truth on >= 99.9 % of the pixels.
- A cut-out plane much larger than a spot light's cone (its triangles are clipped in
  float64 before the depth pass, and the pieces carry their uvs): states agree.
- The bundled scenes/fence.xml: alignment >= 99.9 %; the shadow map's error at the
  lattice grows as the map gets coarser (the hard case of docs/hard-cases.md).
"""

from __future__ import annotations

import numpy as np

from shadowcheck.catalogue import ShadowConfig
from shadowcheck.model.buffers import LIT, SHADOWED
from shadowcheck.model.scene import Cutout, Light, Scene
from shadowcheck.raster.gbuffer import RasterScene
from shadowcheck.truth.trace import TruthScene

import cutout_scenes as checker  # the checkerboard scene and its closed form

MIN_ALIGNMENT = 0.999
#: shadow states are compared where the light ray crosses the mask this many map texels from a cell edge
EDGE_TEXELS = 4


def _truth(scene, view, light):
    with TruthScene(scene) as ts:
        gb = ts.gbuffer(view)
        return gb, ts.light(gb, light)


def test_checkerboard_raster_sees_and_shadows_through_the_holes(gl):
    view = checker.down_view()
    scene = checker.checker_scene(view)
    light = scene.lights[0]
    x, z = checker.pixel_points(view)
    seen_mask, clear_a = checker.mask_at(x, z)
    res = 1024
    with RasterScene(gl, scene) as rs:
        assert rs.cutouts is not None
        sr = rs.shadow(view, light, ShadowConfig(resolution=res))
    np.testing.assert_array_equal(sr.gbuffer.shape_id[clear_a], np.where(seen_mask, 1, 0)[clear_a])
    # the light's orthographic map spans about the scene's diagonal: a texel is at most this wide (in mask uv)
    lo, hi = scene.bounds()
    texel_uv = float(np.linalg.norm(hi - lo)) / res / (2 * checker.HALF)
    t = checker.HEIGHT / -checker.LIGHT_DIR[1]
    u = (x - t * checker.LIGHT_DIR[0] + checker.HALF) / (2 * checker.HALF) * checker.CELLS
    v = (z - t * checker.LIGHT_DIR[2] + checker.HALF) / (2 * checker.HALF) * checker.CELLS
    far = (np.abs(u - np.round(u)) > EDGE_TEXELS * texel_uv * checker.CELLS) & \
          (np.abs(v - np.round(v)) > EDGE_TEXELS * texel_uv * checker.CELLS)
    gb, lt = _truth(scene, view, light)
    floor = clear_a & ~seen_mask & far
    assert floor.sum() > 1500 and (lt.state[floor] == SHADOWED).any() and (lt.state[floor] == LIT).any()
    np.testing.assert_array_equal(sr.state[floor], lt.state[floor])


def test_bilinear_opacity_matches_the_truth(gl):
    view = checker.down_view(128, 128)
    rng = np.random.default_rng(11)
    tex = rng.random((6, 9)).astype(np.float32)
    cut = Cutout(opacity=tex, filter="bilinear", wrap="mirror", to_uv=np.array([[1.7, 0.2, -0.3], [0.0, 1.3, 0.1], [0, 0, 1]]))
    meshes = (checker.quad("floor", 0, checker.FLOOR_HALF, 0.0),
              checker.quad("mask", 1, checker.HALF, checker.HEIGHT, uvs=True, cutout=cut))
    scene = Scene("bilinear", meshes, (view,), (Light(0, "sun", "directional", direction=checker.LIGHT_DIR),))
    gb, lt = _truth(scene, view, scene.lights[0])
    with RasterScene(gl, scene) as rs:
        g = rs.gbuffer(view)
    on_mask = gb.shape_id == 1
    assert 0.1 < on_mask.mean() < 0.4 and ((gb.shape_id == 0) & (np.abs(checker.pixel_points(view)[0]) < 0.9)).any()
    assert (g.shape_id == gb.shape_id).mean() >= MIN_ALIGNMENT


def test_clipped_pieces_keep_their_uvs(gl):
    # a cut-out plane 100 times wider than the spot's footprint: the depth pass clips its
    # two triangles in float64 (CLIP_GUARD) and draws the pieces from the scratch buffer
    view = checker.down_view(96, 96, half=1.0)
    big = 100.0
    tiles = 400  # cells of the checkerboard across the plane: 0.25 units each, as the small mask's
    cut = Cutout(opacity=checker.checker(), filter="nearest", to_uv=np.diag([tiles / checker.CELLS] * 2 + [1.0]))
    meshes = (checker.quad("floor", 0, big, 0.0), checker.quad("mask", 1, big, checker.HEIGHT, uvs=True, cutout=cut))
    pos = np.array([0.2, 3.0, 0.1])
    spot = Light(0, "spot", "spot", position=pos, direction=-pos / np.linalg.norm(pos), cutoff_deg=25.0)
    scene = Scene("big", meshes, (view,), (spot,))
    from shadowcheck.raster.shadowmap import clip_large_triangles
    from shadowcheck.shadowmaps.methods import map_set

    with RasterScene(gl, scene) as rs:
        space = map_set(spot, view, scene.bounds(), ShadowConfig()).spaces[0]
        keep, _ = clip_large_triangles(rs.corners, rs.shape_ids, space, rs.bounding_spheres)
        assert keep is not None and not keep.all()  # the pieces path is taken
        sr = rs.shadow(view, spot, ShadowConfig(resolution=2048))
    gb, lt = _truth(scene, view, spot)
    ev = (lt.state == LIT) | (lt.state == SHADOWED)
    assert ev.sum() > 500 and (lt.state == SHADOWED).any()
    assert (sr.gbuffer.shape_id == gb.shape_id).mean() >= MIN_ALIGNMENT
    assert (sr.state[ev] == lt.state[ev]).mean() >= 0.99  # only hole edges may differ


def test_fence_scene_aligns_and_coarser_maps_miss_more_of_the_lattice(gl):
    from shadowcheck.truth import load_scene

    scene = load_scene("scenes/fence.xml")
    view = scene.views[0].resized(160, 120)
    light = scene.lights[0]
    gb, lt = _truth(scene, view, light)
    ev = (lt.state == LIT) | (lt.state == SHADOWED)
    wrong = {}
    with RasterScene(gl, scene) as rs:
        for res in (256, 2048):
            sr = rs.shadow(view, light, ShadowConfig(resolution=res))
            assert (sr.gbuffer.shape_id == gb.shape_id).mean() >= MIN_ALIGNMENT
            same = ev & (sr.gbuffer.shape_id == gb.shape_id)
            wrong[res] = float((sr.state[same] != lt.state[same]).mean())
    fence = [m.shape_id for m in scene.meshes if m.name == "fence"][0]
    assert ((gb.shape_id != fence) & (gb.shape_id >= 0)).sum() > 0
    assert wrong[2048] < 0.01 and wrong[256] > 2 * wrong[2048], wrong
