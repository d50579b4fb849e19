"""`shadowcheck score`: an engine's image scored like `compare` scores the raster.

The "engine" here is shadowcheck's own raster written to a file (PNG 16/8-bit, EXR,
.npy), so its metrics must equal compare's exactly; misregistered depth is the truth's
own depth traced for a perturbed View (half a pixel off, 1 deg of fov, flipped rows)."""

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from cli_in_process import run
from shadowcheck.catalogue import ShadowConfig
from shadowcheck.model.options import AOTruthConfig, AreaTruthConfig, SSAOConfig
from shadowcheck.pipeline.ao import run_ao
from shadowcheck.pipeline.score import MAP_INTERNAL_METRICS, EngineInputs, run_score, truth_axis_depth
from shadowcheck.pipeline.shadow import run_shadow, select
from shadowcheck.pipeline.views import camera_matrices
from shadowcheck.truth import load_scene
from shadowcheck.truth.trace import TruthScene

ROOT = Path(__file__).resolve().parents[2]
SPOT = ROOT / "scenes" / "spot_box_sphere.xml"
AREA = ROOT / "scenes" / "area_penumbra.xml"
SIZE = (96, 72)
#: The metrics an engine image can be scored on: compare's, less MAP_INTERNAL_METRICS.
IMAGE_METRICS = ("evaluated_pixels", "misclassified_fraction", "false_lit", "false_shadow", "ssim", "visibility_mae",
                 "truth_lit_pixels", "truth_shadowed_pixels", "excluded_shape_mismatch")


def write_exr(path, values):
    import OpenEXR

    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    with OpenEXR.File(header, {"Y": np.ascontiguousarray(values, np.float32)}) as f:
        f.write(str(path))


def write(path: Path, v: np.ndarray) -> Path:
    """The visibility v (H, W) in [0, 1] as the file type of path's suffix ('.png16' -> a 16-bit PNG)."""
    if path.suffix == ".png16":
        path = path.with_suffix(".png")
        Image.fromarray(np.round(v * 65535).astype(np.uint16)).save(path)
    elif path.suffix == ".png":
        Image.fromarray(np.round(v * 255).astype(np.uint8)).save(path)
    elif path.suffix == ".exr":
        write_exr(path, v)
    else:
        np.save(path, v.astype(np.float32))
    return path


@pytest.fixture(scope="module")
def spot_run(gl_session):
    scene = load_scene(SPOT)
    view, light = select(scene, 0, 0, *SIZE)
    hard = run_shadow(scene, view, light, ShadowConfig(resolution=512), sensor=0, store=None, gl=gl_session)
    pcf = run_shadow(scene, view, light, ShadowConfig(resolution=512, filter="pcf", pcf_size=3), sensor=0, store=None,
                     gl=gl_session)
    return scene, view, light, hard, pcf


def engine_file(run_, tmp_path, name):
    state = run_.truth_light.state
    v = run_.raster.visibility
    # precondition of "exactly": the raster decided every pixel the truth evaluates (an image has no "undecided")
    assert np.isfinite(v[(state == 3) | (state == 4)]).all()
    assert run_.record["metrics"]["excluded_shape_mismatch"] == 0
    return write(tmp_path / name, np.nan_to_num(v, nan=1.0))


def assert_same_metrics(compared: dict, scored: dict, names):
    for name in names:
        assert scored[name] == compared[name], (name, scored[name], compared[name])


@pytest.mark.parametrize("name", ["mask.png16", "mask.png", "mask.exr", "mask.npy"])
def test_round_trip_hard_equals_compare(spot_run, tmp_path, name):
    scene, view, light, hard, _ = spot_run
    path = engine_file(hard, tmp_path, name)
    scored = run_score(scene, view, light, EngineInputs(image=str(path)), sensor=0, store=None)
    assert hard.record["metrics"]["evaluated_pixels"] > 1000 and hard.record["metrics"]["false_lit"] >= 0
    assert_same_metrics(hard.record["metrics"], scored.record["metrics"], IMAGE_METRICS)
    for name_ in MAP_INTERNAL_METRICS:
        assert scored.record["metrics"][name_] is None
    assert not scored.record["engine"]["fractional"] and "soft_rmse" not in scored.record["metrics"]
    assert not scored.record["registration"]["shifted"]


@pytest.mark.parametrize("name", ["pcf.exr", "pcf.npy"])
def test_round_trip_filtered_equals_compare_with_soft_metrics(spot_run, tmp_path, name):
    scene, view, light, _, pcf = spot_run
    path = engine_file(pcf, tmp_path, name)
    scored = run_score(scene, view, light, EngineInputs(image=str(path)), sensor=0, store=None)
    soft = [k for k in pcf.record["metrics"] if k.startswith("soft_")]
    assert "soft_rmse" in soft and scored.record["engine"]["fractional"]
    assert_same_metrics(pcf.record["metrics"], scored.record["metrics"], IMAGE_METRICS + tuple(soft))


def test_invert_and_flip_round_trip(spot_run, tmp_path):
    scene, view, light, hard, _ = spot_run
    v = np.nan_to_num(hard.raster.visibility, nan=1.0)
    path = write(tmp_path / "shadow_is_one_bottom_up.exr", (1.0 - v)[::-1])
    inputs = EngineInputs(image=str(path), invert=True, flip_y=True)
    scored = run_score(scene, view, light, inputs, sensor=0, store=None)
    assert_same_metrics(hard.record["metrics"], scored.record["metrics"], IMAGE_METRICS)
    # without the flags the same file is scored as the (wrong) image it is
    wrong = run_score(scene, view, light, EngineInputs(image=str(path)), sensor=0, store=None)
    assert wrong.record["metrics"]["misclassified_fraction"] > 0.3


def test_threshold(spot_run, tmp_path):
    """--threshold T: a pixel of visibility 0.6 is lit for T = 0.5 and shadowed for T = 0.7."""
    scene, view, light, hard, _ = spot_run
    state = hard.truth_light.state
    v = np.where(state == 3, 0.6, 0.0)
    path = write(tmp_path / "v.npy", v)
    lit = run_score(scene, view, light, EngineInputs(image=str(path)), sensor=0, store=None).record["metrics"]
    dark = run_score(scene, view, light, EngineInputs(image=str(path), threshold=0.7), sensor=0,
                     store=None).record["metrics"]
    assert lit["misclassified_fraction"] == 0.0
    assert dark["false_shadow"] == dark["truth_lit_pixels"] > 0 and dark["false_lit"] == 0


def test_area_light_round_trip(gl_session, tmp_path):
    scene = load_scene(AREA)
    view, light = select(scene, 0, 0, 64, 48)
    truth_config = AreaTruthConfig(light_samples=16)
    compared = run_shadow(scene, view, light, ShadowConfig(resolution=256, filter="pcss"), sensor=0, store=None,
                          gl=gl_session, area_truth_config=truth_config)
    v = compared.raster.visibility
    assert np.isfinite(v[compared.truth.evaluated]).all()
    path = write(tmp_path / "area.npy", np.nan_to_num(v, nan=1.0))
    scored = run_score(scene, view, light, EngineInputs(image=str(path)), sensor=0, store=None,
                       area_truth_config=truth_config)
    assert compared.record["metrics"]["soft_evaluated_pixels"] > 500
    assert scored.record["metrics"] == compared.record["metrics"]


def test_ao_round_trip(spot_run, gl_session, tmp_path):
    """--ao: the engine's AO buffer (here the project's SSAO, written to .npy) gets ao's metrics exactly."""
    scene, view, light, hard, _ = spot_run
    truth = AOTruthConfig(radius=0.5, samples=32)
    ao_run = run_ao(scene, view, SSAOConfig(radius=0.5), truth, sensor=0, store=None, gl=gl_session)
    assert ao_run.record["metrics"]["evaluated_pixels"] > 1000
    ao_path = write(tmp_path / "ao.npy", np.nan_to_num(ao_run.raster.ao, nan=1.0))
    mask = engine_file(hard, tmp_path, "mask.npy")
    scored = run_score(scene, view, light, EngineInputs(image=str(mask), ao=str(ao_path)), sensor=0, store=None,
                       ao_config=truth)
    for key in ("ssim", "rmse", "mean_bias", "rmse_edges", "rmse_interior", "evaluated_pixels"):
        assert scored.record["ao"]["metrics"][key] == ao_run.record["metrics"][key], key
    assert scored.record["ao"]["truth"]["samples"] == 32
    # the noise floors: the same second estimate on the same pixels as the ao run's (issue 16 item 2)
    floor, ref = scored.record["ao"]["truth"]["noise_floor"], ao_run.record["truth"]["noise_floor"]
    assert floor == ref
    assert scored.record["ao"]["truth"]["noise_floor_seed"] == ao_run.record["truth"]["noise_floor_seed"] != truth.seed
    # two independent 32-sample estimates: RMSE ~ sqrt(2) x the RMS standard error, SSIM below 1
    rms = scored.record["ao"]["truth"]["rms_stderr"]
    assert 0.75 * np.sqrt(2.0) * rms < floor["rmse"] < 1.33 * np.sqrt(2.0) * rms
    assert 0.0 < floor["ssim"] < 1.0
    assert scored.record["ao"]["truth_key_noise_floor"] == ao_run.record["truth_key_noise_floor"]


# ----------------------------------------------------------------- misregistration (item 3)
@pytest.fixture(scope="module")
def perturbed(spot_run, tmp_path_factory):
    """The truth's own view-axis depth for the view and perturbed views, as .npy 'engine' depth files."""
    scene, view, light, hard, _ = spot_run
    folder = tmp_path_factory.mktemp("depth")
    w = view.width
    views = {"same": view, "half_pixel": replace(view, principal_point=(0.5 / w, 0.0)),
             "fov_1deg": replace(view, fov_x_deg=view.fov_x_deg + 1.0)}
    files = {}
    with TruthScene(scene) as ts:
        for name, v in views.items():
            z = truth_axis_depth(v, ts.gbuffer(v))
            np.save(folder / f"{name}.npy", np.where(np.isfinite(z), z, np.inf))
            files[name] = folder / f"{name}.npy"
        z = np.load(files["same"])
        np.save(folder / "flipped.npy", z[::-1])
        files["flipped"] = folder / "flipped.npy"
        # the same depth as a reversed-Z window depth (float32 EXR), as an engine's depth buffer holds it
        cam = camera_matrices(view, scene.origin)
        n, f = cam["near"], cam["far"]
        with np.errstate(divide="ignore", invalid="ignore"):
            d = np.where(np.isfinite(z), f * (z - n) / (z * (f - n)), 1.0)
        write_exr(folder / "reversed.exr", 1.0 - d)
        files["reversed"] = folder / "reversed.exr"
    mask = engine_file(hard, folder, "mask.npy")
    return files, mask


def score_cli(mask, depth, *extra):
    return run(["score", str(SPOT), "--width", str(SIZE[0]), "--height", str(SIZE[1]), "--image", str(mask),
                "--depth", str(depth), "--no-cache", "--reference", str(mask.parent / "ref"), *extra])


@pytest.mark.parametrize("name, cause", [("half_pixel", "off by half a pixel (+0.5, +0)"),
                                         ("fov_1deg", "other fov: the engine's horizontal fov looks +1 deg off"),
                                         ("flipped", "flipped rows")])
def test_misregistration_is_caught_and_named(perturbed, tmp_path, name, cause):
    files, mask = perturbed
    out = tmp_path / "r.json"
    code, _, err = score_cli(mask, files[name], "--json", str(out))
    lines = [line for line in err.splitlines() if line.strip()]
    assert code == 2 and len(lines) == 1, err
    assert "misregistered, not scored" in lines[0] and f"likely cause: {cause}" in lines[0], lines[0]
    assert not out.exists()


def test_registered_depth_is_scored(perturbed, tmp_path):
    files, mask = perturbed
    for depth, extra in ((files["same"], ()), (files["reversed"], ("--depth-kind", "window", "--depth-convention",
                                                                     "reversed"))):
        out = tmp_path / "r.json"
        code, _, err = score_cli(mask, depth, "--json", str(out), *extra)
        assert code == 0, err
        record = json.loads(out.read_text())
        assert record["registration"]["depth_agreement"] >= 0.999
        assert record["alignment"]["mismatched_pixels"] == record["registration"]["disagreeing_pixels"]
    # flipped depth and image with --flip-y register and score like the originals
    flipped_mask = write(tmp_path / "flipped_mask.npy", np.load(mask)[::-1])
    code, _, err = score_cli(flipped_mask, files["flipped"], "--flip-y", "--json", str(out))
    assert code == 0, err
    # the window depth read as linear depth is caught as the wrong encoding
    code, _, err = score_cli(mask, files["reversed"])
    assert code == 2 and "other depth encoding: the file looks like window depth (reversed)" in err, err


def test_shifted_shadows_warn_without_depth(spot_run, tmp_path):
    scene, view, light, hard, _ = spot_run
    v = np.nan_to_num(hard.raster.visibility, nan=1.0)
    shifted = np.ones_like(v)
    shifted[:, 2:] = v[:, :-2]  # the engine's shadows two pixels to the right
    path = write(tmp_path / "shifted.npy", shifted)
    scored = run_score(scene, view, light, EngineInputs(image=str(path)), sensor=0, store=None)
    reg = scored.record["registration"]
    assert reg["shifted"] and reg["engine_offset_px"] == [2, 0]
    assert any("shadow edges match the truth's best moved by (-2, +0) px" in w for w in scored.warnings)


# ------------------------------------------------------------------------------ bad images
def _rgb16_png(path, h, w):
    """A 16-bit RGB PNG by hand (Pillow cannot write one)."""
    import struct
    import zlib

    raw = b"".join(b"\x00" + np.full((w, 3), 40000, ">u2").tobytes() for _ in range(h))

    def chunk(tag, data):
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF)

    path.write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 16, 2, 0, 0, 0))
                     + chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b""))
    return path


BAD = {
    "wrong_size.npy": (lambda p: np.save(p, np.ones((10, 12), np.float32)), "12x10 pixels, the view is 96x72"),
    "nan.npy": (lambda p: np.save(p, np.where(np.eye(72, 96) > 0, np.nan, 1.0)), "pixels are NaN"),
    "unreadable.png": (lambda p: p.write_bytes(b"not an image at all"), "not a readable image"),
    "unreadable.exr": (lambda p: p.write_bytes(b"v/1\x01 broken"), "not a readable OpenEXR file"),
    "rgb.png": (lambda p: Image.fromarray(np.zeros((72, 96, 3), np.uint8)).save(p), "3 channels (R, G, B)"),
    "range.npy": (lambda p: np.save(p, np.full((72, 96), 1.5)), "outside [0.0, 1.0]"),
    "rgb16.png": (lambda p: _rgb16_png(p, 72, 96), "Pillow reads only 8 of its 16 bits"),
}


@pytest.mark.parametrize("name", list(BAD))
def test_bad_images_exit_2_with_one_line(tmp_path, name):
    make, fragment = BAD[name]
    path = tmp_path / name
    make(path)
    out = tmp_path / "out"
    code, _, err = run(["score", str(SPOT), "--width", "96", "--height", "72", "--image", str(path), "--out", str(out),
                        "--no-cache", "--reference", str(tmp_path / "ref")])
    lines = [line for line in err.splitlines() if line.strip()]
    assert code == 2 and len(lines) == 1, err
    assert str(path) in lines[0] and fragment in lines[0], lines[0]
    assert not out.exists()


def test_score_command_writes_compare_outputs(spot_run, tmp_path):
    scene, view, light, hard, _ = spot_run
    path = engine_file(hard, tmp_path, "mask.png16")
    out, js = tmp_path / "out", tmp_path / "r.json"
    code, stdout, err = run(["score", str(SPOT), "--width", "96", "--height", "72", "--image", str(path),
                             "--json", str(js), "--out", str(out), "--reference", str(tmp_path / "ref")])
    assert code == 0, err
    record = json.loads(js.read_text())
    for key in ("scene", "sensor", "light", "light_type", "width", "height", "config", "metrics", "alignment", "timing",
                "versions"):
        assert key in record
    assert record["metrics"]["misclassified_fraction"] == hard.record["metrics"]["misclassified_fraction"]
    assert {p.name for p in out.iterdir()} >= {"truth.png", "raster.png", "error.png", "result.json", "index.html"}
    assert "Engine image (scored)" in (out / "index.html").read_text()
    assert "misclassified" in stdout
    # the channel of a colour image is chosen with --channel
    rgb = np.repeat(np.round(np.load(engine_file(hard, tmp_path, "m.npy")) * 255).astype(np.uint8)[..., None], 3, -1)
    Image.fromarray(rgb).save(tmp_path / "rgb.png")
    code, _, err = run(["score", str(SPOT), "--width", "96", "--height", "72", "--image", str(tmp_path / "rgb.png"),
                        "--channel", "G", "--json", str(js), "--reference", str(tmp_path / "ref")])
    assert code == 0, err
    assert json.loads(js.read_text())["metrics"]["false_lit"] == hard.record["metrics"]["false_lit"]
