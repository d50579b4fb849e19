"""Scenes as they come (issue 15): Mitsuba's -D / -a conventions, visibility-only loading,
instancing and curves, on the corpus in scenes/real/ (written for shadowcheck) and on small
scenes written here. Expected values are hand-computed (transforms composed in numpy,
closed-form sphere tops) or come from Mitsuba's own parser and curve intersection."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

from cli_in_process import run
from shadowcheck.errors import InputError
from shadowcheck.model.scene_params import NO_PARAMS, SceneParams, from_cli
from shadowcheck.model.tessellate import CURVE_SIDES, SPHERE_RINGS, chord_error, curve_tubes
from shadowcheck.truth.loader import load_scene, load_scene_with_report

REAL = Path(__file__).resolve().parents[2] / "scenes" / "real"
COMMON = REAL / "common"
#: design invariant 2: shape ids agree on at least 99.9 % of the pixels
ALIGNMENT = 1e-3
#: float32 vertices of a scene a few units across, compared with float64 expectations
VERTEX_TOL = 1e-5


def _world(mesh, scene):
    return mesh.vertices.astype(np.float64) + scene.origin


def _mesh(scene, name):
    return next(m for m in scene.meshes if m.name == name)


# ----------------------------------------------------------------------------- -D and -a


def test_defines_substitute_and_enter_the_content_hash():
    path = str(REAL / "params_spp_res.xml")
    small = load_scene(path, params=from_cli(["res=64", "spp=4"]))
    assert (small.views[0].width, small.views[0].height) == (64, 120)
    # the ball's centre is at y = $radius with radius $radius: its top at y = 2 $radius (default 0.6), a
    # pole of the tessellation lies on +z, so the highest ring is within the latitude step's chord
    for scene, radius in ((small, 0.6), (load_scene(path, params=from_cli(["res=64", "radius=0.3"])), 0.3)):
        top = _world(_mesh(scene, "ball"), scene)[:, 1].max()
        assert 2 * radius - radius * chord_error(2 * SPHERE_RINGS) - VERTEX_TOL <= top <= 2 * radius + VERTEX_TOL
    thin = load_scene(path, params=from_cli(["res=64", "radius=0.3"]))
    assert thin.content_hash != small.content_hash  # -D that changes geometry changes the hash
    again = load_scene(path, params=from_cli(["spp=4", "res=64"]))
    assert again.content_hash == small.content_hash  # order of the flags does not matter
    assert small.params == SceneParams((("res", "64"), ("spp", "4")), ())


def test_unused_define_is_reported_and_left_out_of_the_hash():
    path = str(REAL / "params_spp_res.xml")
    plain, _ = load_scene_with_report(path, params=from_cli(["res=64"]))
    extra, report = load_scene_with_report(path, params=from_cli(["res=64", "colour=red"]))
    assert report.unused_defines == ("colour",)
    assert extra.content_hash == plain.content_hash


def test_missing_parameter_is_one_line_naming_file_and_parameter():
    with pytest.raises(InputError) as exc:
        load_scene(str(REAL / "params_spp_res.xml"), name="scenes/real/params_spp_res.xml")
    msg = str(exc.value)
    assert "\n" not in msg
    assert msg.startswith("scenes/real/params_spp_res.xml (line ") and "$res" in msg and "-D res=VALUE" in msg


@pytest.mark.parametrize("args, fragment", [
    (["-D", "res"], "-D res: expected NAME=VALUE"),
    (["-D", "2x=3"], "'2x' is not a parameter name"),
    (["-D", "res=64", "-a", "no/such/folder"], "-a no/such/folder: no such folder"),
])
def test_bad_scene_flags_exit_2_with_one_line(tmp_path, args, fragment):
    code, out, err = run(["compare", str(REAL / "params_spp_res.xml"), *args, "--reference", str(tmp_path)])
    assert code == 2
    assert fragment in err and len(err.strip().splitlines()) == 1


def test_search_path_finds_included_files_and_the_hash_ignores_where_they_were():
    # include_ref.xml includes common/parts.xml, whose mesh meshes/tetra.obj is only under -a common
    path = str(REAL / "include_ref.xml")
    with pytest.raises(InputError) as exc:
        load_scene(path, name="include_ref.xml")
    assert "tetra.obj" in str(exc.value) and "not found" in str(exc.value) and "\n" not in str(exc.value)
    scene = load_scene(path, params=from_cli(search_path=[str(COMMON)]))
    tetra = _mesh(scene, "tetra")
    # <ref id="plastic"/> and the include resolved by Mitsuba; the obj's 4 vertices scaled by 0.8, lifted 0.01
    expected = np.array([[-1, 0, -0.8], [1, 0, -0.8], [0, 0, 1], [0, 1.5, 0]]) * 0.8 + [0, 0.01, 0]
    np.testing.assert_allclose(np.sort(_world(tetra, scene), axis=0), np.sort(expected, axis=0), atol=VERTEX_TOL)
    assert scene.params.search_path == (str(COMMON),)


# ----------------------------------------------------------------------------- visibility only


def test_missing_textures_envmap_media_and_integrator_do_not_stop_the_load():
    scene = load_scene(str(REAL / "missing_textures.xml"))
    assert [m.name for m in scene.meshes] == ["floor", "crate", "glass_ball"]
    assert [li.kind for li in scene.lights] == ["directional"]
    assert scene.ignored_emitters == ("sky",)  # the envmap, named as in the file, not its stub
    assert (scene.views[0].width, scene.views[0].height) == (160, 120)


def _scene_xml(tmp_path, body, name="scene.xml"):
    text = ('<scene version="3.0.0"><sensor type="perspective"><transform name="to_world">'
            '<lookat origin="0,0,5" target="0,0,0" up="0,1,0"/></transform><film type="hdrfilm">'
            '<integer name="width" value="32"/><integer name="height" value="24"/></film></sensor>'
            '<emitter type="point"><point name="position" value="0,2,3"/></emitter>' + body + "</scene>")
    (tmp_path / name).write_text(text)
    return str(tmp_path / name)


def test_mask_bsdf_keeps_its_opacity_and_stubs_the_rest(tmp_path):
    """What truth/scene_tree.py leaves for the cut-out extraction: the mask with its opacity
    texture (file and all), a twosided around it, the nested non-mask BSDF a stub."""
    from shadowcheck.truth import scene_tree, variant

    mi = variant.mitsuba()
    (tmp_path / "leaf.png").write_bytes(b"not read here")
    path = _scene_xml(tmp_path, '<bsdf type="twosided" id="leafy"><bsdf type="mask">'
                      '<texture type="bitmap" name="opacity"><string name="filename" value="leaf.png"/></texture>'
                      '<bsdf type="roughplastic"><texture type="bitmap" name="diffuse_reflectance">'
                      '<string name="filename" value="gone.png"/></texture></bsdf></bsdf></bsdf>'
                      '<bsdf type="diffuse" id="plain"><texture type="bitmap" name="reflectance">'
                      '<string name="filename" value="gone2.png"/></texture></bsdf>'
                      '<shape type="rectangle"><ref id="leafy"/></shape>')
    cfg = mi.parser.ParserConfig(variant.variant_name())
    state = mi.parser.parse_file(cfg, path)
    mi.parser.transform_all(cfg, state)
    edits = scene_tree.TreeEdits()
    scene_tree.keep_visibility_only(mi, state, edits)
    plugins = [(str(n.type).rsplit(".", 1)[-1], n.props.plugin_name(), n.props.get("filename", None)
                if "filename" in n.props else None) for n in state.nodes]
    assert ("BSDF", "twosided", None) in plugins and ("BSDF", "mask", None) in plugins
    assert ("Texture", "bitmap", "leaf.png") in plugins  # the opacity, untouched
    assert ("BSDF", "roughplastic", None) not in plugins and ("Texture", "bitmap", "gone.png") not in plugins
    assert sorted(edits.stubbed.values()).count("bitmap") == 2  # gone.png and gone2.png
    assert {"roughplastic", "diffuse", "hdrfilm"} <= set(edits.stubbed.values())


def test_missing_opacity_texture_is_one_line_naming_file_and_field(tmp_path):
    path = _scene_xml(tmp_path, '<shape type="rectangle"><bsdf type="mask"><texture type="bitmap" name="opacity">'
                      '<string name="filename" value="fence.png"/></texture></bsdf></shape>')
    with pytest.raises(InputError) as exc:
        load_scene(path, name="fence.xml")
    msg = str(exc.value)
    assert "\n" not in msg and msg.startswith("fence.xml (line 1")
    assert "mask opacity texture file not found: fence.png" in msg


def test_missing_mesh_still_stops_the_load(tmp_path):
    path = _scene_xml(tmp_path, '<shape type="ply"><string name="filename" value="gone.ply"/>'
                      '<bsdf type="diffuse"><texture type="bitmap" name="reflectance">'
                      '<string name="filename" value="also_gone.png"/></texture></bsdf></shape>')
    with pytest.raises(InputError) as exc:
        load_scene(path, name="s.xml")
    assert "mesh file not found: gone.ply" in str(exc.value)


# ----------------------------------------------------------------------------- instancing


def _rot_y(deg):
    a = np.radians(deg)
    m = np.eye(4)
    m[0, 0], m[0, 2], m[2, 0], m[2, 2] = np.cos(a), np.sin(a), -np.sin(a), np.cos(a)
    return m


def _translate(x=0.0, y=0.0, z=0.0):
    m = np.eye(4)
    m[:3, 3] = [x, y, z]
    return m


def _scale(x, y=None, z=None):
    return np.diag([x, x if y is None else y, x if z is None else z, 1.0])


def _apply(m, points):
    return points @ m[:3, :3].T + m[:3, 3]


def _cube_corners(m):
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
    return _apply(m, corners)


def _matches_set(found, expected):
    d = np.linalg.norm(found[:, None, :] - expected[None, :, :], axis=-1)
    return d.min(axis=1).max() <= VERTEX_TOL and d.min(axis=0).max() <= VERTEX_TOL


def test_instances_are_flattened_with_their_transforms_composed():
    scene = load_scene(str(REAL / "instances.xml"))
    assert [(m.shape_id, m.name, m.source) for m in scene.meshes] == [
        (0, "ground", "rectangle"), (1, "post_a", "instance"), (2, "row_back", "instance")]
    post_cube = _translate(y=0.5) @ _scale(0.15, 0.5, 0.15)  # the group member's own to_world
    # Mitsuba's transform lists apply in file order: rotate, then translate (the product right to left)
    post_a = _translate(1.5, 0, 1) @ _rot_y(30)
    row_back = _translate(z=-1.5) @ _rot_y(-20)
    row_left, row_right = _translate(x=-0.8), _translate(x=0.8) @ _scale(0.7)
    cube_vertices = 24  # Mitsuba's cube: 4 vertices per face
    a = _world(_mesh(scene, "post_a"), scene)
    assert _matches_set(a[:cube_vertices], _cube_corners(post_a @ post_cube))
    b = _world(_mesh(scene, "row_back"), scene)
    per_post = len(a)
    assert len(b) == 2 * per_post  # the nested group: two posts
    assert _matches_set(b[:cube_vertices], _cube_corners(row_back @ row_left @ post_cube))
    right = b[per_post:]
    assert _matches_set(right[:cube_vertices], _cube_corners(row_back @ row_right @ post_cube))
    # the right post's ball: centre (0, 1.2, 0) and radius 0.25 in the group, scaled by 0.7 and placed
    centre = _apply(row_back @ row_right, np.array([[0.0, 1.2, 0.0]]))[0]
    dist = np.linalg.norm(right[cube_vertices:] - centre, axis=1)
    np.testing.assert_allclose(dist, 0.25 * 0.7, atol=VERTEX_TOL)


def test_instance_hash_and_cycles(tmp_path):
    text = (REAL / "instances.xml").read_text()
    (tmp_path / "a.xml").write_text(text)
    (tmp_path / "b.xml").write_text(text.replace('<translate x="1.5" z="1"/>', '<translate x="1.4" z="1"/>'))
    assert load_scene(str(tmp_path / "a.xml")).content_hash != load_scene(str(tmp_path / "b.xml")).content_hash
    cyc = _scene_xml(tmp_path, '<shape type="shapegroup" id="g"><shape type="sphere"/><shape type="instance">'
                     '<ref id="g"/></shape></shape><shape type="instance"><ref id="g"/></shape>', "cycle.xml")
    with pytest.raises(InputError) as exc:
        load_scene(cyc, name="cycle.xml")
    # Mitsuba's own reference resolution refuses the cycle before anything is flattened
    assert "circular reference" in str(exc.value) and "\n" not in str(exc.value)


# ----------------------------------------------------------------------------- curves


def test_curves_load_as_tubes_from_mitsubas_control_points():
    scene = load_scene(str(REAL / "curves.xml"), params=from_cli(search_path=[str(COMMON)]))
    hair, wire = _mesh(scene, "hair"), _mesh(scene, "wire")
    assert (hair.source, wire.source) == ("bsplinecurve", "linearcurve")
    rows = [list(map(float, line.split())) for line in (COMMON / "wire.txt").read_text().splitlines() if line.strip()]
    cp = np.array(rows)
    w = _world(wire, scene)
    # a linear curve's ends are spheres: its extent is its control points' boxes grown by their radii
    np.testing.assert_allclose(w.min(axis=0), (cp[:, :3] - cp[:, 3:]).min(axis=0), atol=VERTEX_TOL)
    np.testing.assert_allclose(w.max(axis=0), (cp[:, :3] + cp[:, 3:]).max(axis=0), atol=VERTEX_TOL)


def _mitsuba_mesh(mi, v, f):
    mesh = mi.Mesh("tube", len(v), len(f))
    p = mi.traverse(mesh)
    p["vertex_positions"] = mi.Float(v.astype(np.float32).ravel())
    p["faces"] = mi.UInt32(f.astype(np.uint32).ravel())
    p.update()
    return mesh


@pytest.mark.parametrize("kind", ["bsplinecurve", "linearcurve"])
def test_tube_silhouette_agrees_with_mitsubas_own_curve(tmp_path, kind):
    """Orthographic rays down z over a wavy curve of varying radius: Mitsuba's own curve
    intersection (Embree round curves) against our tube. They differ only within the chord
    error of CURVE_SIDES (ours inside) and, for the B-spline, at its flat ends (edge-on here)."""
    from shadowcheck.truth import variant

    mi = variant.mitsuba()
    (tmp_path / "c.txt").write_text("0 0 0 0.2\n1 0.5 0 0.25\n2 -0.3 0 0.2\n3 0.4 0 0.3\n4 0 0 0.2\n")
    ref = mi.load_dict({"type": "scene", "c": {"type": kind, "filename": str(tmp_path / "c.txt")}})
    p = mi.traverse(ref.shapes()[0])
    v, f = curve_tubes(kind, np.array(p["control_points"]).reshape(-1, 4), np.array(p["segment_indices"]))
    ours = mi.load_dict({"type": "scene", "m": _mitsuba_mesh(mi, v, f)})
    x, y = np.meshgrid(np.linspace(-0.6, 4.6, 520), np.linspace(-0.9, 0.9, 180))
    o = np.stack([x.ravel(), y.ravel(), np.full(x.size, 5.0)], 1)
    ray = mi.Ray3f(mi.Point3f(*[mi.Float(o[:, k]) for k in range(3)]), mi.Vector3f(0, 0, -1))
    a, b = np.array(ref.ray_test(ray)).reshape(x.shape), np.array(ours.ray_test(ray)).reshape(x.shape)
    del ref, ours, ray
    # Mitsuba's silhouette: hit pixels with a missed 4-neighbour, and their neighbours (one pixel of sampling)
    edge = np.zeros_like(a)
    edge[1:] |= a[1:] != a[:-1]
    edge[:-1] |= a[1:] != a[:-1]
    edge[:, 1:] |= a[:, 1:] != a[:, :-1]
    edge[:, :-1] |= a[:, 1:] != a[:, :-1]
    differ = a != b
    assert a.sum() > 5000
    assert not (differ & ~edge).any()  # they differ on silhouette pixels only, nowhere inside
    # where a ray crosses the silhouette (two band pixels), ours lies inside Mitsuba's by at most the
    # chord error of CURVE_SIDES: at most that many pixels (largest radius 0.3, pixels 0.01 apart) differ
    sagitta_px = 0.3 * chord_error(CURVE_SIDES) / (x[0, 1] - x[0, 0])
    assert differ.sum() <= sagitta_px * edge.sum() / 2, (int((a & ~b).sum()), int((b & ~a).sum()), int(edge.sum()))


# ----------------------------------------------------------------------------- the corpus, end to end


@pytest.mark.parametrize("scene, args, expect", [
    ("params_spp_res.xml", ["-D", "res=96", "-D", "spp=4"], 0),
    ("params_spp_res.xml", [], "$res has no value"),
    ("missing_textures.xml", [], 0),
    ("instances.xml", [], 0),
    ("curves.xml", ["-a", str(COMMON)], 0),
    ("curves.xml", [], "curve file not found: hair.txt"),
    ("include_ref.xml", ["--search-path", str(COMMON)], 0),
    ("include_ref.xml", [], "tetra.obj\": file not found"),
])
def test_corpus_runs_compare_or_exits_2_with_one_line(tmp_path, scene, args, expect):
    out = tmp_path / "r.json"
    code, _, err = run(["compare", str(REAL / scene), *args, "--width", "96", "--height", "72", "--resolution", "512",
                        "--reference", str(tmp_path / "ref"), "--json", str(out)])
    if expect == 0:
        assert code == 0, err
        record = json.loads(out.read_text())
        assert record["alignment"]["mismatch_fraction"] <= ALIGNMENT
        defines = dict(a.split("=", 1) for a in args[1::2]) if args[:1] == ["-D"] else None
        assert record.get("scene_defines") == defines
    else:
        assert code == 2 and expect in err and len(err.strip().splitlines()) == 1
        assert not out.exists()


def test_ao_runs_on_a_scene_with_missing_textures(tmp_path):
    out = tmp_path / "ao.json"
    code, _, err = run(["ao", str(REAL / "missing_textures.xml"), "--width", "64", "--height", "48", "--samples", "8",
                        "--truth-samples", "16", "--radius", "0.5", "--reference", str(tmp_path / "ref"),
                        "--json", str(out)])
    assert code == 0, err
    assert json.loads(out.read_text())["metrics"]["evaluated_pixels"] > 0


@pytest.mark.parametrize("scene, args", [("instances.xml", []), ("curves.xml", ["-a", str(COMMON)])])
def test_alignment_on_instanced_and_curve_scenes(tmp_path, scene, args):
    """Design invariant 2 at a second film size and a light from another side."""
    out = tmp_path / "r.json"
    code, _, err = run(["compare", str(REAL / scene), *args, "--width", "160", "--height", "120", "--resolution", "1024",
                        "--reference", str(tmp_path / "ref"), "--json", str(out)])
    assert code == 0, err
    record = json.loads(out.read_text())
    assert record["alignment"]["mismatch_fraction"] <= ALIGNMENT
    assert record["metrics"]["evaluated_pixels"] > 1000


def test_record_and_reproducing_command_carry_the_flags(tmp_path):
    from shadowcheck.report.viewmodel import command_for

    out = tmp_path / "r.json"
    code, _, err = run(["compare", str(REAL / "params_spp_res.xml"), "-D", "res=64", "-a", str(COMMON),
                        "--width", "64", "--height", "48", "--resolution", "256", "--reference", str(tmp_path / "ref"),
                        "--json", str(out)])
    assert code == 0, err
    record = json.loads(out.read_text())
    assert record["scene_defines"] == {"res": "64"} and record["scene_search_path"] == [str(COMMON)]
    command = command_for(record)
    assert f"-D res=64 -a {COMMON}" in command
    # the command reruns the same scene content: same hash
    again = load_scene(str(REAL / "params_spp_res.xml"), params=from_cli(["res=64"], [str(COMMON)]))
    assert again.content_hash == record["scene_hash"]
    assert NO_PARAMS.command_args() == [] and os.path.isdir(COMMON)


SHADING_ONLY = """<scene version="3.0.0">
  <integrator type="volpath"/>
  <sensor type="perspective">
    <transform name="to_world"><lookat origin="0,0,5" target="0,0,0" up="0,1,0"/></transform>
    <sampler type="stratified"><integer name="sample_count" value="16"/></sampler>
    <film type="specfilm"><integer name="width" value="40"/><integer name="height" value="30"/><rfilter type="lanczos"/></film>
    <medium type="heterogeneous" name="medium"><volume type="gridvolume" name="sigma_t">
      <string name="filename" value="smoke.vol"/></volume><phase type="hg"><float name="g" value="0.5"/></phase></medium>
  </sensor>
  <emitter type="spot"><transform name="to_world"><lookat origin="0,3,3" target="0,0,0" up="0,1,0"/></transform>
    <texture type="bitmap" name="texture"><string name="filename" value="gobo.png"/></texture></emitter>
  <emitter type="envmap"><string name="filename" value="sky.exr"/></emitter>
  <shape type="sphere">
    <bsdf type="blendbsdf"><texture type="bitmap" name="weight"><string name="filename" value="w.png"/></texture>
      <bsdf type="diffuse"/><bsdf type="conductor"/></bsdf>
    <emitter type="area"><texture type="bitmap" name="radiance"><string name="filename" value="glow.exr"/></texture></emitter>
  </shape>
  <shape type="rectangle"><transform name="to_world"><translate z="-1"/><scale value="3"/></transform>
    <bsdf type="bumpmap"><texture type="bitmap" name="arbitrary"><string name="filename" value="b.png"/></texture>
      <bsdf type="plastic"/></bsdf></shape>
</scene>
"""


def test_shading_only_plugins_with_missing_files_are_not_loaded(tmp_path):
    """A spectral film, a grid-volume medium, a spot light's gobo, an area light's radiance
    texture, blend and bump BSDFs: none of their files exists, none changes visibility."""
    (tmp_path / "s.xml").write_text(SHADING_ONLY)
    scene = load_scene(str(tmp_path / "s.xml"))
    assert [li.kind for li in scene.lights] == ["spot", "area"]
    assert scene.ignored_emitters == ("envmap",)
    assert (scene.views[0].width, scene.views[0].height) == (40, 30)
    assert [m.source for m in scene.meshes] == ["sphere", "rectangle"]


def test_a_spectrum_file_is_read_by_mitsubas_parser_itself(tmp_path):
    """Mitsuba reads <spectrum filename=...> while parsing, before the tree can be edited:
    that file must exist (one line naming it)."""
    path = _scene_xml(tmp_path, '<shape type="sphere"/><emitter type="point"><point name="position" value="1,1,1"/>'
                      '<spectrum name="intensity" filename="lamp.spd"/></emitter>')
    with pytest.raises(InputError) as exc:
        load_scene(path, name="s.xml")
    assert "lamp.spd" in str(exc.value) and "\n" not in str(exc.value)


def test_a_dict_with_a_ready_made_mitsuba_mesh_keeps_its_place():
    """A dict scene may hold Mitsuba objects (no parse node of their own): they are shapes in
    dict order like the others."""
    from shadowcheck.truth import variant

    mi = variant.mitsuba()
    mesh = _mitsuba_mesh(mi, np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]]), np.array([[0, 1, 2]]))
    scene = load_scene({"type": "scene", "ball": {"type": "sphere"}, "tri": mesh, "cam": {"type": "perspective"}})
    assert [(m.shape_id, m.name, m.source, len(m.faces)) for m in scene.meshes][1] == (1, "tri", "mesh", 1)
    assert scene.meshes[0].source == "sphere"


def _camera_xml(tmp_path, sensor, name):
    path = Path(_scene_xml(tmp_path, '<shape type="sphere"/>', name=name))
    path.write_text(path.read_text().replace(
        '<sensor type="perspective">',
        f'<sensor type="{sensor}" id="cam"><float name="fov" value="38"/><string name="fov_axis" value="y"/>'
        '<float name="near_clip" value="0.25"/><float name="far_clip" value="40"/>'
        + ('<float name="aperture_radius" value="0.2"/><float name="focus_distance" value="3"/>'
           if sensor == "thinlens" else "")))
    return str(path)


def test_thinlens_loads_as_its_pinhole_with_one_warning(tmp_path):
    """A thinlens camera is the perspective camera of the same fov, fov_axis, clips and
    to_world (each pixel's centre ray is what is compared): the View is exactly that of the
    same scene with `perspective`, and one note says the aperture is ignored."""
    lens, lens_report = load_scene_with_report(_camera_xml(tmp_path, "thinlens", "lens.xml"), name="lens.xml")
    pin, pin_report = load_scene_with_report(_camera_xml(tmp_path, "perspective", "pin.xml"), name="pin.xml")
    a, b = lens.views[0], pin.views[0]
    assert (a.name, a.kind, a.width, a.height) == (b.name, "perspective", 32, 24)
    assert (a.near, a.far, a.fov_x_deg, a.principal_point) == (b.near, b.far, b.fov_x_deg, b.principal_point)
    np.testing.assert_array_equal(a.to_world, b.to_world)
    # fov 38 deg along y on a 32x24 film: tan(x/2) = tan(19 deg) * 32/24 (hand-computed)
    assert a.fov_x_deg == pytest.approx(2 * np.degrees(np.arctan(np.tan(np.radians(19)) * 32 / 24)), abs=1e-4)
    assert pin_report.notes == ()
    assert len(lens_report.notes) == 1
    note = lens_report.notes[0]
    assert note.startswith("lens.xml (line 1") and "thinlens" in note and "aperture" in note and "\n" not in note


def _sunsky_xml(tmp_path, props, name="sun.xml"):
    path = Path(_scene_xml(tmp_path, '<shape type="rectangle"/><emitter type="sunsky" id="sky">' + props + "</emitter>",
                           name=name))
    path.write_text(path.read_text().replace('<emitter type="point"><point name="position" value="0,2,3"/></emitter>', ""))
    return str(path)


def test_sunsky_sun_is_a_directional_light_and_its_sky_is_ignored(tmp_path):
    """An explicit sun_direction (towards the sun) (1, 2, 3) / sqrt(14): the light travels
    the other way, -(1, 2, 3) / sqrt(14) (hand-computed), named after the emitter."""
    scene, report = load_scene_with_report(_sunsky_xml(tmp_path, '<vector name="sun_direction" value="1,2,3"/>'),
                                           name="sun.xml")
    assert scene.ignored_emitters == ("sky",)
    assert [(li.kind, li.name) for li in scene.lights] == [("directional", "sky")]
    np.testing.assert_allclose(scene.lights[0].direction, -np.array([1.0, 2.0, 3.0]) / np.sqrt(14.0), atol=1e-6)
    np.testing.assert_allclose(scene.lights[0].to_world[:3, 2], scene.lights[0].direction, atol=1e-12)
    (note,) = report.notes
    assert note.startswith("sun.xml (line 1") and "0.27 deg radius" in note and "point" in note and "\n" not in note


@pytest.mark.parametrize("props, why", [
    ('<vector name="sun_direction" value="1,2,-3"/>', "below the horizon"),
    ('<vector name="sun_direction" value="1,2,3"/><float name="sun_scale" value="0"/>', "sun_scale 0"),
])
def test_sunsky_without_a_sun_is_an_ignored_environment(tmp_path, props, why):
    scene, report = load_scene_with_report(_sunsky_xml(tmp_path, props), name="sun.xml")
    assert scene.lights == () and scene.ignored_emitters == ("sky",)
    (note,) = report.notes
    assert why in note and "ignored like an environment map" in note


@pytest.mark.parametrize("plugin", ["sky", "sun"])
def test_sky_and_sun_plugins_are_refused_in_one_line(tmp_path, plugin):
    """Mitsuba 3.9.1 has only `sunsky` (no separate `sky` / `sun` plugin)."""
    path = _sunsky_xml(tmp_path, "", name="sky.xml")
    Path(path).write_text(Path(path).read_text().replace('type="sunsky"', f'type="{plugin}"'))
    with pytest.raises(InputError) as exc:
        load_scene(path, name="sky.xml")
    assert "\n" not in str(exc.value) and f"unsupported type '{plugin}'" in str(exc.value)


def test_sunsky_computed_sun_direction_is_where_mitsubas_sun_shines(tmp_path):
    """The sun Mitsuba computes from location and time, under a rotated to_world: the light's
    reverse direction is where the emitter's own radiance peaks (the sun's disc, 0.27 deg
    radius), 1 deg beside it only the sky (far dimmer)."""
    import drjit as dr
    from shadowcheck.truth import variant

    mi = variant.mitsuba()
    props = ('<float name="hour" value="11"/><transform name="to_world"><rotate y="1" angle="40"/>'
             '<rotate x="1" angle="-90"/></transform>')
    scene = load_scene(_sunsky_xml(tmp_path, props), name="sun.xml")
    towards = -scene.lights[0].direction
    aside = towards + np.cross(towards, [0.0, 1.0, 0.0]) / np.linalg.norm(np.cross(towards, [0.0, 1.0, 0.0])) * np.radians(1)
    aside /= np.linalg.norm(aside)
    emitter = mi.load_dict({"type": "sunsky", "hour": 11.0, "to_world": mi.ScalarTransform4f().rotate([1, 0, 0], -90)
                            @ mi.ScalarTransform4f().rotate([0, 1, 0], 40)})  # the XML's order: later ops on the left
    si = dr.zeros(mi.SurfaceInteraction3f, 2)
    si.wi = mi.Vector3f(-np.array([towards[0], aside[0]]), -np.array([towards[1], aside[1]]),
                        -np.array([towards[2], aside[2]]))
    sun, sky = np.asarray(emitter.eval(si)[0], np.float64)
    assert sky > 0.0 and sun > 100.0 * sky


_LOOKAT = '<transform name="to_world"><lookat origin="0,4,6" target="0,0,0" up="0,1,0"/></transform>'


def _sensors_xml(tmp_path, sensors, name):
    (tmp_path / name).write_text(f'<scene version="3.0.0">{sensors}<emitter type="point"><point name="position" '
                                 'value="0,2,3"/></emitter><shape type="sphere"/></scene>')
    return str(tmp_path / name)


def test_mixed_sensors_keep_the_image_ones_and_name_the_skipped(tmp_path):
    one = '<film type="hdrfilm"><integer name="width" value="1"/><integer name="height" value="1"/></film>'
    film = '<film type="hdrfilm"><integer name="width" value="40"/><integer name="height" value="30"/></film>'
    path = _sensors_xml(tmp_path, f'<sensor type="radiancemeter" id="probe">{one}</sensor>'
                        f'<sensor type="perspective" id="cam">{_LOOKAT}{film}</sensor>', "mixed.xml")
    scene, report = load_scene_with_report(path, name="mixed.xml")
    assert [(v.name, v.width, v.height) for v in scene.views] == [("cam", 40, 30)]
    (note,) = report.notes
    assert note == "mixed.xml: skipped sensor 0 ('probe', a radiancemeter): no film image to compare shadows on"


def test_batch_sensor_children_are_views_of_their_slice_of_the_film(tmp_path):
    """Mitsuba's batch renders each of its n children into a W/n x H slice of its film: a
    128 x 48 batch of two gives two 64 x 48 views, each the View of the same camera alone."""
    film = '<film type="hdrfilm"><integer name="width" value="{}"/><integer name="height" value="48"/></film>'
    persp = f'<sensor type="perspective" id="left"><float name="fov" value="40"/>{_LOOKAT}{{}}</sensor>'
    ortho = ('<sensor type="orthographic" id="top"><transform name="to_world"><lookat origin="0,6,0.1" target="0,0,0" '
             'up="0,1,0"/></transform>{}</sensor>')
    batch = load_scene(_sensors_xml(tmp_path, f'<sensor type="batch">{film.format(128)}{persp.format("")}'
                                    f'{ortho.format("")}</sensor>', "batch.xml"))
    alone = load_scene(_sensors_xml(tmp_path, persp.format(film.format(64)) + ortho.format(film.format(64)), "alone.xml"))
    assert [(v.name, v.kind, v.width, v.height) for v in batch.views] == [
        ("left", "perspective", 64, 48), ("top", "orthographic", 64, 48)]
    assert batch.views[0].fov_x_deg == pytest.approx(40.0)
    for a, b in zip(batch.views, alone.views):
        np.testing.assert_array_equal(a.to_world, b.to_world)
        assert (a.near, a.far, a.fov_x_deg, a.principal_point) == (b.near, b.far, b.fov_x_deg, b.principal_point)


def test_batch_of_a_meter_is_one_line(tmp_path):
    one = '<film type="hdrfilm"><integer name="width" value="1"/><integer name="height" value="1"/></film>'
    path = _sensors_xml(tmp_path, f'<sensor type="batch">{one}<sensor type="radiancemeter" id="probe">{one}</sensor>'
                        '</sensor>', "meter.xml")
    with pytest.raises(InputError) as exc:
        load_scene(path, name="meter.xml")
    assert str(exc.value) == ("meter.xml: sensor 0 ('sensor_0', batch) child 'probe': not a camera (a batch's "
                              "children must be perspective, orthographic or thinlens to compare shadows on)")
