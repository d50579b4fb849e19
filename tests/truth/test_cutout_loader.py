"""The loader's `mask` BSDFs (`truth/mask.py`): the Cutout it builds evaluates like
Mitsuba's own opacity texture (`Texture.eval_1` of the same description, at random
uvs), for bitmaps (raw and sRGB, nearest and bilinear, every wrap mode, to_uv), a
checkerboard and constants; the bundled fence's table is its PNG; bad input gives one
line naming the file and the shape."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from shadowcheck.errors import InputError
from shadowcheck.truth import load_scene

# Mitsuba evaluates in float32, the reference in float64.
FLOAT32_LOOKUP = 2e-6

SCENE = """<scene version="3.0.0">
  <sensor type="perspective"><film type="hdrfilm"><integer name="width" value="16"/><integer name="height" value="12"/></film></sensor>
  <emitter type="point"><point name="position" value="0, 3, 0"/></emitter>
  <shape type="rectangle" id="card"><transform name="to_world"><rotate x="1" angle="-90"/></transform>
    <bsdf type="mask">{opacity}<bsdf type="diffuse"/></bsdf>
  </shape>
</scene>"""


def _write_png(path, seed=0, mode="RGB", size=(7, 5)):
    rng = np.random.default_rng(seed)
    channels = {"L": 1, "RGB": 3, "RGBA": 4}[mode]
    img = (rng.random((size[1], size[0], channels)) * 255).astype(np.uint8)
    Image.fromarray(img[..., 0] if channels == 1 else img, mode).save(path)


def _mitsuba_eval(desc: dict, uv: np.ndarray) -> np.ndarray:
    from shadowcheck.truth import variant

    mi = variant.mitsuba()
    import drjit as dr

    tex = mi.load_dict(desc)
    si = dr.zeros(mi.SurfaceInteraction3f, len(uv))
    si.uv = mi.Point2f(uv[:, 0].astype(np.float32), uv[:, 1].astype(np.float32))
    return np.array(tex.eval_1(si), np.float64)


def _uvs(n=3000, seed=4):
    return np.random.default_rng(seed).uniform(-1.3, 2.2, (n, 2)).astype(np.float32).astype(np.float64)


@pytest.mark.parametrize("raw", [True, False])
@pytest.mark.parametrize("filter_type", ["nearest", "bilinear"])
@pytest.mark.parametrize("wrap", ["repeat", "mirror", "clamp"])
def test_bitmap_opacity_evaluates_like_mitsuba(tmp_path, raw, filter_type, wrap):
    from shadowcheck.truth import variant

    mi = variant.mitsuba()
    _write_png(tmp_path / "op.png", mode="RGBA")  # Mitsuba drops the alpha channel: so must the cut-out
    tex = (f'<texture type="bitmap" name="opacity"><string name="filename" value="op.png"/>'
           f'<boolean name="raw" value="{str(raw).lower()}"/><string name="filter_type" value="{filter_type}"/>'
           f'<string name="wrap_mode" value="{wrap}"/><transform name="to_uv"><scale x="1.5" y="0.75"/>'
           f'<translate x="0.1"/></transform></texture>')
    (tmp_path / "s.xml").write_text(SCENE.format(opacity=tex))
    mesh = load_scene(str(tmp_path / "s.xml")).meshes[0]
    assert mesh.cutout is not None and mesh.cutout.textured and mesh.uvs.shape == (4, 2)
    assert (mesh.cutout.filter, mesh.cutout.wrap) == (filter_type, wrap)
    uv = _uvs()
    want = _mitsuba_eval({"type": "bitmap", "filename": str(tmp_path / "op.png"), "raw": raw, "filter_type": filter_type,
                          "wrap_mode": wrap, "to_uv": mi.ScalarTransform4f().translate([0.1, 0, 0]) @
                          mi.ScalarTransform4f().scale([1.5, 0.75, 1])}, uv)
    np.testing.assert_allclose(mesh.cutout.opacity_at(uv), want, rtol=0, atol=FLOAT32_LOOKUP)


def test_checkerboard_and_constant_opacity(tmp_path):
    from shadowcheck.truth import variant

    mi = variant.mitsuba()
    tex = ('<texture type="checkerboard" name="opacity"><float name="color0" value="0.2"/><float name="color1" value="0.9"/>'
           '<transform name="to_uv"><scale x="3" y="2"/></transform></texture>')
    (tmp_path / "c.xml").write_text(SCENE.format(opacity=tex))
    cut = load_scene(str(tmp_path / "c.xml")).meshes[0].cutout
    uv = _uvs()
    want = _mitsuba_eval({"type": "checkerboard", "color0": 0.2, "color1": 0.9,
                          "to_uv": mi.ScalarTransform4f().scale([3, 2, 1])}, uv)
    frac = np.mod(np.stack([3 * uv[:, 0], 2 * uv[:, 1]], 1), 1.0)
    off_edge = np.all(np.abs(frac - 0.5) > 1e-5, axis=1) & np.all(np.minimum(frac, 1 - frac) > 1e-5, axis=1)
    np.testing.assert_allclose(cut.opacity_at(uv)[off_edge], want[off_edge], atol=FLOAT32_LOOKUP)
    # Mitsuba 3.9 gives color1 where frac(u) and frac(v) lie on one side of 1/2, color0 elsewhere
    assert cut.cut_at([[0.1, 0.1]]).tolist() == [False] and cut.cut_at([[0.2, 0.1]]).tolist() == [True]  # 0.2 < 0.5 <= 0.9
    for body, value in (('<float name="opacity" value="0.3"/>', 0.3), ('<rgb name="opacity" value="0.2, 0.5, 0.9"/>', 1.6 / 3),
                        ("", 0.5)):
        (tmp_path / "k.xml").write_text(SCENE.format(opacity=body))
        mesh = load_scene(str(tmp_path / "k.xml")).meshes[0]
        assert not mesh.cutout.textured and mesh.cutout.opacity == pytest.approx(value, rel=1e-6) and mesh.uvs is None


def test_bundled_fence_table_is_its_png():
    scene = load_scene("scenes/fence.xml")
    fence = [m for m in scene.meshes if m.name == "fence"][0]
    png = np.asarray(Image.open("scenes/textures/fence_opacity.png"), np.float32) / 255.0
    np.testing.assert_array_equal(fence.cutout.opacity, png)  # raw: no sRGB curve; row 0 = the file's top row
    np.testing.assert_array_equal(fence.cutout.to_uv, np.diag([4.0, 2.0, 1.0]))
    assert fence.cutout.filter == "nearest" and all(m.cutout is None for m in scene.meshes if m.name != "fence")


def _one_line(tmp_path, opacity, *, shape=None, files=()):
    xml = SCENE.format(opacity=opacity)
    if shape:
        xml = xml.replace('<shape type="rectangle" id="card"><transform name="to_world"><rotate x="1" angle="-90"/></transform>',
                          shape)
    (tmp_path / "bad.xml").write_text(xml)
    with pytest.raises(InputError) as info:
        load_scene(str(tmp_path / "bad.xml"))
    msg = str(info.value)
    assert "\n" not in msg and "bad.xml" in msg
    return msg


def test_bad_masks_give_one_line(tmp_path):
    tex = '<texture type="bitmap" name="opacity"><string name="filename" value="{}"/></texture>'
    msg = _one_line(tmp_path, tex.format("nope.png"))
    assert "nope.png" in msg and "not found" in msg
    _write_png(tmp_path / "op.png")
    msg = _one_line(tmp_path, tex.format("op.png"), shape='<shape type="sphere" id="ball">')
    assert "shape 0 ('ball')" in msg and "texture coordinates" in msg
    msg = _one_line(tmp_path, '<texture type="mesh_attribute" name="opacity"><string name="name" value="vertex_color"/></texture>')
    assert "mesh_attribute" in msg
    group = ('<shape type="shapegroup" id="grp"><shape type="rectangle" id="leaf"><bsdf type="mask">'
             '<float name="opacity" value="0.2"/><bsdf type="diffuse"/></bsdf></shape></shape>'
             '<shape type="instance" id="copy"><ref id="grp"/></shape>'
             '<shape type="sphere" id="ball"><transform name="to_world"><rotate x="1" angle="-90"/></transform>')
    msg = _one_line(tmp_path, "", shape=group)
    assert "shape 0 ('copy')" in msg and "instanced shapegroup" in msg
