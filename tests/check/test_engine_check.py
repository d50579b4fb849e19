"""Engine checks: a [[check]] names an engine's image (and depth) instead of a technique
config, and `shadowcheck check` gates it on thresholds (issue 17 item 4)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import cli_in_process
from shadowcheck.catalogue import ShadowConfig
from shadowcheck.check import gate as ck
from shadowcheck.errors import InputError
from shadowcheck.pipeline.score import truth_axis_depth
from shadowcheck.pipeline.shadow import run_shadow, select
from shadowcheck.truth import load_scene
from shadowcheck.truth.trace import TruthScene

ROOT = Path(__file__).resolve().parents[2]
SCENE = ROOT / "scenes" / "spot_box_sphere.xml"
W, H = 64, 48


@pytest.fixture(scope="module")
def engine_files(gl_session, tmp_path_factory):
    """The project's own raster as the engine's mask (and its inverse, a broken engine), and the truth's depth."""
    folder = tmp_path_factory.mktemp("engine")
    scene = load_scene(SCENE)
    view, light = select(scene, 0, 0, W, H)
    compared = run_shadow(scene, view, light, ShadowConfig(resolution=512), sensor=0, store=None, gl=gl_session)
    v = np.nan_to_num(compared.raster.visibility, nan=1.0).astype(np.float32)
    np.save(folder / "mask.npy", v)
    np.save(folder / "broken.npy", 1.0 - v)
    with TruthScene(scene) as ts:
        z = truth_axis_depth(view, ts.gbuffer(view))
    np.save(folder / "depth.npy", np.where(np.isfinite(z), z, np.inf))
    np.save(folder / "flipped_depth.npy", np.where(np.isfinite(z), z, np.inf)[::-1])
    return folder, compared.record


def toml(folder: Path, body: str) -> Path:
    path = folder / "shadowcheck.toml"
    path.write_text(f'reference = "ref"\n[defaults]\nwidth = {W}\nheight = {H}\n'
                    + body.replace("@SCENE@", SCENE.as_posix()))
    return path


CHECKS = """
[[check]]
name = "engine-mask"
scene = "@SCENE@"
image = "mask.npy"
depth = "depth.npy"
thresholds = ["misclassified_fraction <= 0.01", "ssim >= 0.9", "alignment.mismatch_fraction <= 0.01"]

[[check]]
name = "engine-broken"
scene = "@SCENE@"
image = "broken.npy"
thresholds = ["misclassified_fraction <= 0.01"]
"""


def test_engine_checks_pass_and_fail(engine_files, tmp_path):
    folder, compared = engine_files
    junit = tmp_path / "junit.xml"
    code, out, err = cli_in_process.run(["check", "--config", str(toml(folder, CHECKS)), "--junit", str(junit)])
    assert code == 1, (out, err)  # the broken engine fails its threshold, the good one passes
    text = junit.read_text()
    assert 'classname="shadowcheck.engine-mask"' in text and 'classname="shadowcheck.engine-broken"' in text
    assert text.count("<failure") == 1 and "misclassified_fraction" in text
    assert "engine-mask" in out and "engine-broken" in out
    cfg = ck.load_config(folder / "shadowcheck.toml")
    assert cfg.checks[0].engine["depth"].endswith("depth.npy")
    assert ck.command_for(cfg.checks[0], None, None).startswith("shadowcheck score ")


def test_engine_check_results_folder(engine_files, tmp_path):
    folder, compared = engine_files
    out = tmp_path / "results"
    body = CHECKS.split("[[check]]")[1]
    code, stdout, err = cli_in_process.run(["check", "--config", str(toml(folder, "[[check]]" + body)),
                                            "--out", str(out)])
    assert code == 0, (stdout, err)
    record = json.loads((out / "runs" / "engine-mask" / "result.json").read_text())
    assert record["metrics"]["misclassified_fraction"] == compared["metrics"]["misclassified_fraction"]
    assert record["registration"]["depth_agreement"] >= 0.999
    assert record["command"].startswith("shadowcheck score ")


@pytest.mark.parametrize("body, fragment", [
    ('image = "missing.npy"\nthresholds = ["ssim >= 0.9"]', "check[0].image: missing.npy: no such file"),
    ('image = "mask.npy"\nthresholds = ["acne == 0"]', "acne is not measured for an engine's image"),
    ('image = "mask.npy"\nconfig = { method = "pssm" }\nthresholds = ["ssim >= 0.9"]', "unknown engine check option"),
    ('image = "mask.npy"\nlit_threshold = 2\nthresholds = ["ssim >= 0.9"]', "check[0].lit_threshold: 2: must be a number"),
    ('invert = true\nconfig = { method = "uniform" }\nthresholds = ["ssim >= 0.9"]', "check[0].invert: only for a check"),
    ('image = "mask.npy"\ndepth_kind = "window"\nthresholds = ["ssim >= 0.9"]', "depth_kind: needs depth"),
])
def test_bad_engine_checks_are_input_errors(engine_files, body, fragment):
    folder, _ = engine_files
    path = toml(folder, f'[[check]]\nscene = "@SCENE@"\n{body}\n')
    with pytest.raises(InputError, match=None) as exc:
        ck.load_config(path)
    assert fragment in str(exc.value), str(exc.value)


def test_misregistered_engine_check_exits_2(engine_files):
    folder, _ = engine_files
    body = '[[check]]\nname = "flipped"\nscene = "@SCENE@"\nimage = "mask.npy"\ndepth = "flipped_depth.npy"\n' \
           'thresholds = ["ssim >= 0.9"]\n'
    code, out, err = cli_in_process.run(["check", "--config", str(toml(folder, body))])
    lines = [line for line in err.splitlines() if line.strip()]
    assert code == 2 and len(lines) == 1, err
    assert "check[0]" in lines[0] and "flipped rows" in lines[0]
