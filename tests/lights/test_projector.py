"""Projector lights (`lights/projector.py`, `shadowmaps/projector.py`, the loader's
projector case, the LIGHT_PROJECTOR resolve variant) against closed forms.

- The frustum the loader reads from Mitsuba's emitter equals tan(fov / 2) and the
  irradiance texture's aspect, for fov_axis x and y (a dict scene with a 4 x 2 bitmap).
- A projector straight above a floor, seen by an orthographic camera straight down:
  the lit region is the rectangle |x| <= tx h, |z| <= ty h (h: the height; tx, ty from
  the fov and the aspect in float64), so the pixel mask is computed here by hand from
  the pixel centres; truth and raster must both give it (OUTSIDE elsewhere).
- The bundled scenes/projector_boxes.xml: truth and raster agree on the states and the
  shape ids (alignment >= 99.9 %).
"""

from __future__ import annotations

import numpy as np
import pytest

from shadowcheck.lights import LIGHT_KINDS, light_kind
from shadowcheck.model.buffers import LIT, OUTSIDE
from shadowcheck.model.camera import mitsuba_look_at
from shadowcheck.model.scene import Light
from shadowcheck.shadowmaps.frames import map_coords
from shadowcheck.shadowmaps.methods import methods_for
from shadowcheck.shadowmaps.projector import projector_light_space

# Mitsuba keeps the fov in float32: the frustum it lights is tan(fov/2) to this relative precision.
FLOAT32_REL = 1e-6
# A pixel centre this close (relative) to the frustum's edge may fall either side in float32.
EDGE_MARGIN = 1e-4
MIN_ALIGNMENT = 0.999


def _projector_dict(fov, fov_axis, size, height=3.0, up=(0, 0, -1)):
    import mitsuba as mi  # the loader has set the variant

    w, h = size
    return {"type": "projector", "fov": fov, "fov_axis": fov_axis,
            "to_world": mi.ScalarTransform4f().look_at(origin=[0, height, 0], target=[0, 0, 0], up=list(up)),
            "irradiance": {"type": "bitmap", "data": mi.TensorXf(np.ones((h, w, 1), np.float32)), "raw": True}}


def _floor_scene(fov, fov_axis, size, *, film=(96, 72), half=2.0, height=3.0):
    """A projector `height` above the floor y = 0, an orthographic camera straight down whose
    film spans |x| <= half (and |z| <= half / aspect)."""
    from shadowcheck.truth import load_scene, variant

    mi = variant.mitsuba()
    cam_to_world = mi.ScalarTransform4f().look_at(origin=[0, 5, 0], target=[0, 0, 0], up=[0, 0, -1]) @ \
        mi.ScalarTransform4f().scale([half, half, 1])
    return load_scene({
        "type": "scene",
        "cam": {"type": "orthographic", "to_world": cam_to_world, "near_clip": 0.1, "far_clip": 20,
                "film": {"type": "hdrfilm", "width": film[0], "height": film[1]}},
        "light": _projector_dict(fov, fov_axis, size, height),
        "floor": {"type": "rectangle",
                  "to_world": mi.ScalarTransform4f().rotate([1, 0, 0], -90) @ mi.ScalarTransform4f().scale(3 * half)},
    })


@pytest.mark.parametrize("fov_axis", ["x", "y"])
def test_loader_reads_fov_and_texture_aspect(fov_axis):
    scene = _floor_scene(40.0, fov_axis, (4, 2))
    light = scene.lights[0]
    assert light.kind == "projector" and light_kind(light) is LIGHT_KINDS["projector"]
    t = np.tan(np.radians(20.0))
    want = (t, t / 2.0) if fov_axis == "x" else (2.0 * t, t)  # aspect 4 / 2
    np.testing.assert_allclose(light.frustum_tan, want, rtol=FLOAT32_REL)
    np.testing.assert_allclose(light.position + scene.origin, [0, 3, 0], atol=1e-12)
    np.testing.assert_allclose(light.direction, [0, -1, 0], atol=1e-12)
    assert methods_for("projector") == ("uniform",)


def _hand_mask(view_w, view_h, half, fov, aspect, height):
    """Which pixel centres of the downward orthographic camera land inside the rectangle
    |x| <= tx h, |z| <= ty h on the floor, and how far (relative) each is from its edge.
    The film spans x in [-half, half] across and z in [-half / a, half / a] (a = film
    aspect); the image is symmetric about both axes, so Mitsuba's left/right and
    up/down conventions do not matter here."""
    tx = np.tan(np.radians(fov / 2.0))
    ty = tx / aspect
    xs = half * np.abs(1.0 - 2.0 * (np.arange(view_w) + 0.5) / view_w)
    zs = (half * view_h / view_w) * np.abs(1.0 - 2.0 * (np.arange(view_h) + 0.5) / view_h)
    inside = (zs[:, None] <= ty * height) & (xs[None, :] <= tx * height)
    margin = np.minimum(np.abs(zs[:, None] - ty * height) / (ty * height),
                        np.abs(xs[None, :] - tx * height) / (tx * height))
    return inside, margin


def test_frustum_edges_match_the_hand_computed_mask(gl):
    from shadowcheck.catalogue import ShadowConfig
    from shadowcheck.raster.gbuffer import RasterScene
    from shadowcheck.truth import TruthScene

    w, h, half, height = 96, 72, 2.0, 3.0
    scene = _floor_scene(40.0, "x", (16, 9), film=(w, h), half=half, height=height)
    view, light = scene.views[0], scene.lights[0]
    inside, margin = _hand_mask(w, h, half, 40.0, 16 / 9, height)
    clear = margin > EDGE_MARGIN
    assert 0.2 < inside.mean() < 0.8 and clear.mean() > 0.97  # both sides of all four edges are in view
    with TruthScene(scene) as ts:
        gb = ts.gbuffer(view)
        truth = ts.light(gb, light)
    assert (gb.shape_id == 0).all()
    np.testing.assert_array_equal(truth.state[clear], np.where(inside, LIT, OUTSIDE)[clear])
    with RasterScene(gl, scene) as rs:
        sr = rs.shadow(view, light, ShadowConfig(resolution=512))
    np.testing.assert_array_equal(sr.state[clear], np.where(inside, LIT, OUTSIDE)[clear])


def test_map_frustum_is_the_projectors_rectangle():
    # a projector at the origin looking down -y, its up = -z: the map's corners are the
    # rectangle's corners, u along x and v along z (in some orientation)
    m = mitsuba_look_at([0, 0, 0], [0, -1, 0], [0, 0, -1])
    light = Light(0, "p", "projector", position=np.zeros(3), direction=np.array([0.0, -1.0, 0.0]), to_world=m,
                  frustum_tan=(0.8, 0.3))
    space = projector_light_space(light, (np.array([-5.0, -4.0, -5.0]), np.array([5.0, -1.0, 5.0])))
    corners = np.array([[sx * 0.8 * 2, -2.0, sz * 0.3 * 2] for sx in (-1, 1) for sz in (-1, 1)])
    uvd = map_coords(space.texture_matrix, corners)
    np.testing.assert_allclose(np.sort(np.abs(uvd[:, :2] - 0.5), axis=0), 0.5, atol=1e-12)
    centre = map_coords(space.texture_matrix, np.array([[0.0, -2.0, 0.0]]))[0]
    np.testing.assert_allclose(centre[:2], 0.5, atol=1e-12)
    assert np.linalg.det(space.view[:3, :3]) > 0  # a rotation, not a mirror (winding kept)
    # the truth's pyramid test: the edges' midpoints are inside, a step beyond is outside
    kind = light_kind(light)
    pts = np.array([[1.6, -2.0, 0.0], [1.61, -2.0, 0.0], [0.0, -2.0, 0.6], [0.0, -2.0, 0.61], [0.0, 2.0, 0.0]])
    to_light = -pts / np.linalg.norm(pts, axis=1, keepdims=True)
    assert kind.outside(light, to_light).tolist() == [False, True, False, True, True]


def test_views_export_and_a_missing_irradiance_texture(tmp_path):
    from shadowcheck.errors import InputError
    from shadowcheck.pipeline.views import views_export
    from shadowcheck.truth import load_scene

    scene = load_scene("scenes/projector_boxes.xml")
    light = views_export(scene, [(0, scene.views[0])])["lights"][0]
    want = [50.0, np.degrees(2 * np.arctan(np.tan(np.radians(25.0)) * 18 / 32))]  # the 32 x 18 slide
    np.testing.assert_allclose(light["fov_deg"], want, rtol=FLOAT32_REL)
    # the aspect comes from the irradiance texture: without it the projector cannot be known
    (tmp_path / "p.xml").write_text(open("scenes/projector_boxes.xml").read().replace("projector_slide.png", "gone.png"))
    with pytest.raises(InputError) as info:
        load_scene(str(tmp_path / "p.xml"))
    msg = str(info.value)
    assert "\n" not in msg and "p.xml" in msg and "gone.png" in msg and "not found" in msg


def test_bundled_projector_scene_aligns(gl):
    from shadowcheck.catalogue import ShadowConfig
    from shadowcheck.raster.gbuffer import RasterScene
    from shadowcheck.truth import TruthScene, load_scene

    scene = load_scene("scenes/projector_boxes.xml")
    view = scene.views[0].resized(160, 120)
    light = scene.lights[0]
    with TruthScene(scene) as ts:
        gb = ts.gbuffer(view)
        truth = ts.light(gb, light)
    with RasterScene(gl, scene) as rs:
        sr = rs.shadow(view, light, ShadowConfig(resolution=1024))
    assert (sr.gbuffer.shape_id == gb.shape_id).mean() >= MIN_ALIGNMENT
    both = sr.gbuffer.shape_id == gb.shape_id
    assert (truth.state == OUTSIDE).sum() > 1000 and (truth.state == LIT).sum() > 500
    assert (truth.state[both] == sr.state[both]).mean() >= MIN_ALIGNMENT
