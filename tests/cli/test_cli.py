"""The command-line contract of design.md: --help everywhere, exit 2 with one line on bad input."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SCENE = ROOT / "scenes" / "spot_box_sphere.xml"


def run_cli(*args, cwd=None, timeout=300):
    env = dict(os.environ)
    return subprocess.run(
        [sys.executable, "-m", "shadowcheck", *map(str, args)],
        capture_output=True, text=True, cwd=cwd, env=env, timeout=timeout,
    )


def commands():
    from shadowcheck.cli import main

    return sorted(main.commands)


def test_every_command_has_help():
    names = commands()
    assert {"truth", "compare", "doctor"} <= set(names)
    for name in names:
        r = run_cli(name, "--help")
        assert r.returncode == 0, (name, r.stderr)
        assert "Usage:" in r.stdout


def assert_one_line_error(r, *fragments):
    assert r.returncode == 2, (r.returncode, r.stdout, r.stderr)
    lines = [line for line in r.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, r.stderr
    assert "Traceback" not in r.stderr
    for fragment in fragments:
        assert fragment in lines[0], lines[0]


def test_missing_scene_file(tmp_path):
    assert_one_line_error(run_cli("compare", tmp_path / "nope.xml"), "nope.xml")


def test_malformed_scene(tmp_path):
    bad = tmp_path / "bad.xml"
    bad.write_text("<scene version='3.0.0'><shape type='sphere'>\n</scene>")
    assert_one_line_error(run_cli("compare", bad, "--json", tmp_path / "r.json"), "bad.xml")
    assert not (tmp_path / "r.json").exists()


@pytest.mark.parametrize(
    "option, value, field",
    [("--resolution", "0", "--resolution"), ("--cascades", "9", "--cascades"), ("--pcf-size", "-1", "--pcf-size"),
     ("--light", "5", "--light"), ("--sensor", "3", "--sensor"), ("--width", "0", "--width"),
     ("--method", "magic", "--method")],
)
def test_out_of_range_options(tmp_path, option, value, field):
    out = tmp_path / "out"
    r = run_cli("compare", SCENE, option, value, "--out", out, "--width", "64", "--height", "48") if option != "--width" else \
        run_cli("compare", SCENE, option, value, "--out", out)
    assert_one_line_error(r, field)
    assert not out.exists()


def test_compare_end_to_end(tmp_path):
    out = tmp_path / "out"
    j = tmp_path / "r.json"
    r = run_cli("compare", SCENE, "--width", "128", "--height", "96", "--resolution", "512", "--json", j, "--out", out,
                "--reference", tmp_path / "ref")
    assert r.returncode == 0, r.stderr
    record = json.loads(j.read_text())
    for key in ("scene", "sensor", "light", "light_type", "width", "height", "config", "metrics", "alignment", "timing", "versions"):
        assert key in record
    for key in ("evaluated_pixels", "misclassified_fraction", "false_lit", "false_shadow", "acne", "peter_panning",
                "aliasing", "ssim", "aliasing_factor_max", "aliasing_factor_mean", "aliasing_factor_p95"):
        assert key in record["metrics"]
    assert record["width"] == 128 and record["height"] == 96 and record["light_type"] == "spot"
    assert record["timing"]["truth_cached"] is False and record["timing"]["truth_s"] > 0
    assert 0 <= record["metrics"]["misclassified_fraction"] < 0.1
    for name in ("truth.png", "raster.png", "error.png", "classes.png", "aliasing_factor.png"):
        assert (out / name).stat().st_size > 0
    # second run: truth comes from the reference store
    r2 = run_cli("compare", SCENE, "--width", "128", "--height", "96", "--resolution", "512", "--json", j,
                 "--reference", tmp_path / "ref")
    assert r2.returncode == 0, r2.stderr
    again = json.loads(j.read_text())
    assert again["timing"]["truth_cached"] is True and again["timing"]["truth_s"] == 0
    assert again["metrics"]["misclassified_fraction"] == record["metrics"]["misclassified_fraction"]


def test_truth_npz(tmp_path):
    import numpy as np

    out, ref = tmp_path / "t.npz", tmp_path / "ref"
    r = run_cli("truth", SCENE, "--width", "64", "--height", "48", "--reference", ref, "--out", out)
    assert r.returncode == 0, r.stderr
    assert "from the reference store" not in r.stdout and len(list(ref.glob("*.json"))) == 1  # one (view, light)
    with np.load(out) as data:
        assert data["depth"].shape == (48, 64) and data["depth"].dtype == np.float32
        assert data["position"].shape == (48, 64, 3)
        assert data["shape_id"].dtype == np.int32
        assert data["state_0"].dtype == np.uint8 and set(np.unique(data["state_0"])) <= {0, 1, 2, 3, 4}
        assert np.isinf(data["occluder_distance_0"][data["state_0"] == 3]).all()


def test_truth_uses_the_reference_store_as_compare_does(tmp_path):
    """`truth` reads and writes the entries `compare` and `ao` use: one per (view, light) and one per AO options."""
    import numpy as np

    ref, size = tmp_path / "ref", ("--width", "48", "--height", "36")
    r = run_cli("compare", SCENE, *size, "--resolution", "256", "--reference", ref, "--json", tmp_path / "c.json")
    assert r.returncode == 0, r.stderr
    r = run_cli("truth", SCENE, *size, "--ao-radius", "0.5", "--ao-samples", "4", "--reference", ref,
                "--out", tmp_path / "t1.npz")
    assert r.returncode == 0, r.stderr
    assert "(1 of 2 from the reference store)" in r.stdout, r.stdout  # the light from compare's entry, AO traced
    entries = len(list(ref.glob("*.npz")))
    r = run_cli("ao", SCENE, *size, "--radius", "0.5", "--truth-samples", "4", "--reference", ref,
                "--json", tmp_path / "a.json")
    assert r.returncode == 0, r.stderr
    # truth's AO entry is read; only the noise floor's second estimate (seed 1) is traced and stored
    assert len(list(ref.glob("*.npz"))) == entries + 1
    assert json.loads((tmp_path / "a.json").read_text())["truth"]["noise_floor_seed"] == 1
    r = run_cli("ao", SCENE, *size, "--radius", "0.5", "--truth-samples", "4", "--reference", ref,
                "--json", tmp_path / "a.json")
    assert json.loads((tmp_path / "a.json").read_text())["timing"]["truth_cached"] is True  # both entries now
    r = run_cli("truth", SCENE, *size, "--ao-radius", "0.5", "--ao-samples", "4", "--no-cache", "--reference", ref,
                "--out", tmp_path / "t2.npz")
    assert r.returncode == 0, r.stderr
    assert "from the reference store" not in r.stdout  # --no-cache traces everything afresh
    with np.load(tmp_path / "t1.npz") as a, np.load(tmp_path / "t2.npz") as b:
        assert sorted(a.files) == sorted(b.files)
        for k in a.files:
            np.testing.assert_array_equal(a[k], b[k], err_msg=k)
