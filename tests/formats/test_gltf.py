"""glTF 2.0 scenes (shadowcheck/formats/gltf.py through the loader): cameras against
hand-computed matrices and rays, the node hierarchy, sparse and quantized accessors, the
same truth as the equivalent Mitsuba XML scene, alignment through `compare`, and bad
input as one line naming the file and the field (exit 2)."""

from __future__ import annotations

import json
import math
import shutil

import numpy as np
import pytest

import gltf_scenes
from cli_in_process import run
from shadowcheck.errors import InputError
from shadowcheck.formats.gltf import DEFAULT_FILM_WIDTH, INFINITE_FAR_MARGIN, read_gltf
from shadowcheck.model import camera
from shadowcheck.truth.loader import load_scene, load_scene_with_report

SMALL = ["--width", "64", "--height", "48"]


def write_json(tmp_path, doc, name="scene.gltf"):
    path = tmp_path / name
    path.write_text(json.dumps(doc))
    return path


@pytest.fixture(scope="module")
def bundled(tmp_path_factory):
    """The bundled scene written afresh (.gltf + .bin, .glb, data URI) and its XML twin."""
    d = tmp_path_factory.mktemp("gltf")
    gltf_scenes.write(d / "boxes.gltf")
    gltf_scenes.write(d / "boxes.glb")
    gltf_scenes.write(d / "inline.gltf", buffer="data")
    (d / "boxes.xml").write_text(gltf_scenes.equivalent_xml())
    return d


def test_bundled_scenes_are_what_the_script_writes(bundled):
    """scenes/gltf_spot_boxes.* are the outputs of scripts/make_gltf_scenes.py, byte for byte."""
    from pathlib import Path

    scenes = Path(__file__).resolve().parents[2] / "scenes"
    gltf_scenes.write_fence(bundled / "fence.glb")
    assert (scenes / "gltf_mask_fence.glb").read_bytes() == (bundled / "fence.glb").read_bytes()
    for name in ("gltf_spot_boxes.bin", "gltf_spot_boxes.glb"):
        ours = bundled / name.replace("gltf_spot_boxes", "boxes")
        assert (scenes / name).read_bytes() == ours.read_bytes(), name
    assert json.loads((scenes / "gltf_spot_boxes.gltf").read_text())["buffers"][0]["uri"] == "gltf_spot_boxes.bin"


def test_identity_camera_rays_by_hand(tmp_path):
    """A camera node at (0.1, 2, 6) without rotation looks down world -z with +y up and +x to
    the right of the image (glTF). Pixel (row 0, column 0) of a 4 x 3 film is the top-left
    one, at film fraction (1/8, 1/6): its ray goes (-0.75 tx, +2/3 ty, -1) in world axes,
    tx = tan(yfov / 2) * aspect, ty = tan(yfov / 2)."""
    scene = load_scene(write_json(tmp_path, gltf_scenes.minimal()))
    view = scene.views[0]
    expect = np.array([[-1.0, 0, 0, 0.1], [0, 1, 0, 2], [0, 0, -1, 6], [0, 0, 0, 1]])
    expect[:3, 3] -= scene.origin
    np.testing.assert_allclose(view.to_world, expect, atol=1e-12)
    assert (view.width, view.height) == (DEFAULT_FILM_WIDTH, round(DEFAULT_FILM_WIDTH * 3 / 4))
    ty = math.tan(0.4)
    tx = ty * 4 / 3
    assert view.fov_x_deg == pytest.approx(2 * math.degrees(math.atan(tx)), abs=1e-12)
    origins, dirs, tmin, _ = camera.primary_rays(view.resized(4, 3))
    d = np.array([-0.75 * tx, 2 / 3 * ty, -1.0])
    np.testing.assert_allclose(dirs[0, 0], d / np.linalg.norm(d), atol=1e-12)
    np.testing.assert_allclose(dirs[2, 3], np.array([0.75 * tx, -2 / 3 * ty, -1.0])
                               / np.linalg.norm([0.75 * tx, 2 / 3 * ty, 1.0]), atol=1e-12)
    np.testing.assert_allclose(origins[0, 0] + scene.origin, [0.1, 2, 6], atol=1e-12)
    # znear clips along the view axis: the corner ray starts where its z has travelled 0.1
    assert tmin[0, 0] == pytest.approx(0.1 * np.linalg.norm(d), rel=1e-12)
    # zfar absent: the far plane just beyond the farthest corner of the bounds, (-2, 0, -2) from (0.1, 2, 6)
    assert view.far == pytest.approx(INFINITE_FAR_MARGIN * math.sqrt(2.1**2 + 2**2 + 8**2), rel=1e-9)
    _, report = load_scene_with_report(write_json(tmp_path, gltf_scenes.minimal()))
    assert report.notes == (f"{tmp_path / 'scene.gltf'}: sensor 0 ('cam') has no zfar (an infinite projection): "
                            f"far plane at {view.far:.6g}, 1.5 x the distance to the farthest corner of the "
                            "scene's bounds",)


def test_look_at_camera_is_opengl_look_at(bundled):
    """A glTF camera's frame is OpenGL's (-z forward, +y up): the GL view matrix the raster
    uses must be gluLookAt of the eye and target the scene was written from."""
    scene = load_scene(bundled / "boxes.gltf")
    view = scene.views[0]
    o = scene.origin
    expect = camera.look_at(np.subtract(gltf_scenes.EYE, o), np.subtract(gltf_scenes.TARGET, o), (0, 1, 0))
    np.testing.assert_allclose(camera.gl_view_matrix(view), expect, atol=1e-9)
    np.testing.assert_allclose(view.to_world, camera.mitsuba_look_at(np.subtract(gltf_scenes.EYE, o),
                                                                     np.subtract(gltf_scenes.TARGET, o), (0, 1, 0)),
                               atol=1e-9)
    assert (view.near, view.far) == (gltf_scenes.ZNEAR, gltf_scenes.ZFAR)
    # yfov 40 degrees at 4:3: the horizontal field of view by hand
    assert view.fov_x_deg == pytest.approx(2 * math.degrees(math.atan(math.tan(math.radians(20)) * 4 / 3)))


def test_orthographic_film_spans_xmag_ymag(bundled):
    """xmag/ymag are the film's half extents: the centre of pixel (0, 0) of a 4 x 3 film sits
    at -xmag + xmag/4 along the camera's right and ymag - ymag/3 along its up."""
    scene = load_scene(bundled / "boxes.gltf")
    view = scene.views[1]
    assert view.kind == "orthographic" and view.aspect == pytest.approx(gltf_scenes.ORTHO_XMAG / gltf_scenes.ORTHO_YMAG)
    r = gltf_scenes.look_rotation(gltf_scenes.ORTHO_EYE, (0, 0, 0))
    right, up, forward = r[:, 0], r[:, 1], -r[:, 2]
    x, y = gltf_scenes.ORTHO_XMAG, gltf_scenes.ORTHO_YMAG
    origins, dirs, _, _ = camera.primary_rays(view.resized(4, 3))
    expect = np.asarray(gltf_scenes.ORTHO_EYE) + right * (-x + x / 4) + up * (y - y / 3)
    np.testing.assert_allclose(origins[0, 0] + scene.origin, expect, atol=1e-9)
    np.testing.assert_allclose(dirs[0, 0], forward, atol=1e-12)


def test_hierarchy_lights_and_formats(bundled):
    """Shapes in depth-first node order with their node transforms (TRS, a child's matrix under
    a parent, two primitives); spot cone angles; .gltf + .bin, .glb and a data URI agree."""
    scene, report = load_scene_with_report(bundled / "boxes.gltf")
    assert [m.name for m in scene.meshes] == ["ground", "box_a", "box_b", "pair#0", "pair#1"]
    world = [m.vertices.astype(np.float64) + scene.origin for m in scene.meshes]
    # box_b: parent translation (1, 0, 0.5) + child matrix (scale (0.4, 0.75, 0.4), offset (0, 0.75, 0))
    np.testing.assert_allclose(world[2].min(axis=0), [0.6, 0.0, 0.1], atol=1e-6)
    np.testing.assert_allclose(world[2].max(axis=0), [1.4, 1.5, 0.9], atol=1e-6)
    # box_a: corner (1, 1, 1) * 0.5, rotated 30 degrees about +y, then translated
    a = math.radians(30)
    corner = np.array([0.5 * (math.cos(a) + math.sin(a)), 0.5, 0.5 * (math.cos(a) - math.sin(a))]) + [-1, 0.5, -0.5]
    assert np.min(np.linalg.norm(world[1] - corner, axis=1)) < 1e-6
    assert len(scene.meshes[4].faces) == 12 and len(scene.meshes[4].vertices) == 36  # no indices
    np.testing.assert_allclose(world[4].mean(axis=0), [0.5, 0.3, -2.0], atol=1e-6)
    spot, sun, lamp = scene.lights
    assert (spot.kind, spot.cutoff_deg, spot.beam_width_deg) == ("spot", pytest.approx(30), pytest.approx(20))
    axis = np.subtract(gltf_scenes.SPOT_TARGET, gltf_scenes.SPOT_POS)
    np.testing.assert_allclose(spot.direction, axis / np.linalg.norm(axis), atol=1e-12)
    np.testing.assert_allclose(spot.position + scene.origin, gltf_scenes.SPOT_POS, atol=1e-12)
    d = np.asarray(gltf_scenes.SUN_DIRECTION) / np.linalg.norm(gltf_scenes.SUN_DIRECTION)
    np.testing.assert_allclose(sun.direction, d, atol=1e-12)
    np.testing.assert_allclose(lamp.position + scene.origin, gltf_scenes.LAMP_POS, atol=1e-12)
    assert [li.name for li in scene.lights] == ["spot", "sun", "lamp"]
    assert report.files[1].endswith("boxes.bin")
    for other in ("boxes.glb", "inline.gltf"):
        s2 = load_scene(bundled / other)
        for m1, m2 in zip(scene.meshes, s2.meshes):
            np.testing.assert_array_equal(m1.vertices, m2.vertices)
            np.testing.assert_array_equal(m1.faces, m2.faces)


def test_content_hash_covers_the_buffer(bundled, tmp_path):
    for name in ("boxes.gltf", "boxes.bin"):
        shutil.copy(bundled / name, tmp_path / name)
    before = load_scene(tmp_path / "boxes.gltf").content_hash
    assert load_scene(bundled / "boxes.gltf").content_hash == before  # the folder does not matter
    data = bytearray((tmp_path / "boxes.bin").read_bytes())
    data[-1] ^= 0x01  # one bit of one vertex
    (tmp_path / "boxes.bin").write_bytes(bytes(data))
    assert load_scene(tmp_path / "boxes.gltf").content_hash != before


def test_sparse_and_quantized_accessors(tmp_path):
    """KHR_mesh_quantization: normalized SHORT positions are c / 32767; a sparse accessor
    replaces the listed vertices."""
    doc = gltf_scenes.minimal()
    q = np.array([[-32767, 0, -32767], [32767, 0, -32767], [32767, 0, 32767], [-32767, 0, 32767],
                  [-8192, 16384, 0], [8192, 16384, 0], [0, 16384, 13107]], np.int16)
    sparse_idx = np.array([6], np.uint8)
    sparse_val = np.array([[0, 32767, 0]], np.int16)
    raw = q.tobytes() + b"\0\0" + sparse_idx.tobytes() + b"\0\0\0" + sparse_val.tobytes()
    import base64

    doc["buffers"].append({"byteLength": len(raw), "uri": "data:application/octet-stream;base64,"
                           + base64.b64encode(raw).decode()})
    doc["bufferViews"] += [{"buffer": 1, "byteOffset": 0, "byteLength": 42, "byteStride": 8},
                           {"buffer": 1, "byteOffset": 44, "byteLength": 1},
                           {"buffer": 1, "byteOffset": 48, "byteLength": 6}]
    doc["accessors"][1] = {"bufferView": 2, "componentType": 5122, "type": "VEC3", "count": 7, "normalized": True,
                           "sparse": {"count": 1, "indices": {"bufferView": 3, "componentType": 5121},
                                      "values": {"bufferView": 4}}}
    # stride 8 over 6-byte elements: the vertices sit 8 bytes apart
    packed = np.zeros((7, 4), np.int16)
    packed[:, :3] = q
    raw = packed.tobytes() + sparse_idx.tobytes() + b"\0\0\0" + sparse_val.tobytes()
    doc["buffers"][1] = {"byteLength": len(raw), "uri": "data:application/octet-stream;base64,"
                         + base64.b64encode(raw).decode()}
    doc["bufferViews"][2:] = [{"buffer": 1, "byteOffset": 0, "byteLength": 56, "byteStride": 8},
                              {"buffer": 1, "byteOffset": 56, "byteLength": 1},
                              {"buffer": 1, "byteOffset": 60, "byteLength": 6}]
    path = write_json(tmp_path, doc)
    with pytest.raises(InputError, match=r"accessors\[1\]\.componentType SHORT"):
        read_gltf(str(path), "scene.gltf")  # without the extension, POSITION must be FLOAT
    doc["extensionsUsed"].append("KHR_mesh_quantization")
    doc["extensionsRequired"] = ["KHR_mesh_quantization"]
    path = write_json(tmp_path, doc)
    v = read_gltf(str(path), "scene.gltf").shapes[0][2]
    expect = q.astype(np.float64) / 32767.0
    expect[6] = [0, 1, 0]
    np.testing.assert_allclose(v, expect, atol=1e-15)


@pytest.mark.slow
def test_same_truth_as_the_equivalent_xml_scene(bundled, tmp_path):
    """The glTF scene and the Mitsuba XML scene written from the same numbers give the same
    truth on both sensors for all three lights: shape ids, states, positions."""
    ref = tmp_path / "ref"
    for sensor in ("0", "1"):
        files = {}
        for name in ("boxes.gltf", "boxes.xml"):
            out = tmp_path / f"{name}.{sensor}.npz"
            code, _, err = run(["truth", str(bundled / name), "--sensor", sensor, *SMALL, "--reference", str(ref),
                                "--out", str(out)])
            assert code == 0, err
            files[name] = np.load(out)
        g, x = files["boxes.gltf"], files["boxes.xml"]
        covered = (x["shape_id"] >= 0).mean()
        assert covered > 0.5
        np.testing.assert_array_equal(g["shape_id"], x["shape_id"])
        for j in range(3):
            same = (g[f"state_{j}"] == x[f"state_{j}"]).mean()
            assert same >= 0.999, (sensor, j, same)
            assert len(np.unique(x[f"state_{j}"])) >= 3  # background and lit and shadowed at least
        hit = x["shape_id"] >= 0
        np.testing.assert_allclose(g["position"][hit], x["position"][hit], atol=2e-5)


@pytest.mark.slow
@pytest.mark.parametrize("light", ["0", "1", "2"])
def test_alignment_on_the_gltf_scene(bundled, tmp_path, light):
    out = tmp_path / "r.json"
    code, _, err = run(["compare", str(bundled / "boxes.glb"), *SMALL, "--light", light, "--resolution", "256",
                        "--reference", str(tmp_path / "ref"), "--json", str(out)])
    assert code == 0, err
    record = json.loads(out.read_text())
    assert 1.0 - record["alignment"]["mismatch_fraction"] >= 0.999
    assert record["metrics"]["evaluated_pixels"] > 500


def _mutations():
    def set_(path, value):
        def f(doc):
            target = doc
            for key in path[:-1]:
                target = target[key]
            target[path[-1]] = value
        return f

    return {
        "missing buffer file": (set_(["buffers", 0, "uri"], "gone.bin"), "buffers[0].uri: buffer file not found: gone.bin"),
        "count past the view": (set_(["accessors", 1, "count"], 100), "accessors[1]: count 100 runs past bufferViews[1]"),
        "wrong type": (set_(["accessors", 1, "type"], "VEC2"), "accessors[1].type 'VEC2'"),
        "wrong component": (set_(["accessors", 0, "componentType"], 5126), "accessors[0].componentType FLOAT"),
        "accessor out of range": (set_(["meshes", 0, "primitives", 0, "attributes", "POSITION"], 9),
                                  "POSITION 9 out of range (the file has 2 accessors)"),
        "negative count": (set_(["accessors", 0, "count"], -3), "accessors[0].count -3"),
        "mode": (set_(["meshes", 0, "primitives", 0, "mode"], 5), "mode 5 (TRIANGLE_STRIP)"),
        "draco": (set_(["extensionsRequired"], ["KHR_draco_mesh_compression"]), "KHR_draco_mesh_compression"),
        "meshopt": (set_(["extensionsRequired"], ["EXT_meshopt_compression"]), "EXT_meshopt_compression"),
        "empty scene": (set_(["scenes", 0, "nodes"], [1, 2]), "no geometry"),
        "node cycle": (set_(["nodes", 0, "children"], [0]), "nodes[0] appears twice"),
        "bad rotation": (set_(["nodes", 0, "rotation"], [0, 0, 0, "x"]), "nodes[0].rotation"),
        "yfov": (set_(["cameras", 0, "perspective", "yfov"], 4.0), "cameras[0].perspective.yfov"),
        "light index": (set_(["nodes", 2, "extensions", "KHR_lights_punctual", "light"], 3), "light 3 out of range"),
        "view past buffer": (set_(["bufferViews", 1, "byteLength"], 10**6), "bufferViews[1]: bytes"),
        "version 1": (set_(["asset", "version"], "1.0"), "asset.version '1.0'"),
        "object for a number": (set_(["accessors", 1, "count"], {"a": 1}), "accessors[1].count"),
        "mirrored camera": (set_(["nodes", 1, "scale"], [-1, 1, 1]), "nodes[1]: a camera node needs a rotation"),
        "skin": (set_(["nodes", 0, "skin"], 0), "nodes[0].skin: skinned meshes are not supported"),
        "morph targets": (lambda d: (d["meshes"][0]["primitives"][0].update(targets=[{"POSITION": 1}]),
                                     d["meshes"][0].update(weights=[0.5])),
                          "meshes[0].primitives[0].targets: morph targets with non-zero weights are not supported"),
        "gpu instancing": (set_(["extensionsRequired"], ["EXT_mesh_gpu_instancing"]), "EXT_mesh_gpu_instancing"),
        "nan translation": (set_(["nodes", 0, "translation"], [0, float("nan"), 0]),
                            "nodes[0].translation is not 3 finite numbers"),
        "far camera": (set_(["nodes", 1, "translation"], [1e10, 0, 0]),  # the loader's MAX_COORDINATE, as for XML
                       "sensor 0 ('cam'): eye 1e+10 units from the scene's centre"),
    }


@pytest.mark.parametrize("case", sorted(_mutations()))
def test_bad_gltf_is_one_line_naming_the_field(tmp_path, case):
    mutate, fragment = _mutations()[case]
    doc = gltf_scenes.minimal()
    mutate(doc)
    path = write_json(tmp_path, doc, "bad.gltf")
    code, _, err = run(["compare", str(path), "--width", "16", "--height", "12", "--json", str(tmp_path / "r.json")])
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("shadowcheck: error: "), err
    assert "bad.gltf" in lines[0] and fragment in lines[0], lines[0]
    assert not (tmp_path / "r.json").exists()


def test_nan_and_index_past_the_vertex_count(tmp_path):
    pos = [[-2, 0, -2], [2, 0, -2], [2, 0, 2], [-2, 0, 2], [-0.5, 1, 0], [0.5, float("nan"), 0], [0, 1, 0.8]]
    for doc, fragment in ((gltf_scenes.minimal(positions=pos), "POSITION): vertex 5 is not finite"),
                          (gltf_scenes.minimal(indices=[0, 2, 1, 0, 3, 2, 4, 5, 7]),
                           "indices): index 7 at 8 is past the vertex count 7")):
        with pytest.raises(InputError, match=r"^bad\.gltf: .*" + fragment.replace("(", r"\(").replace(")", r"\)")):
            read_gltf(str(write_json(tmp_path, doc, "bad.gltf")), "bad.gltf")


def test_bad_glb_containers(tmp_path):
    doc = gltf_scenes.minimal()
    good = gltf_scenes.glb_bytes(doc)
    assert len(read_gltf(str(_write(tmp_path, "ok.glb", good)), "ok.glb").shapes) == 1
    cases = {
        b"not a glb at all, no": "it does not begin with 'glTF'",
        good[:-5]: "GLB header length",
        good[:12] + b"\xff\xff\x00\x00JSON" + good[20:]: "runs past the end of the file",
    }
    for data, fragment in cases.items():
        with pytest.raises(InputError, match="bad.glb: .*" + fragment):
            read_gltf(str(_write(tmp_path, "bad.glb", data)), "bad.glb")
    doc["buffers"][0].pop("uri")  # a BIN-chunk buffer without a BIN chunk
    with pytest.raises(InputError, match=r"buffers\[0\] has no uri"):
        read_gltf(str(_write(tmp_path, "bad.glb", gltf_scenes.glb_bytes(doc))), "bad.glb")


def _write(tmp_path, name, data: bytes):
    path = tmp_path / name
    path.write_bytes(data)
    return path


def _crossing(origins, direction, z=0.0):
    """Where rays origins + t direction (t > 0) cross the plane z: (points, t)."""
    t = (z - origins[:, 2]) / direction[..., 2]
    return origins + t[:, None] * direction, t


def _rect(points, x, y, margin):
    return ((points[:, 0] > x[0] + margin) & (points[:, 0] < x[1] - margin)
            & (points[:, 1] > y[0] + margin) & (points[:, 1] < y[1] - margin))


def _near_edge(points, margin):
    u = (points[:, 0] - gltf_scenes.FENCE_X[0]) / (gltf_scenes.FENCE_X[1] - gltf_scenes.FENCE_X[0])
    f = u * gltf_scenes.FENCE_COLUMNS
    near_bar = np.abs(f - np.round(f)) < margin * gltf_scenes.FENCE_COLUMNS / 4.0
    near_rect = np.zeros(len(points), bool)
    for x, y in ((gltf_scenes.FENCE_X, gltf_scenes.FENCE_Y), (gltf_scenes.FENCE_X, gltf_scenes.SOLID_QUAD_Y)):
        inner, outer = _rect(points, x, y, margin), _rect(points, x, y, -margin)
        near_rect |= outer & ~inner
    return near_bar | near_rect


def _blocked(points):
    """The closed form: a crossing of the fence plane is opaque on a bar or the solid quad."""
    on_fence = _rect(points, gltf_scenes.FENCE_X, gltf_scenes.FENCE_Y, 0.0) & gltf_scenes.fence_opaque(points[:, 0])
    return on_fence | _rect(points, gltf_scenes.FENCE_X, gltf_scenes.SOLID_QUAD_Y, 0.0)


@pytest.mark.slow
def test_alpha_mask_truth_is_the_closed_form(tmp_path):
    """alphaMode MASK through the truth: the camera sees the ground through the clear columns
    and the clear quad (alpha 0.3 < 0.5), the bars and the solid quad (alpha 0.8) where they
    are, and the sun's shadow on the ground is exactly the bars' (a ray to the sun crosses the
    fence plane on an opaque column or the solid quad). Pixels within 1e-3 of a column or
    quad edge are left out (the closed form is exact, the pixel is not)."""
    scene_path = tmp_path / "fence.glb"
    gltf_scenes.write_fence(scene_path)
    out = tmp_path / "t.npz"
    code, _, err = run(["truth", str(scene_path), "--width", "96", "--height", "72", "--reference",
                        str(tmp_path / "ref"), "--out", str(out)])
    assert code == 0, err
    with np.load(out) as d:
        sid, pos, state = d["shape_id"].ravel(), d["position"].reshape(-1, 3), d["state_0"].ravel()
    eye = np.asarray(gltf_scenes.FENCE_EYE)
    assert not (sid == 2).any()  # the clear quad is a hole everywhere
    fence = sid == 1
    assert fence.sum() > 200 and (sid == 3).sum() > 20
    edge = _near_edge(pos, 1e-3)
    assert gltf_scenes.fence_opaque(pos[fence & ~edge, 0]).all()  # only the bars are seen
    ground = (sid == 0) & (pos[:, 2] < 0)  # ground behind the fence, seen through it or not
    cross, _ = _crossing(np.broadcast_to(eye, pos[ground].shape), pos[ground] - eye)
    ok = ~_near_edge(cross, 1e-3)
    assert ok.sum() > 300
    assert not _blocked(cross[ok]).any()  # every ground pixel behind it is seen through a hole
    sun = np.asarray(gltf_scenes.FENCE_SUN) / np.linalg.norm(gltf_scenes.FENCE_SUN)
    recv = (sid == 0) & (pos[:, 2] > 0) & np.isin(state, (3, 4))
    cross, t = _crossing(pos[recv], np.broadcast_to(-sun, pos[recv].shape))
    keep = ~_near_edge(cross, 1e-3) & (t > 0)
    expect = np.where(_blocked(cross[keep]), 4, 3)
    assert (expect == 4).sum() > 100 and (expect == 3).sum() > 100  # both bars' shadows and light between
    np.testing.assert_array_equal(state[recv][keep], expect)


def test_bad_masks_are_one_line(tmp_path):
    gltf, data = gltf_scenes.mask_fence()
    doc = json.loads(gltf.to_json())
    import base64

    doc["buffers"] = [{"byteLength": len(data), "uri": "data:application/octet-stream;base64,"
                       + base64.b64encode(data).decode()}]
    cases = {
        "missing texcoord": (lambda d: d["meshes"][1]["primitives"][0]["attributes"].pop("TEXCOORD_0"),
                             "meshes[1].primitives[0].attributes.TEXCOORD_0 missing"),
        "wrap differs": (lambda d: d["samplers"][0].update(wrapT=10497), "samplers[0]: wrapS 33071 and wrapT 10497 differ"),
        "image file": (lambda d: d["images"][0].update(uri="gone.png", bufferView=None),
                       "images[0].uri: alpha-mask image gone.png cannot be read (not found)"),
        "cutoff": (lambda d: d["materials"][0].update(alphaCutoff=-1), "materials[0].alphaCutoff -1"),
        "not an image": (lambda d: d["images"][0].update(bufferView=0), "images[0]: not a readable PNG or JPEG"),
    }
    for name, (mutate, fragment) in cases.items():
        case = json.loads(json.dumps(doc))
        mutate(case)
        path = write_json(tmp_path, case, "fence.gltf")
        with pytest.raises(InputError) as info:
            load_scene(path)
        assert str(info.value).startswith(f"{path}: ") and fragment in str(info.value), (name, str(info.value))


@pytest.mark.slow
def test_alignment_on_the_alpha_mask_scene(tmp_path):
    """The raster's depth and G-buffer passes discard the same holes the truth passes through."""
    from pathlib import Path

    scene = Path(__file__).resolve().parents[2] / "scenes" / "gltf_mask_fence.glb"
    out = tmp_path / "r.json"
    code, _, err = run(["compare", str(scene), "--width", "96", "--height", "72", "--reference",
                        str(tmp_path / "ref"), "--json", str(out)])
    assert code == 0, err
    record = json.loads(out.read_text())
    assert 1.0 - record["alignment"]["mismatch_fraction"] >= 0.999
    assert record["metrics"]["evaluated_pixels"] > 1000


def test_bundled_gltf_scenes_are_bundled_scenes():
    """`reference build` (no inputs) builds them and `reference prune` keeps their entries."""
    from shadowcheck.sweep.store_maintenance import bundled_scenes

    names = {p.name for p in bundled_scenes()}
    assert {"gltf_spot_boxes.gltf", "gltf_spot_boxes.glb", "gltf_mask_fence.glb"} <= names
    assert "spot_box_sphere.xml" in names


def test_camera_scale_is_dropped(tmp_path):
    """A uniformly or non-uniformly scaled camera node has the same frame as an unscaled one."""
    doc = gltf_scenes.minimal()
    plain = load_scene(write_json(tmp_path, doc, "a.gltf")).views[0]
    doc["nodes"][1].update(scale=[2.0, 0.5, 3.0], rotation=[0.0, math.sin(0.2), 0.0, math.cos(0.2)])
    scaled = load_scene(write_json(tmp_path, doc, "b.gltf")).views[0]
    r = scaled.to_world[:3, :3]
    np.testing.assert_allclose(r.T @ r, np.eye(3), atol=1e-12)
    # turned 0.4 rad about +y: the view direction -z turns to (-sin 0.4, 0, -cos 0.4)
    np.testing.assert_allclose(scaled.forward, [-math.sin(0.4), 0.0, -math.cos(0.4)], atol=1e-12)
    np.testing.assert_allclose(plain.forward, [0.0, 0.0, -1.0], atol=1e-12)


def test_search_path_and_defines(bundled, tmp_path):
    """`-a DIR` finds a buffer file that is not beside the .gltf; a `-D` is reported unused
    (glTF has no $name), the record carries both, as for an XML scene."""
    (tmp_path / "scene").mkdir()
    (tmp_path / "data").mkdir()
    shutil.copy(bundled / "boxes.gltf", tmp_path / "scene" / "boxes.gltf")
    shutil.copy(bundled / "boxes.bin", tmp_path / "data" / "boxes.bin")
    scene, out = tmp_path / "scene" / "boxes.gltf", tmp_path / "r.json"
    base = ["compare", str(scene), "--width", "32", "--height", "24", "--reference", str(tmp_path / "ref"),
            "--json", str(out)]
    code, _, err = run(base)
    assert code == 2 and "buffers[0].uri: buffer file not found: boxes.bin" in err
    code, _, err = run(base + ["-a", str(tmp_path / "data"), "-D", "spp=4"])
    assert code == 0, err
    assert f"{scene}: -D spp: the scene does not use $spp" in err
    record = json.loads(out.read_text())
    assert record["scene_search_path"] == [str(tmp_path / "data")] and record["scene_defines"] == {"spp": "4"}


def test_texture_transform_is_the_extensions_matrix(tmp_path):
    """KHR_texture_transform: uv' = T(offset) R(rotation) S(scale) uv with the extension's
    GLSL rotation mat3(cos, sin, 0, -sin, cos, 0, 0, 0, 1) (column-major): a quarter turn
    takes uv (1, 0) to (0, 1); then scale (2, 3) and offset (0.5, 0.25) by hand."""
    gltf, data = gltf_scenes.mask_fence()
    doc = json.loads(gltf.to_json())
    import base64

    doc["buffers"] = [{"byteLength": len(data), "uri": "data:application/octet-stream;base64,"
                       + base64.b64encode(data).decode()}]
    doc["extensionsUsed"].append("KHR_texture_transform")
    info = doc["materials"][0]["pbrMetallicRoughness"]["baseColorTexture"]
    info["extensions"] = {"KHR_texture_transform": {"offset": [0.5, 0.25], "rotation": math.pi / 2,
                                                    "scale": [2.0, 3.0]}}
    cutout = load_scene(write_json(tmp_path, doc, "t.gltf")).meshes[1].cutout
    m = cutout.to_uv
    uv = np.array([1.0, 0.0, 1.0])
    # S: (2, 0); R (quarter turn): (0, 2); T: (0.5, 2.25)
    np.testing.assert_allclose(m @ uv, [0.5, 2.25, 1.0], atol=1e-12)
    np.testing.assert_allclose(m @ np.array([0.0, 1.0, 1.0]), [0.5 - 3.0, 0.25, 1.0], atol=1e-12)


def test_mask_image_from_a_file_is_the_same_cutout(tmp_path):
    """The fence's PNG as a file beside the .gltf (uri) gives the cut-out its bufferView gave."""
    gltf, data = gltf_scenes.mask_fence()
    doc = json.loads(gltf.to_json())
    import base64

    doc["buffers"] = [{"byteLength": len(data), "uri": "data:application/octet-stream;base64,"
                       + base64.b64encode(data).decode()}]
    view = doc["bufferViews"][doc["images"][0]["bufferView"]]
    (tmp_path / "bars.png").write_bytes(data[view["byteOffset"]:view["byteOffset"] + view["byteLength"]])
    inline = load_scene(write_json(tmp_path, doc, "a.gltf")).meshes[1].cutout
    doc["images"][0] = {"uri": "bars.png"}
    scene, report = load_scene_with_report(write_json(tmp_path, doc, "b.gltf"))
    np.testing.assert_array_equal(scene.meshes[1].cutout.opacity, inline.opacity)
    np.testing.assert_array_equal(inline.opacity, [[1, 0, 1, 0, 1, 0, 1, 0]])
    assert str(tmp_path / "bars.png") in report.files
