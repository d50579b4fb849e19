"""Mitsuba XML -> Scene (shadowcheck.truth.loader).

Scenes are small XML strings written to tmp_path; expected counts, bounds,
camera and light values are computed here from the XML's own numbers.
"""

import dataclasses
import os
import shutil

import numpy as np
import pytest

from shadowcheck.model import tessellate as tess
from shadowcheck.errors import InputError
from shadowcheck.model.scene import Light, Mesh, Scene, View
from shadowcheck.truth.loader import load_scene, load_scene_with_report

F32_REL = 2.0**-23  # one float32 ulp, relative
BOUNDS_TOL = 1e-5  # absolute, scene units, for values of order 1..10 rounded to float32
ANGLE_TOL_DEG = 1e-4  # Mitsuba stores angles in float32

FILM = '<film type="hdrfilm"><integer name="width" value="{w}"/><integer name="height" value="{h}"/></film>'
SENSOR = (
    '<sensor type="perspective"><float name="fov" value="40"/>'
    '<transform name="to_world"><lookat origin="0,3,8" target="0,0,0" up="0,1,0"/></transform>'
    + FILM.format(w=64, h=48)
    + "</sensor>"
)


def write_xml(folder, body, name="scene.xml"):
    path = os.path.join(folder, name)
    with open(path, "w") as fh:
        fh.write(f'<?xml version="1.0"?>\n<scene version="3.0.0">\n{body}\n</scene>\n')
    return path


def write_ply(path, vertices, faces):
    """Binary little-endian PLY with float xyz and uchar/int face lists."""
    v = np.asarray(vertices, "<f4")
    f = np.asarray(faces, "<i4")
    header = (
        "ply\nformat binary_little_endian 1.0\n"
        f"element vertex {len(v)}\nproperty float x\nproperty float y\nproperty float z\n"
        f"element face {len(f)}\nproperty list uchar int vertex_indices\nend_header\n"
    )
    rec = np.zeros(len(f), dtype=[("n", "u1"), ("i", "<i4", (3,))])
    rec["n"], rec["i"] = 3, f
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, "wb") as fh:
        fh.write(header.encode() + v.tobytes() + rec.tobytes())


def world_bounds(mesh: Mesh, scene: Scene):
    v = mesh.vertices.astype(np.float64) + scene.origin
    return v.min(axis=0), v.max(axis=0)


def one(tmp_path, body):
    return load_scene(write_xml(str(tmp_path), body))


# ----------------------------------------------------------------------------- shapes


def test_rectangle(tmp_path):
    sc = one(tmp_path, '<shape type="rectangle" id="r"><transform name="to_world"><scale x="2" y="3"/>'
                       '<translate x="10" y="-1" z="4"/></transform></shape>')
    (m,) = sc.meshes
    assert (m.name, m.source, m.shape_id, len(m.faces)) == ("r", "rectangle", 0, 2)
    lo, hi = world_bounds(m, sc)
    np.testing.assert_allclose(lo, [8, -4, 4], atol=BOUNDS_TOL)
    np.testing.assert_allclose(hi, [12, 2, 4], atol=BOUNDS_TOL)
    np.testing.assert_allclose(sc.origin, [10, -1, 4], atol=BOUNDS_TOL)


def test_cube(tmp_path):
    sc = one(tmp_path, '<shape type="cube"><transform name="to_world"><scale value="0.5"/></transform></shape>')
    (m,) = sc.meshes
    assert len(m.faces) == 12 and m.source == "cube" and m.name == "cube_0"
    lo, hi = world_bounds(m, sc)
    np.testing.assert_allclose(lo, [-0.5] * 3, atol=BOUNDS_TOL)
    np.testing.assert_allclose(hi, [0.5] * 3, atol=BOUNDS_TOL)
    area = tess.triangle_areas(m.vertices, m.faces).sum()
    assert area == pytest.approx(6.0, rel=1e-6)


def test_sphere(tmp_path):
    c, r = np.array([1.0, 2.0, 3.0]), 2.0
    sc = one(tmp_path, f'<shape type="sphere"><point name="center" x="{c[0]}" y="{c[1]}" z="{c[2]}"/>'
                       f'<float name="radius" value="{r}"/></shape>')
    (m,) = sc.meshes
    assert m.source == "sphere"
    assert len(m.faces) == 2 * tess.SPHERE_SEGMENTS * (tess.SPHERE_RINGS - 1)
    v = m.vertices.astype(np.float64) + sc.origin
    np.testing.assert_allclose(np.linalg.norm(v - c, axis=1), r, rtol=4 * F32_REL)
    lo, hi = world_bounds(m, sc)
    np.testing.assert_allclose(lo, c - r, atol=BOUNDS_TOL)
    np.testing.assert_allclose(hi, c + r, atol=BOUNDS_TOL)
    # faces wound outward after the transform
    n = tess.face_normals(m.vertices, m.faces)
    assert (np.einsum("ij,ij->i", n, m.vertices[m.faces].mean(axis=1) - (c - sc.origin)) > 0).all()


def test_disk(tmp_path):
    sc = one(tmp_path, '<shape type="disk"><transform name="to_world"><scale value="2"/>'
                       '<rotate x="1" angle="-90"/></transform></shape>')
    (m,) = sc.meshes
    assert len(m.faces) == tess.DISK_SEGMENTS and m.source == "disk"
    lo, hi = world_bounds(m, sc)
    np.testing.assert_allclose(lo, [-2, 0, -2], atol=BOUNDS_TOL)
    np.testing.assert_allclose(hi, [2, 0, 2], atol=BOUNDS_TOL)
    n = tess.face_normals(m.vertices, m.faces)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    np.testing.assert_allclose(n, np.tile([0, 1, 0], (len(n), 1)), atol=1e-5)  # +z rotated to +y


def test_cylinder(tmp_path):
    sc = one(tmp_path, '<shape type="cylinder"><point name="p0" x="1" y="0" z="0"/><point name="p1" x="1" y="0" z="2"/>'
                       '<float name="radius" value="0.5"/></shape>')
    (m,) = sc.meshes
    assert len(m.faces) == 2 * tess.CYLINDER_SEGMENTS and m.source == "cylinder"
    lo, hi = world_bounds(m, sc)
    np.testing.assert_allclose(lo, [0.5, -0.5, 0.0], atol=BOUNDS_TOL)
    np.testing.assert_allclose(hi, [1.5, 0.5, 2.0], atol=BOUNDS_TOL)


def test_ply_and_degenerate_dropped(tmp_path):
    verts = [[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0], [2, 2, 0]]
    faces = [[0, 1, 2], [1, 3, 2], [0, 3, 4]]  # the last one is collinear: zero area
    write_ply(str(tmp_path / "meshes" / "quad.ply"), verts, faces)
    path = write_xml(str(tmp_path), '<shape type="ply" id="q"><string name="filename" value="meshes/quad.ply"/></shape>')
    sc, report = load_scene_with_report(path)
    (m,) = sc.meshes
    assert m.source == "ply" and len(m.faces) == 2
    assert report.dropped_degenerate == (1,)
    np.testing.assert_allclose(m.vertices + sc.origin, np.asarray(verts, float), atol=BOUNDS_TOL)
    assert m.vertices.dtype == np.float32 and m.faces.dtype == np.int32


def write_serialized(path, vertices, faces):
    """Mitsuba .serialized (format v4): header, then a zlib stream with flags
    (0x1000: single precision), the mesh name, counts, positions and indices."""
    import struct
    import zlib

    v, f = np.asarray(vertices, "<f4"), np.asarray(faces, "<u4")
    body = struct.pack("<I", 0x1000) + b"tri\0" + struct.pack("<QQ", len(v), len(f)) + v.tobytes() + f.tobytes()
    with open(path, "wb") as fh:
        fh.write(struct.pack("<HH", 0x041C, 4) + zlib.compress(body))


def test_serialized(tmp_path):
    verts = [[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 1]]
    write_serialized(str(tmp_path / "m.serialized"), verts, [[0, 1, 2], [1, 3, 2]])
    sc = one(tmp_path, '<shape type="serialized"><string name="filename" value="m.serialized"/></shape>')
    (m,) = sc.meshes
    assert m.source == "serialized" and len(m.faces) == 2
    np.testing.assert_allclose(m.vertices + sc.origin, np.asarray(verts, float), atol=BOUNDS_TOL)


def test_obj(tmp_path):
    (tmp_path / "tri.obj").write_text("v 0 0 0\nv 2 0 0\nv 0 2 0\nf 1 2 3\n")
    sc = one(tmp_path, '<shape type="obj"><string name="filename" value="tri.obj"/></shape>')
    assert sc.meshes[0].source == "obj" and len(sc.meshes[0].faces) == 1


def test_shape_ids_follow_file_order(tmp_path):
    kinds = ["rectangle", "sphere", "cube", "disk", "rectangle", "cylinder"]
    body = "\n".join(f'<shape type="{k}" id="s{i}"/>' for i, k in enumerate(kinds))
    sc = one(tmp_path, body)
    assert [m.source for m in sc.meshes] == kinds
    assert [m.name for m in sc.meshes] == [f"s{i}" for i in range(len(kinds))]
    assert [m.shape_id for m in sc.meshes] == list(range(len(kinds)))
    tris, ids = sc.triangles()
    assert len(tris) == len(ids) == sum(len(m.faces) for m in sc.meshes)


def test_include_and_default_params(tmp_path):
    write_ply(str(tmp_path / "meshes" / "a.ply"), [[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]])
    (tmp_path / "part.xml").write_text('<scene version="3.0.0"><shape type="sphere" id="inc"/></scene>')
    sc = one(tmp_path, '<default name="mesh" value="a"/><shape type="ply" id="p"><string name="filename" value="meshes/$mesh.ply"/></shape>'
                       '<include filename="part.xml"/>')
    assert [m.name for m in sc.meshes] == ["p", "inc"]


# ----------------------------------------------------------------------------- sensors


def _fov_x_expected(fov, axis, w, h):
    t = np.tan(np.radians(fov) / 2)
    if axis == "smaller":
        axis = "x" if w < h else "y"
    if axis == "larger":
        axis = "x" if w > h else "y"
    if axis == "x":
        tx = t
    elif axis == "y":
        tx = t * w / h
    else:  # diagonal
        tx = t * w / np.hypot(w, h)
    return np.degrees(2 * np.arctan(tx))


@pytest.mark.parametrize("axis", ["x", "y", "diagonal", "smaller", "larger"])
def test_perspective_sensor(tmp_path, axis):
    w, h = 64, 48
    body = (
        '<shape type="sphere"/>'
        f'<sensor type="perspective" id="cam"><float name="fov" value="30"/><string name="fov_axis" value="{axis}"/>'
        '<float name="near_clip" value="0.25"/><float name="far_clip" value="500"/>'
        '<float name="principal_point_offset_x" value="0.1"/><float name="principal_point_offset_y" value="-0.05"/>'
        '<transform name="to_world"><lookat origin="1,2,9" target="1,2,0" up="0,1,0"/></transform>'
        + FILM.format(w=w, h=h) + "</sensor>"
    )
    sc = one(tmp_path, body)
    (v,) = sc.views
    assert (v.name, v.kind, v.width, v.height) == ("cam", "perspective", w, h)
    assert v.near == pytest.approx(0.25, rel=F32_REL) and v.far == pytest.approx(500, rel=F32_REL)
    assert v.fov_x_deg == pytest.approx(_fov_x_expected(30, axis, w, h), abs=ANGLE_TOL_DEG)
    assert v.principal_point == pytest.approx((0.1, -0.05), abs=1e-7)
    np.testing.assert_allclose(v.eye + sc.origin, [1, 2, 9], atol=BOUNDS_TOL)
    np.testing.assert_allclose(v.forward, [0, 0, -1], atol=1e-6)
    assert v.to_world.dtype == np.float64 and v.to_world.shape == (4, 4)


def test_orthographic_sensor_keeps_scale(tmp_path):
    body = (
        '<shape type="sphere"/>'
        '<sensor type="orthographic"><transform name="to_world"><scale value="3"/>'
        '<lookat origin="0,0,5" target="0,0,0" up="0,1,0"/></transform>' + FILM.format(w=80, h=40) + "</sensor>"
    )
    (v,) = one(tmp_path, body).views
    assert v.kind == "orthographic" and (v.width, v.height) == (80, 40)
    np.testing.assert_allclose(np.linalg.norm(v.to_world[:3, :3], axis=0), [3, 3, 3], rtol=1e-6)


def test_default_film_and_no_sensor(tmp_path):
    sc = one(tmp_path, '<shape type="sphere"/><sensor type="perspective"/>')
    assert (sc.views[0].width, sc.views[0].height) == (768, 576)
    assert one(tmp_path, '<shape type="sphere"/>').views == ()


# ----------------------------------------------------------------------------- lights


def test_lights_in_file_order_and_ignored(tmp_path):
    body = (
        '<shape type="sphere"><point name="center" x="0" y="1" z="0"/></shape>'
        '<emitter type="constant" id="sky"/>'
        '<emitter type="spot" id="spot"><float name="cutoff_angle" value="25"/><float name="beam_width" value="15"/>'
        '<transform name="to_world"><lookat origin="1,6,2" target="0,0,0"/></transform></emitter>'
        '<emitter type="point"><point name="position" x="-2" y="4" z="1"/></emitter>'
        '<emitter type="directional"><vector name="direction" x="1" y="-2" z="0"/></emitter>'
    )
    sc = one(tmp_path, body)
    assert sc.ignored_emitters == ("sky",)
    assert [(li.index, li.kind) for li in sc.lights] == [(0, "spot"), (1, "point"), (2, "directional")]
    spot, point, sun = sc.lights
    assert spot.name == "spot" and point.name == "point_1"
    np.testing.assert_allclose(spot.position + sc.origin, [1, 6, 2], atol=BOUNDS_TOL)
    np.testing.assert_allclose(spot.direction, -np.array([1, 6, 2]) / np.sqrt(41), atol=1e-6)
    assert spot.cutoff_deg == pytest.approx(25, abs=ANGLE_TOL_DEG)
    assert spot.beam_width_deg == pytest.approx(15, abs=ANGLE_TOL_DEG)
    np.testing.assert_allclose(point.position + sc.origin, [-2, 4, 1], atol=BOUNDS_TOL)
    np.testing.assert_allclose(sun.direction, np.array([1, -2, 0]) / np.sqrt(5), atol=1e-6)
    assert point.direction is None and sun.position is None


def test_zero_lights_ok(tmp_path):
    sc = one(tmp_path, '<shape type="rectangle"/><emitter type="constant"/>')
    assert sc.lights == () and sc.ignored_emitters == ("constant",)


def test_area_emitter_loads(tmp_path):
    # area emitters load since issue 13 (tests/truth/test_area_loader.py); the sphere stays a shape
    sc = one(tmp_path, '<shape type="sphere"><emitter type="area"/></shape>')
    (light,) = sc.lights
    assert light.kind == "area" and light.emitter.shape_id == 0 and len(sc.meshes) == 1


# ----------------------------------------------------------------------------- errors


def _error(tmp_path, body, name="scene.xml"):
    path = write_xml(str(tmp_path), body, name)
    with pytest.raises(InputError) as info:
        load_scene(path)
    msg = str(info.value)
    assert "\n" not in msg, "one line"
    assert path in msg
    return msg


def test_malformed_xml_names_file_and_line(tmp_path):
    msg = _error(tmp_path, '<shape type="sphere">\n<float name="radius" value="1"/>\n')  # <shape> never closed
    lines = (tmp_path / "scene.xml").read_text().splitlines()
    bad = 1 + next(i for i, line in enumerate(lines) if line.startswith("</scene>"))  # where the mismatch shows
    assert "malformed XML" in msg and f"line {bad}," in msg


def test_missing_ply_names_the_file(tmp_path):
    msg = _error(tmp_path, '<shape type="ply"><string name="filename" value="meshes/missing.ply"/></shape>')
    assert "mesh file not found: meshes/missing.ply" in msg


def test_missing_scene_file(tmp_path):
    with pytest.raises(InputError, match="no such scene file"):
        load_scene(str(tmp_path / "nope.xml"))


@pytest.mark.parametrize(
    "body, what",
    [
        # (shapegroup/instance and the curves are supported since issue 15: tests/truth/test_real_scenes.py)
        ('<shape type="sphere"/><shape type="ellipsoids"/>', "ellipsoids"),
        ('<shape type="sphere"/><shape type="sdfgrid"/>', "sdfgrid"),
        ('<shape type="shapegroup" id="g"><shape type="ellipsoids"/></shape><shape type="instance"><ref id="g"/></shape>',
         "ellipsoids"),
    ],
)
def test_unsupported_shape(tmp_path, body, what):
    (tmp_path / "x.txt").write_text("0 0 0 0.1\n1 0 0 0.1\n2 0 0 0.1\n3 0 0 0.1\n")
    msg = _error(tmp_path, body)
    assert f"unsupported type '{what}'" in msg and "supported: ply, obj, serialized" in msg


def test_unsupported_sensor(tmp_path):
    msg = _error(tmp_path, '<shape type="sphere"/><sensor type="fisheye"/>')
    assert "'fisheye'" in msg and "supported: perspective, orthographic, thinlens as its pinhole, batch" in msg


ONE_PIXEL = '<film type="hdrfilm"><integer name="width" value="1"/><integer name="height" value="1"/></film>'


@pytest.mark.parametrize("body, kind", [
    (f'<shape type="sphere"/><sensor type="radiancemeter">{ONE_PIXEL}</sensor>', "radiancemeter"),
    (f'<shape type="sphere"><sensor type="irradiancemeter">{ONE_PIXEL}</sensor></shape>', "irradiancemeter"),
    (f'<shape type="sphere"/><sensor type="distant">{ONE_PIXEL}</sensor>', "distant"),
])
def test_sensors_without_a_film_image_alone_are_one_line(tmp_path, body, kind):
    msg = _error(tmp_path, body)
    assert "no sensor with a film image to compare shadows on" in msg and f"a {kind})" in msg


def test_unsupported_emitter(tmp_path):
    msg = _error(tmp_path, '<shape type="sphere"/><emitter type="directionalarea"/>')
    assert "'directionalarea'" in msg and "supported: point, spot, directional" in msg


def test_crop_window_rejected(tmp_path):
    msg = _error(tmp_path, '<shape type="sphere"/><sensor type="perspective"><film type="hdrfilm">'
                           '<integer name="crop_width" value="10"/></film></sensor>')
    assert "crop windows are not supported" in msg


@pytest.mark.parametrize("width", [0, 20000])
def test_film_size_range(tmp_path, width):
    msg = _error(tmp_path, f'<shape type="sphere"/><sensor type="perspective">{FILM.format(w=width, h=10)}</sensor>')
    assert f"width {width} out of range" in msg


def test_nan_transform_names_shape(tmp_path):
    msg = _error(tmp_path, '<shape type="rectangle"/><shape type="sphere" id="bad"><float name="radius" value="nan"/></shape>')
    assert "shape 1 ('bad')" in msg and "non-finite" in msg


def test_nan_vertex_names_shape(tmp_path):
    write_ply(str(tmp_path / "nan.ply"), [[0, 0, 0], [1, np.nan, 0], [0, 1, 0]], [[0, 1, 2]])
    msg = _error(tmp_path, '<shape type="ply" id="p"><string name="filename" value="nan.ply"/></shape>')
    # Mitsuba's PLY loader rejects it itself; the message names the file and the line.
    assert "nan.ply" in msg and "invalid vertex" in msg and "line 3" in msg


def test_no_geometry(tmp_path):
    assert "no geometry" in _error(tmp_path, SENSOR)


def test_typo_property_is_one_line_error(tmp_path):
    msg = _error(tmp_path, '<shape type="sphere"><float name="radiuss" value="1"/></shape>')
    assert "radiuss" in msg


def test_unresolved_reference(tmp_path):
    assert "nope" in _error(tmp_path, '<shape type="sphere"><ref id="nope"/></shape>')


# ----------------------------------------------------------------------------- hash, rebase, purity


def test_content_hash(tmp_path):
    a = tmp_path / "a"
    write_ply(str(a / "meshes" / "m.ply"), [[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]])
    (a / "part.xml").write_text('<scene version="3.0.0"><shape type="sphere"/></scene>')
    path = write_xml(str(a), '<shape type="ply"><string name="filename" value="meshes/m.ply"/></shape>'
                             '<include filename="part.xml"/>')
    h1, h2 = load_scene(path).content_hash, load_scene(path).content_hash
    assert h1 == h2 and len(h1) == 64
    b = tmp_path / "b"  # the same content elsewhere: same hash
    shutil.copytree(a, b)
    assert load_scene(str(b / "scene.xml")).content_hash == h1
    write_ply(str(a / "meshes" / "m.ply"), [[0, 0, 0], [1, 0, 0], [0, 2, 0]], [[0, 1, 2]])
    h3 = load_scene(path).content_hash
    assert h3 != h1, "a referenced ply changed"
    (a / "part.xml").write_text('<scene version="3.0.0"><shape type="sphere"><float name="radius" value="2"/></shape></scene>')
    h4 = load_scene(path).content_hash
    assert h4 != h3, "an included XML changed"
    with open(path, "a") as fh:
        fh.write("<!-- edited -->\n")
    assert load_scene(path).content_hash != h4, "the XML changed"


def test_dict_source_and_hash():
    d = {"type": "scene", "ball": {"type": "sphere", "radius": 0.5}, "sun": {"type": "directional"}}
    s1, s2 = load_scene(d), load_scene(dict(reversed(list(d.items()))))
    assert s1.path == "<dict>" and s1.meshes[0].name == "ball" and s1.lights[0].kind == "directional"
    assert s1.content_hash == s2.content_hash
    assert load_scene({**d, "ball": {"type": "sphere", "radius": 0.6}}).content_hash != s1.content_hash


FAR = np.array([1.0e4, -2.0e4, 3.0e4])


def _offset_scene(folder, off):
    o = np.asarray(off, float)
    body = (
        f'<shape type="rectangle"><transform name="to_world"><scale value="4"/><rotate x="1" angle="-90"/>'
        f'<translate x="{o[0]}" y="{o[1]}" z="{o[2]}"/></transform></shape>'
        f'<shape type="sphere"><point name="center" x="{o[0]}" y="{o[1] + 1.5}" z="{o[2]}"/></shape>'
        f'<sensor type="perspective"><transform name="to_world"><lookat origin="{o[0]},{o[1] + 4},{o[2] + 8}" '
        f'target="{o[0]},{o[1]},{o[2]}" up="0,1,0"/></transform></sensor>'
        f'<emitter type="point"><point name="position" x="{o[0] + 1}" y="{o[1] + 6}" z="{o[2]}"/></emitter>'
    )
    return load_scene(write_xml(folder, body))


def test_far_from_origin_rebase(tmp_path):
    near = _offset_scene(str(tmp_path), [0, 0, 0])
    far = _offset_scene(str(tmp_path), FAR)
    np.testing.assert_allclose(far.origin - near.origin, FAR, rtol=0, atol=1e-9)
    lo, hi = far.bounds()
    np.testing.assert_allclose(0.5 * (lo + hi), 0.0, atol=BOUNDS_TOL)
    for a, b in zip(near.meshes, far.meshes):
        # Float32 world coordinates at 3e4 have ulps of 2e-3; the rebased ones do not.
        np.testing.assert_allclose(a.vertices, b.vertices, atol=4e-3)
        assert np.abs(b.vertices).max() < 5.0
    np.testing.assert_allclose(far.views[0].eye, near.views[0].eye, atol=4e-3)
    np.testing.assert_allclose(far.lights[0].position, near.lights[0].position, atol=4e-3)


def test_scene_is_pure_numpy(tmp_path):
    sc = _offset_scene(str(tmp_path), [0, 0, 0])
    allowed = (np.ndarray, str, int, float, tuple, type(None))

    def check(obj):
        for f in dataclasses.fields(obj):
            value = getattr(obj, f.name)
            if isinstance(value, tuple):
                for x in value:
                    check(x) if dataclasses.is_dataclass(x) else None
                    assert isinstance(x, allowed + (Mesh, View, Light)), (f.name, type(x))
            elif dataclasses.is_dataclass(value):  # Scene.params: plain strings all the way down
                check(value)
            else:
                assert isinstance(value, allowed), (f.name, type(value))

    check(sc)
