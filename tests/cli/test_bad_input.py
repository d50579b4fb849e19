"""Bad input through the real command line (`python -m shadowcheck`): exit code 2,
exactly one line on stderr that names the file and the field, no traceback, and
nothing partial written (the --out folder and the --json file do not exist
afterwards). Damaged reference entries are rebuilt with one warning (exit 0).
"""

from __future__ import annotations

import json
import struct
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
TINY = ("--width", "32", "--height", "24", "--resolution", "64")

GROUND = ('<shape type="rectangle" id="ground"><transform name="to_world"><scale value="3"/><rotate x="1" angle="-90"/>'
          '</transform></shape><shape type="sphere" id="ball"><point name="center" value="0,1,0"/></shape>')
POINT = '<emitter type="point" id="lamp"><point name="position" value="0,5,0"/></emitter>'


def scene_xml(*, sensor="perspective", film=(32, 24), emitter=POINT, shapes=GROUND, transform="") -> str:
    return f"""<scene version="3.0.0">
<sensor type="{sensor}" id="cam"><float name="fov" value="45"/>
  <transform name="to_world"><lookat origin="5,4,6" target="0,0,0" up="0,1,0"/></transform>
  <film type="hdrfilm"><integer name="width" value="{film[0]}"/><integer name="height" value="{film[1]}"/></film></sensor>
{emitter}
{shapes}
</scene>"""


def ply_bytes(vertices, faces) -> bytes:
    header = (f"ply\nformat binary_little_endian 1.0\nelement vertex {len(vertices)}\nproperty float x\nproperty float y\n"
              f"property float z\nelement face {len(faces)}\nproperty list uchar int vertex_indices\nend_header\n").encode()
    return header + b"".join(struct.pack("<3f", *v) for v in vertices) + b"".join(struct.pack("<B3i", 3, *f) for f in faces)


def run_cli(*args, cwd=None, timeout=300):
    return subprocess.run([sys.executable, "-m", "shadowcheck", *map(str, args)], capture_output=True, text=True,
                          cwd=cwd, timeout=timeout)


def assert_one_line_error(r, *fragments):
    assert r.returncode == 2, (r.returncode, r.stdout[-2000:], r.stderr[-2000:])
    assert "Traceback" not in r.stderr, r.stderr
    lines = r.stderr.splitlines()
    assert len(lines) == 1, r.stderr
    assert lines[0].startswith("shadowcheck: error: "), lines[0]
    for fragment in fragments:
        assert fragment in lines[0], (fragment, lines[0])


def compare_nothing_written(tmp_path, scene, *extra, fragments=(), tiny=True):
    """Run compare with --out and --json; assert the one-line error and no output."""
    out, js = tmp_path / "out", tmp_path / "result.json"
    r = run_cli("compare", scene, *(TINY if tiny else ()), *extra, "--out", out, "--json", js, "--reference", tmp_path / "ref", cwd=tmp_path)
    assert_one_line_error(r, *fragments)
    assert not out.exists() and not js.exists()
    return r


NAN_PLY = ply_bytes([(0, 0, 0), (1, 0, 0), (0, float("nan"), 1)], [(0, 1, 2)])
INF_PLY = ply_bytes([(0, 0, 0), (1, 0, 0), (0, float("inf"), 1)], [(0, 1, 2)])
BAD_INDEX_PLY = ply_bytes([(0, 0, 0), (1, 0, 0), (0, 1, 1)], [(0, 1, 7)])

SCENES = {
    # name: (xml text, {extra files}, fragments the error line must contain)
    "malformed": ("<scene version='3.0.0'><shape type='sphere'>\n</scene>", {}, ["malformed.xml", "malformed XML", "line 2"]),
    "truncated": (scene_xml()[:150], {}, ["truncated.xml", "malformed XML"]),
    "missing_mesh": (scene_xml(shapes='<shape type="ply" id="m"><string name="filename" value="meshes/nope.ply"/></shape>'),
                     {}, ["missing_mesh.xml", "mesh file not found", "nope.ply"]),
    "shape_curve": (scene_xml(shapes='<shape type="bsplinecurve"><string name="filename" value="c.txt"/></shape>'),
                    # (curves and instances load since issue 15; these are still bad: Mitsuba's own message, ours)
                    {"c.txt": b"0 0 0 1\n"}, ["shape_curve.xml", "at least four control points"]),
    "shape_instance": (scene_xml(shapes=GROUND + '<shape type="instance"/>'), {},
                       ["shape_instance.xml", "an instance needs exactly one <ref> to a shapegroup"]),
    "emitter_directionalarea": (scene_xml(emitter='<emitter type="directionalarea"/>'), {},
                                ["emitter_directionalarea.xml", "unsupported type 'directionalarea'",
                                 "supported: point, spot, directional"]),
    "emitter_area_zero": (scene_xml(emitter="", shapes=GROUND + '<shape type="disk" id="dot"><transform name="to_world">'
                                    '<scale value="0"/></transform><emitter type="area"/></shape>'),
                          {}, ["emitter_area_zero.xml", "area emitter of shape 2 ('dot')", "zero area"]),
    "emitter_area_curve": (scene_xml(shapes=GROUND + '<shape type="bsplinecurve" id="hair"><string name="filename" '
                                     'value="c.txt"/><emitter type="area"/></shape>'), {"c.txt": b"0 0 0 1\n"},
                           ["emitter_area_curve.xml", "area emitter on shape 'hair' of unsupported type 'bsplinecurve'"]),
    "sensor_radiancemeter": (scene_xml(sensor="radiancemeter", film=(1, 1)).replace('<float name="fov" value="45"/>', ""), {},
                             ["sensor_radiancemeter.xml", "no sensor with a film image", "'cam', a radiancemeter",
                              "perspective, orthographic"]),
    "sensor_fisheye": (scene_xml(sensor="fisheye"), {}, ["sensor_fisheye.xml", "unsupported type 'fisheye'", "perspective, orthographic"]),
    "no_light": (scene_xml(emitter='<emitter type="constant"/>'), {}, ["no_light.xml", "no shadow-casting light (has: constant)", "`shadowcheck ao`"]),
    "film_zero": (scene_xml(film=(0, 24)), {}, ["film_zero.xml", "film width 0"]),
    "film_huge": (scene_xml(film=(32, 100000)), {}, ["film_huge.xml", "film height 100000"]),
    "film_width_colour": (scene_xml().replace('<integer name="width" value="32"/>', '<rgb name="width" value="32"/>'), {},
                          ["film_width_colour.xml", "film width must be an integer"]),
    "film_too_many_pixels": (scene_xml(film=(16384, 16384)), {}, ["film_too_many_pixels.xml", "16384x16384", "pixels"]),
    "nan_transform": (scene_xml(shapes='<shape type="sphere" id="b"><transform name="to_world"><translate x="nan"/></transform></shape>'),
                      {}, ["nan_transform.xml", "shape 0 ('b')", "non-finite"]),
    "inf_transform": (scene_xml(shapes='<shape type="cube" id="b"><transform name="to_world"><scale x="inf"/></transform></shape>'),
                      {}, ["inf_transform.xml", "('b')", "non-finite"]),
    "nan_light": (scene_xml(emitter='<emitter type="point" id="lamp"><point name="position" value="0,nan,0"/></emitter>'),
                  {}, ["nan_light.xml", "light 0 ('lamp')", "non-finite"]),
    "nan_mesh": (scene_xml(shapes='<shape type="ply" id="m"><string name="filename" value="nan.ply"/></shape>'),
                 {"nan.ply": NAN_PLY}, ["nan_mesh.xml", "nan.ply", "invalid vertex position"]),
    "inf_mesh": (scene_xml(shapes='<shape type="ply" id="m"><string name="filename" value="inf.ply"/></shape>'),
                 {"inf.ply": INF_PLY}, ["inf_mesh.xml", "inf.ply", "invalid vertex position"]),
    "bad_face_index": (scene_xml(shapes='<shape type="ply" id="m"><string name="filename" value="idx.ply"/></shape>'),
                       {"idx.ply": BAD_INDEX_PLY}, ["bad_face_index.xml", "('m')", "face indices"]),
    "far_light": (scene_xml(emitter='<emitter type="point" id="lamp"><point name="position" value="1e30,1,0"/></emitter>'),
                  {}, ["far_light.xml", "light 0 ('lamp')", "1e+30"]),
    "huge_shape": (scene_xml(shapes='<shape type="rectangle" id="r"><transform name="to_world"><scale value="1e30"/></transform></shape>'),
                   {}, ["huge_shape.xml", "('r')", "1e+30"]),
    "spot_too_wide": (scene_xml(emitter='<emitter type="spot" id="s"><float name="cutoff_angle" value="89"/><transform name="to_world">'
                                '<lookat origin="0,5,0" target="0,0,0" up="1,0,0"/></transform></emitter>'),
                      {}, ["spot_too_wide.xml", "spot cutoff 89"]),
}


@pytest.mark.parametrize("name", sorted(SCENES))
def test_bad_scene(tmp_path, name):
    text, files, fragments = SCENES[name]
    for fname, data in files.items():
        (tmp_path / fname).write_bytes(data)
    (tmp_path / f"{name}.xml").write_text(text)
    compare_nothing_written(tmp_path, f"{name}.xml", fragments=fragments, tiny=name != "film_too_many_pixels")


def test_bad_scene_for_truth_writes_no_npz(tmp_path):
    (tmp_path / "bad.xml").write_text(SCENES["nan_transform"][0])
    r = run_cli("truth", "bad.xml", "--out", tmp_path / "t.npz", cwd=tmp_path)
    assert_one_line_error(r, "bad.xml", "non-finite")
    assert not (tmp_path / "t.npz").exists()


SCENE = ROOT / "scenes" / "spot_box_sphere.xml"


@pytest.mark.parametrize(
    "option, value, fragment",
    [("--resolution", "0", "--resolution 0"), ("--cascades", "0", "--cascades 0"), ("--cascades", "9", "--cascades 9"),
     ("--pcf-size", "-1", "--pcf-size -1"), ("--bias-constant", "nan", "--bias-constant nan"),
     ("--split-lambda", "2", "--split-lambda 2"), ("--width", "0", "--width 0"), ("--height", "100000", "--height 100000"),
     ("--resolution", "x", "--resolution"), ("--light", "7", "--light 7"), ("--sensor", "-1", "--sensor -1")],
)
def test_out_of_range_option(tmp_path, option, value, fragment):
    compare_nothing_written(tmp_path, SCENE, option, value, fragments=[fragment])


def test_too_many_pixels_from_the_flags(tmp_path):
    compare_nothing_written(tmp_path, SCENE, "--width", "8192", "--height", "8192", fragments=["8192x8192", "pixels"])


def test_output_paths_that_cannot_be_written(tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    r = run_cli("compare", SCENE, *TINY, "--json", blocker / "r.json", "--out", tmp_path / "out")
    assert_one_line_error(r, "--json", "a_file", "not a folder")
    assert not (tmp_path / "out").exists()
    r = run_cli("compare", SCENE, *TINY, "--out", blocker, "--json", tmp_path / "r.json")
    assert_one_line_error(r, "--out", "a_file")
    assert not (tmp_path / "r.json").exists()


# ----------------------------------------------------------------------------- reference store


def _damage(store: Path, how: str) -> None:
    (meta_path,) = store.glob("*.json")
    npz = meta_path.with_suffix(".npz")
    if how == "garbage npz":
        npz.write_bytes(b"not a zip file at all")
    elif how == "truncated npz":
        npz.write_bytes(npz.read_bytes()[:200])
    elif how == "garbage json":
        meta_path.write_text("{ this is not json")
    elif how == "json is a list":
        meta_path.write_text("[1, 2, 3]")
    elif how == "npz deleted":
        npz.unlink()
    elif how == "wrong shapes, right checksum":
        import hashlib

        import numpy as np

        with np.load(npz) as data:
            arrays = {k: data[k] for k in data.files}
        arrays = {k: v[:-1] for k, v in arrays.items()}  # one row short
        np.savez_compressed(npz, **arrays)
        meta = json.loads(meta_path.read_text())
        meta["npz_sha256"] = hashlib.sha256(npz.read_bytes()).hexdigest()
        meta_path.write_text(json.dumps(meta))
    else:
        raise ValueError(how)


@pytest.fixture(scope="module")
def built_store(tmp_path_factory):
    """A reference store holding the truth of one tiny compare run, and that run's result."""
    root = tmp_path_factory.mktemp("store")
    r = run_cli("compare", SCENE, *TINY, "--reference", root / "ref", "--json", root / "first.json")
    assert r.returncode == 0, r.stderr
    return root / "ref", json.loads((root / "first.json").read_text())


@pytest.mark.parametrize("how", ["garbage npz", "truncated npz", "garbage json", "json is a list", "npz deleted",
                                 "wrong shapes, right checksum"])
def test_damaged_reference_entry_is_rebuilt_with_one_warning(tmp_path, built_store, how):
    import shutil

    source, first = built_store
    store = tmp_path / "ref"
    shutil.copytree(source, store)
    _damage(store, how)
    r = run_cli("compare", SCENE, *TINY, "--reference", store, "--json", tmp_path / "r.json")
    assert r.returncode == 0, r.stderr
    assert "Traceback" not in r.stderr
    lines = r.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("shadowcheck: warning: ") and "rebuild" in lines[0], r.stderr
    again = json.loads((tmp_path / "r.json").read_text())
    assert again["timing"]["truth_cached"] is False
    assert again["metrics"] == first["metrics"]
    # the entry was rebuilt: the next run reads it without a warning
    r = run_cli("compare", SCENE, *TINY, "--reference", store, "--json", tmp_path / "r2.json")
    assert r.returncode == 0 and r.stderr == "", r.stderr
    assert json.loads((tmp_path / "r2.json").read_text())["timing"]["truth_cached"] is True


# ----------------------------------------------------------------------------- results folder


def test_results_folder_of_an_older_format(tmp_path):
    results = tmp_path / "results"
    results.mkdir()
    (results / "format.json").write_text(json.dumps({"format": "shadowcheck-results", "version": 0}))
    (results / "results.jsonl").write_text("")
    r = run_cli("report", results, "-o", tmp_path / "report")
    assert_one_line_error(r, "format.json", "version 0")
    assert not (tmp_path / "report").exists()


def test_help_never_fails():
    r = run_cli("compare", "--help")
    assert r.returncode == 0 and r.stderr == ""


def test_film_7_to_10_pixels_wide_works(tmp_path):
    r = run_cli("compare", SCENE, "--width", "8", "--height", "24", "--resolution", "64", "--reference", tmp_path / "ref")
    assert r.returncode == 0 and "Traceback" not in r.stderr, r.stderr[-500:]
