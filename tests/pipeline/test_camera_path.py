"""Camera paths and flicker (issue 19): the path file (interpolation, bad input), the
flicker metric (closed forms, the occlusion test), and real paths on the long-view scene:
a camera that does not move flickers exactly 0 for every method and technique, the truth
at the fixed points is exactly constant, and a snapped sphere fit flickers at least 5x
less than the unsnapped tight fit while the camera moves."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from cli_in_process import run as run_cli
from path_files import LONG_VIEW_DOLLY, write_long_view_dolly
from shadowcheck.catalogue import ShadowConfig
from shadowcheck.errors import InputError
from shadowcheck.metrics import names
from shadowcheck.metrics.flicker import flicker_metrics, visible_in
from shadowcheck.model.camera import mitsuba_look_at
from shadowcheck.pipeline.path import point_gbuffer, run_path, static_path
from shadowcheck.pipeline.path_file import read_path
from shadowcheck.pipeline.reference_store import ReferenceStore
from shadowcheck.pipeline.shadow import select

ROOT = Path(__file__).resolve().parents[2]
LONG_VIEW = str(ROOT / "scenes" / "long_view.xml")
SIZE = (128, 96)

MOVING = str(LONG_VIEW_DOLLY)  # 8 frames of a 0.35-unit sideways dolly


def write(tmp_path, text, name="path.toml"):
    p = tmp_path / name
    p.write_text(text)
    return str(p)


# ------------------------------------------------------------------------------ the path file


def test_keyframes_are_interpolated_linearly_over_the_frames(tmp_path):
    path = read_path(write(tmp_path, """frames = 5
[[keyframe]]
origin = [0, 0, 0]
target = [0, 0, -1]
up = [0, 1, 0]
fov = 40
[[keyframe]]
origin = [4, 0, 0]
target = [4, 0, -1]
up = [0, 1, 0]
fov = 60
"""))
    assert path.at == (0, 4)
    for f in range(5):
        origin, target, up, fov = path.camera(f)
        np.testing.assert_allclose(origin, [f, 0, 0])
        np.testing.assert_allclose(target, [f, 0, -1])
        assert fov == pytest.approx(40 + 5 * f)


def test_keyframes_spread_evenly_unless_they_give_a_frame(tmp_path):
    key = "[[keyframe]]\norigin = [{x}, 0, 0]\ntarget = [{x}, 0, -1]\nup = [0, 1, 0]\n{extra}"
    text = "frames = 11\n" + "".join(key.format(x=x, extra=e) for x, e in ((0, ""), (1, ""), (2, "frame = 8\n"), (3, "")))
    path = read_path(write(tmp_path, text))
    assert path.at == (0, 4, 8, 10)
    np.testing.assert_allclose(path.camera(2)[0], [0.5, 0, 0])  # halfway between keyframes 0 (frame 0) and 1 (frame 4)
    np.testing.assert_allclose(path.camera(9)[0], [2.5, 0, 0])


def test_frame_views_keep_the_sensor_film_and_clip_planes(tmp_path):
    from shadowcheck.truth.loader import load_scene

    scene = load_scene(LONG_VIEW)
    base, _ = select(scene, 0, 0, 64, 48)
    views = read_path(MOVING).views(scene, base)
    assert len(views) == 8
    for v in views:
        assert (v.width, v.height, v.near, v.far, v.fov_x_deg) == (64, 48, base.near, base.far, base.fov_x_deg)
    # frame 0 is the first keyframe: the scene file's own camera (the same lookat), in the scene frame
    np.testing.assert_allclose(views[0].to_world, base.to_world, atol=1e-9)
    shift = np.asarray(scene.origin, np.float64)
    np.testing.assert_allclose(views[-1].to_world, mitsuba_look_at(np.array([0.35, 1.55, -0.2]) - shift,
                                                                   np.array([0.45, 0.0, -6.2]) - shift, [0, 1, 0]))


BAD_PATHS = [
    ("", "frames: missing"),
    ("frames = 0\n[[keyframe]]\norigin=[0,0,0]\ntarget=[0,0,1]\nup=[0,1,0]\n", "frames: must be an integer"),
    ("frames = 3\n", "keyframe: at least one"),
    ("frames = 3\n[[keyframe]]\norigin=[0,0]\ntarget=[0,0,1]\nup=[0,1,0]\n", "keyframe[0].origin"),
    ("frames = 3\n[[keyframe]]\norigin=[0,0,0]\ntarget=[0,0,0]\nup=[0,1,0]\n", "keyframe[0].target"),
    ("frames = 3\n[[keyframe]]\norigin=[0,0,0]\ntarget=[0,1,0]\nup=[0,1,0]\n", "keyframe[0].up"),
    ("frames = 3\n[[keyframe]]\norigin=[0,0,0]\ntarget=[0,0,1]\nup=[0,1,0]\nfov=190\n", "keyframe[0].fov"),
    ("frames = 3\n[[keyframe]]\norigin=[0,0,0]\ntarget=[0,0,1]\nup=[0,1,0]\nspeed=2\n", "keyframe[0]: unknown key"),
    ("frames = 3\n[[keyframe]]\norigin=[0,0,0]\ntarget=[0,0,1]\nup=[0,1,0]\n"
     "[[keyframe]]\norigin=[0,0,0]\ntarget=[0,0,1]\nup=[0,1,0]\nframe=1\n", "keyframe[1].frame"),
    ("frames = 3\ncamera = 1\n", "unknown key(s) camera"),
    ("frames = [", "malformed TOML"),
]


@pytest.mark.parametrize("text, fragment", BAD_PATHS)
def test_bad_path_file_names_the_file_and_the_field(tmp_path, text, fragment):
    p = write(tmp_path, text)
    with pytest.raises(InputError) as exc:
        read_path(p)
    assert str(exc.value).startswith(p) and fragment in str(exc.value)


def test_bad_path_file_exits_2_with_one_line_and_writes_nothing(tmp_path):
    p = write(tmp_path, "frames = 2\n[[keyframe]]\norigin=[0,0,0]\ntarget=[0,0,1]\nup=[0,0,0]\n")
    out = tmp_path / "out.json"
    code, _, err = run_cli(["compare", LONG_VIEW, "--path", p, "--width", "32", "--height", "24", "--no-cache",
                            "--json", str(out)])
    assert code == 2 and len(err.strip().splitlines()) == 1 and "keyframe[0].up" in err and p in err
    assert not out.exists()
    code, _, err = run_cli(["compare", LONG_VIEW, "--path", str(tmp_path / "none.toml"), "--width", "32"])
    assert code == 2 and "no such path file" in err


# ------------------------------------------------------------------------------ the metric


def test_flicker_metrics_are_the_closed_form():
    nan = np.nan
    # 4 frames x 3 points; point 2 hidden in frame 1 (its pairs 0-1 and 1-2 are skipped)
    v = np.array([[1.0, 0.0, 0.2],
                  [0.0, 0.0, nan],
                  [1.0, 0.25, 0.9],
                  [1.0, 0.25, 0.9]])
    m, per_point = flicker_metrics(v)
    assert m["flicker_pairs"] == 3 + 3 + 1 - 0  # pairs (0,1): 2, (1,2): 2, (2,3): 3
    # toggles: point 0 at 0-1 and 1-2; point 1 never (0.25 < 0.5); point 2: pair 2-3 only, no change
    assert m["flicker_toggle_rate"] == pytest.approx(2 / 7)
    assert m["flicker_mean_abs_delta"] == pytest.approx((1 + 1 + 0 + 0 + 0.25 + 0 + 0) / 7)
    stds = [np.std([1, 0, 1, 1]), np.std([0, 0, 0.25, 0.25]), np.std([0.2, 0.9, 0.9])]
    assert m["flicker_temporal_std"] == pytest.approx(np.mean(stds))
    np.testing.assert_array_equal(per_point["toggles"], [2, 0, 0])
    one, _ = flicker_metrics(v[:1])
    assert one["flicker_toggle_rate"] is None and one["flicker_pairs"] == 0


def test_occlusion_test_skips_points_behind_a_nearer_surface():
    from shadowcheck.model.scene import View

    view = View("v", "perspective", mitsuba_look_at([0, 0, 0], [0, 0, -1], [0, 1, 0]), 16, 12, 0.1, 100.0, fov_x_deg=60)
    ahead = np.array([[0.0, 0.0, -5.0], [0.0, 0.0, -2.0], [0.0, 0.0, 5.0], [30.0, 0.0, -1.0]])
    depth = np.full((12, 16), 5.0)  # a wall at distance 5 everywhere
    seen = visible_in(view, depth, ahead)
    # on the wall: seen; in front of it: seen; behind the eye or off the film: not
    np.testing.assert_array_equal(seen, [True, True, False, False])
    behind = np.array([[0.0, 0.0, -8.0]])
    assert not visible_in(view, depth, behind)[0]
    assert visible_in(view, np.full((12, 16), np.inf), behind)[0]  # background hides nothing


# ------------------------------------------------------------------------------ real paths


@pytest.fixture(scope="module")
def long_view():
    from shadowcheck.truth.loader import load_scene

    scene = load_scene(LONG_VIEW)
    view, light = select(scene, 0, 0, *SIZE)
    return scene, view, light


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    return ReferenceStore(str(tmp_path_factory.mktemp("path-store")))


@pytest.fixture(scope="module")
def moving():
    return read_path(MOVING)


STATIC_CONFIGS = [
    dict(method="uniform"), dict(method="lispsm"), dict(method="pssm", cascades=3),
    dict(method="lispsm-pssm", cascades=3), dict(method="pssm", cascades=3, blend_width=0.3),
    dict(method="pssm", cascades=3, blend_width=0.3, blend_mode="linear", filter="pcf"),
    dict(method="pssm", cascade_fit="sphere", snap_texels=True, light_rotation="view"),
    dict(method="sdsm", cascades=3, sdsm_tight_xy=True), dict(method="lispsm-sdsm", cascades=3),
    dict(method="uniform", filter="pcf-light"),
    dict(method="shadow-volume"),  # no maps: its lookup at the fixed points is a render of its own
    dict(method="uniform", filter="pcss"), dict(method="uniform", filter="vsm"),
    dict(method="uniform", filter="evsm"), dict(method="uniform", filter="msm"),
]


def test_a_camera_that_does_not_move_gives_flicker_exactly_zero(gl_session, long_view, store, moving):
    scene, view, light = long_view
    still = replace(static_path(moving), frames=3)  # three frames of the first keyframe
    for kw in STATIC_CONFIGS:
        # timing_frames=1: these tests are about the images, not the clock (test_path_frames_are_timed_...)
        run = run_path(scene, view, light, ShadowConfig(resolution=512, **kw), still, sensor=0, store=store,
                       gl=gl_session, timing_frames=1)
        m = run.record["metrics"]
        assert m["flicker_pairs"] > 1000, kw  # two pairs of frames over thousands of points
        assert (m["flicker_toggle_rate"], m["flicker_mean_abs_delta"], m["flicker_temporal_std"]) == (0.0, 0.0, 0.0), kw


def test_the_truth_at_the_fixed_points_is_exactly_constant(long_view, store, moving):
    """The truth's flicker is 0 by construction: its visibility of the reference frame's
    points, traced again in the tracer of every frame, with every frame's occlusion test."""
    from shadowcheck.model.buffers import LIT, SHADOWED
    from shadowcheck.pipeline.path import flicker_points
    from shadowcheck.pipeline.truth_cache import Tracer, shadow_truth

    scene, view, light = long_view
    views = moving.views(scene, view)
    gb0, light0, _ = shadow_truth(scene, views[0], light, store=store)
    points = flicker_points(gb0, light0)
    ref = point_gbuffer(gb0, points)
    values = []
    for v in views:
        gb, _, _ = shadow_truth(scene, v, light, store=store)
        with Tracer(scene, v) as tr:
            state = tr._truth_scene().light(ref, light).state[points]
        assert np.all((state == LIT) | (state == SHADOWED))
        seen = visible_in(v, gb.depth, gb0.position[points].astype(np.float64))
        values.append(np.where(seen, (state == LIT).astype(float), np.nan))
    values = np.stack(values)
    assert np.isnan(values).any() and np.isfinite(values).sum() > 1000  # some hidden, most seen
    m, _ = flicker_metrics(values)
    assert (m["flicker_toggle_rate"], m["flicker_mean_abs_delta"], m["flicker_temporal_std"]) == (0.0, 0.0, 0.0)
    # and it is the reference frame's own truth, exactly
    np.testing.assert_array_equal(np.nanmax(values, axis=0), (light0.state[points] == LIT).astype(float))


def test_snapped_sphere_fit_flickers_at_least_5x_less_than_the_tight_fit(gl_session, long_view, store, moving):
    scene, view, light = long_view
    base = ShadowConfig(method="pssm", cascades=4, resolution=1024)
    tight = run_path(scene, view, light, base, moving, sensor=0, store=store, gl=gl_session, timing_frames=1).record
    stable = run_path(scene, view, light, base.replace(cascade_fit="sphere", snap_texels=True), moving, sensor=0,
                      store=store, gl=gl_session, timing_frames=1).record
    t, s = tight["metrics"]["flicker_toggle_rate"], stable["metrics"]["flicker_toggle_rate"]
    assert t > 0.005 and 5 * s <= t, (t, s)
    # ... measured on the same points, and the error per frame stays in view beside it
    assert tight["metrics"]["flicker_points"] == stable["metrics"]["flicker_points"] > 1000
    assert len(stable["frames"]) == 8 and all(0 <= fr["metrics"]["misclassified_fraction"] < 0.2
                                              for fr in stable["frames"])


def test_compare_path_json_is_one_object_with_frames_and_path_metrics(tmp_path, store, moving):
    p = str(write_long_view_dolly(tmp_path, frames=3))
    out = tmp_path / "path.json"
    code, stdout, err = run_cli(["compare", LONG_VIEW, "--path", p, "--width", "64", "--height", "48",
                                 "--method", "pssm", "--resolution", "256", "--reference", str(store.root),
                                 "--json", str(out)])
    assert code == 0, err
    record = json.loads(out.read_text())
    assert len(record["frames"]) == 3 and [f["frame"] for f in record["frames"]] == [0, 1, 2]
    assert set(record["metrics"]) == set(names.names("path", dotted=False))
    assert set(record["frames"][0]["metrics"]) >= {"misclassified_fraction", "texel_utilisation"}
    assert record["path"]["frames"] == 3 and record["config"]["method"] == "pssm"
    assert record["timing"]["frames_per_second"] > 0
    # a second run reads every frame's truth from the store
    code, _, err = run_cli(["compare", LONG_VIEW, "--path", p, "--width", "64", "--height", "48", "--method", "pssm",
                            "--resolution", "256", "--reference", str(store.root), "--json", str(out)])
    assert code == 0 and json.loads(out.read_text())["timing"]["truth_cached"] is True


def test_path_frames_are_timed_as_compare_times_one(gl_session, long_view, store, moving):
    """Each frame's raster: a warm-up draw, then the median of timing_frames draws (issue 16
    item 3), min <= median <= max; the path's raster_s is the sum of the frames' medians and
    their flicker resolves; the images do not depend on how many draws were timed."""
    scene, view, light = long_view
    path = replace(moving, frames=3)
    config = ShadowConfig(method="pssm", cascades=3, resolution=512)
    runs = {n: run_path(scene, view, light, config, path, sensor=0, store=store, gl=gl_session, timing_frames=n).record
            for n in (1, 4)}
    rec = runs[4]
    assert rec["timing"]["frames"] == 4 and runs[1]["timing"]["frames"] == 1
    for fr in rec["frames"]:
        t = fr["timing"]
        assert t["frames"] == 4
        assert 0.0 < t["raster_s_min"] <= t["raster_s"] <= t["raster_s_max"]
        assert t["flicker_raster_s"] > 0.0
    total = sum(fr["timing"]["raster_s"] + fr["timing"]["flicker_raster_s"] for fr in rec["frames"])
    assert rec["timing"]["raster_s"] == pytest.approx(total, rel=1e-12)
    assert rec["metrics"] == runs[1]["metrics"]
    assert [fr["metrics"] for fr in rec["frames"]] == [fr["metrics"] for fr in runs[1]["frames"]]


@pytest.mark.parametrize("filt", ["hard", "pcss", "vsm"])
def test_a_lookup_resolves_the_same_maps_as_the_render(gl, long_view, filt):
    """The fixed points are looked up in the frame's own maps (one shadow pass): given the
    frame's own receivers, a lookup returns exactly the render's visibility."""
    from shadowcheck.raster.gbuffer import RasterScene
    from shadowcheck.raster.shadows import ShadowRenderer
    from shadowcheck.raster.techniques.base import Lookup

    scene, view, light = long_view
    cfg = ShadowConfig(method="pssm", cascades=3, resolution=512, filter=filt, blend_width=0.2)
    with RasterScene(gl, scene) as rs:
        own = rs.gbuffer(view)
        lookup = Lookup(own)
        raster = ShadowRenderer(rs).shadow(view, light, cfg, own, lookups=[lookup])
    assert np.isfinite(raster.visibility).sum() > 1000
    np.testing.assert_array_equal(lookup.visibility, raster.visibility)
    np.testing.assert_array_equal(lookup.state, raster.state)
