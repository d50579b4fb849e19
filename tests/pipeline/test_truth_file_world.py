"""The `truth` command's file carries what a reader needs (issue 15 item 8): world
positions in float64, the metadata (scene, hash, sensor, film, lights, versions), and the
same images as a multi-layer EXR; older files and store entries read as before."""

from __future__ import annotations

import json
from importlib import metadata as dist_metadata
from pathlib import Path

import numpy as np
import pytest

from cli_in_process import run
from shadowcheck.model.buffers import GBuffer, Truth
from shadowcheck.pipeline import truth_file
from shadowcheck.pipeline.reference_store import TRUTH_VERSION
from shadowcheck.pipeline.truth_exr import load_truth_exr
from shadowcheck.truth.loader import load_scene

SCENE = Path(__file__).resolve().parents[2] / "scenes" / "gltf_spot_boxes.gltf"
SIZE = ["--width", "64", "--height", "48"]


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    d = tmp_path_factory.mktemp("truthfile")
    for name in ("t.npz", "t.exr"):
        code, _, err = run(["truth", str(SCENE), "--sensor", "0", *SIZE, "--reference", str(d / "ref"),
                            "--out", str(d / name)])
        assert code == 0, err
    return d


def test_positions_are_world_coordinates(written):
    """The ground of the scene file is the plane y = 0 (|x|, |z| <= 5) and box_b's top is
    y = 1.5 (tests/gltf_scenes.py); the scene's own frame is re-centred by (0, 0.75, 0)."""
    scene = load_scene(str(SCENE))
    assert scene.origin[1] == pytest.approx(0.75)  # otherwise this test would not tell the frames apart
    with np.load(written / "t.npz") as d:
        pos, sid, normal = d["position"], d["shape_id"], d["normal"]
        np.testing.assert_array_equal(d["origin"], scene.origin)
    assert pos.dtype == np.float64
    ground = sid == 0
    assert ground.sum() > 100
    np.testing.assert_allclose(pos[ground][:, 1], 0.0, atol=1e-6)
    assert np.abs(pos[ground][:, [0, 2]]).max() <= 5.0 + 1e-6
    top = (sid == 2) & (normal[..., 1] > 0.99)
    assert top.sum() > 3
    np.testing.assert_allclose(pos[top][:, 1], 1.5, atol=1e-6)


def test_metadata(written):
    scene = load_scene(str(SCENE))
    meta = truth_file.read_metadata(written / "t.npz")
    assert meta["position_frame"] == "world" and meta["format"] == "shadowcheck-truth"
    assert meta["scene"] == str(SCENE) and meta["content_hash"] == scene.content_hash
    assert meta["sensor"] == {"index": 0, "name": "cam", "kind": "perspective"}
    assert (meta["width"], meta["height"]) == (64, 48)
    assert meta["lights"] == [{"index": 0, "kind": "spot", "name": "spot"},
                              {"index": 1, "kind": "directional", "name": "sun"},
                              {"index": 2, "kind": "point", "name": "lamp"}]
    assert meta["truth_version"] == TRUTH_VERSION
    assert meta["versions"]["mitsuba"] == dist_metadata.version("mitsuba")
    assert meta["versions"]["shadowcheck"] == dist_metadata.version("shadowcheck")
    np.testing.assert_array_equal(meta["origin"], scene.origin)


def test_load_truth_gives_the_pipeline_its_scene_frame_back(written):
    """load_truth of a world-coordinate file is the store entry's truth, bit for bit."""
    from shadowcheck.pipeline.reference_store import ReferenceStore
    from shadowcheck.pipeline.truth_cache import view_truth

    scene = load_scene(str(SCENE))
    view = scene.view(0).resized(64, 48)
    stored, infos = view_truth(scene, view, store=ReferenceStore(written / "ref"))
    assert all(info.cached for info in infos)
    back = truth_file.load_truth(written / "t.npz")
    np.testing.assert_array_equal(back.gbuffer.position, stored.gbuffer.position)
    assert back.gbuffer.position.dtype == np.float32
    for j in stored.lights:
        np.testing.assert_array_equal(back.lights[j].state, stored.lights[j].state)


def test_exr_has_the_same_layers(written):
    channels, header = load_truth_exr(written / "t.exr")
    with np.load(written / "t.npz") as d:
        arrays = {k: d[k] for k in d.files}
    expect = set()
    for key, value in arrays.items():
        if key == "metadata" or value.ndim < 2:
            continue
        expect |= {key} if value.ndim == 2 else {f"{key}.{a}" for a in "XYZ"}
    assert set(channels) == expect
    for name, pixels in channels.items():
        assert pixels.dtype == np.float32 and pixels.shape == (48, 64)
        key, _, axis = name.partition(".")
        want = arrays[key] if not axis else arrays[key][..., "XYZ".index(axis)]
        np.testing.assert_array_equal(pixels, want.astype(np.float32), err_msg=name)
    assert header["metadata"] == json.loads(str(arrays["metadata"][()]))
    assert header["origin"] == arrays["origin"].tolist()


def test_older_truth_files_and_store_entries_read_as_before(tmp_path):
    """A file of the `truth` command from before (origin, no metadata) holds scene-frame
    positions; store entries have neither; both load unchanged."""
    rng = np.random.default_rng(1)
    pos = rng.normal(size=(3, 4, 3)).astype(np.float32)
    gb = GBuffer(depth=np.ones((3, 4), np.float32), position=pos, normal=np.zeros((3, 4, 3), np.float32),
                 shape_id=np.zeros((3, 4), np.int32))
    truth = Truth(gbuffer=gb, lights={})
    old = truth_file.truth_arrays(truth, origin=[100.0, 0.0, 0.0])
    assert old["position"].dtype == np.float32 and "metadata" not in old
    np.savez(tmp_path / "old.npz", **old)
    np.testing.assert_array_equal(truth_file.load_truth(tmp_path / "old.npz").gbuffer.position, pos)
    truth_file.save_truth(tmp_path / "entry.npz", truth)
    np.testing.assert_array_equal(truth_file.load_truth(tmp_path / "entry.npz").gbuffer.position, pos)
    assert truth_file.read_metadata(tmp_path / "entry.npz") is None


@pytest.mark.parametrize("block", [1 << 22, 4096, 1000])
def test_npz_members_are_deflated_at_the_fast_level_and_read_back_exactly(tmp_path, monkeypatch, block):
    """write_npz is np.savez_compressed at zlib level NPZ_LEVEL: every member deflated, every
    array back bit for bit (nan, inf, extreme values, a 0-d string), whether members go
    through zipfile's compressor (one block) or through parallel blocks (smaller blocks than
    the members, and a block size that is no multiple of the items); a file written by
    np.savez_compressed itself (older versions) reads the same."""
    import zipfile
    import zlib

    monkeypatch.setattr(truth_file, "NPZ_BLOCK", block)
    rng = np.random.default_rng(3)
    arrays = {"depth": np.where(rng.random((48, 64)) < 0.1, np.inf, rng.random((48, 64))).astype(np.float32),
              "position": rng.normal(size=(48, 64, 3)) * 1e6,
              "state_0": rng.integers(0, 5, (48, 64)).astype(np.uint8),
              "nan": np.full(7, np.nan, np.float32),
              "fortran": np.asfortranarray(rng.random((30, 20))),
              "metadata": np.array(json.dumps({"a": 1}))}
    new, old = tmp_path / "new.npz", tmp_path / "old.npz"
    with open(new, "wb") as f:
        truth_file.write_npz(f, arrays)
    np.savez_compressed(old, **arrays)
    with zipfile.ZipFile(new) as zf:
        assert zf.testzip() is None  # every member's CRC checks
        assert sorted(zf.namelist()) == sorted(f"{k}.npy" for k in arrays)
        assert all(info.compress_type == zipfile.ZIP_DEFLATED for info in zf.infolist())
        raw = zf.read("position.npy")
        info = zf.getinfo("position.npy")
    if block > len(raw):  # one block: exactly what zlib level NPZ_LEVEL makes of the .npy bytes
        level = zlib.compressobj(truth_file.NPZ_LEVEL, zlib.DEFLATED, -15)
        assert info.compress_size == len(level.compress(raw) + level.flush())
    for path in (new, old):
        with np.load(path, allow_pickle=False) as d:
            assert sorted(d.files) == sorted(arrays)
            for k, a in arrays.items():
                assert d[k].dtype == a.dtype and np.array_equal(d[k], a, equal_nan=a.dtype.kind == "f")
