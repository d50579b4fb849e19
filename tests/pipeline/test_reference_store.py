"""The reference store seen as a whole: list / build / prune, and cache invalidation
by scene content (a changed mesh file invalidates exactly the entries that use it)."""

import io
import json
import shutil
import struct
import time
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from shadowcheck.sweep import store_maintenance as rc
from shadowcheck.sweep import driver as sw
from shadowcheck.model.buffers import GBuffer, LightTruth, Truth
from shadowcheck.pipeline.reference_store import TRUTH_VERSION, ReferenceStore, spec_key
from shadowcheck.pipeline.results_folder import read_rows

ROOT = Path(__file__).resolve().parents[2]
SCENES = ROOT / "scenes"


def console():
    from rich.console import Console

    buf = io.StringIO()
    return Console(file=buf, width=200), buf


def tiny_truth():
    h, w = 2, 3
    gb = GBuffer(depth=np.ones((h, w), np.float32), position=np.zeros((h, w, 3), np.float32),
                 normal=np.zeros((h, w, 3), np.float32), shape_id=np.zeros((h, w), np.int32))
    return Truth(gbuffer=gb, lights={0: LightTruth(np.full((h, w), 3, np.uint8), np.full((h, w), np.inf, np.float32))})


def put(store, scene_hash, version=TRUTH_VERSION):
    """A real entry (its key is its spec's hash); returns the key."""
    spec = {"truth_version": version, "scene_hash": scene_hash, "view": {"width": 3, "height": 2},
            "light": {"index": 0, "kind": "spot"}, "ao": None}
    key = spec_key(spec)
    store.put(key, tiny_truth(), spec, {"scene": f"{scene_hash}.xml"})
    return key


def test_list_reports_each_entry_state(tmp_path):
    store = ReferenceStore(tmp_path)
    a, b = put(store, "h1"), put(store, "h2")
    c = put(store, "h1", version=TRUTH_VERSION - 1)
    d, e = "d" * 32, "e" * 32
    (tmp_path / f"{d}.npz").write_bytes(b"partial")  # an entry whose metadata never got written
    (tmp_path / f"{e}.json").write_text("{oops")
    with open(tmp_path / f"{b}.npz", "ab") as f:  # damage: only --verify notices
        f.write(b"x")
    states = {x.key: x.status for x in rc.list_entries(store)}
    assert states == {a: "ok", b: "ok", c: "old truth version", d: "incomplete", e: "damaged"}
    states = {x.key: x.status for x in rc.list_entries(store, verify=True)}
    assert states[b] == "checksum mismatch"
    (desc,) = [x.describe() for x in rc.list_entries(store) if x.key == a]
    assert desc["scene"] == "h1.xml" and desc["size"] == "3x2" and desc["what"] == "light 0 (spot)" and desc["bytes"] > 0
    assert rc.list_entries(ReferenceStore(tmp_path / "nothing")) == []


def test_prune_plan_removes_what_no_kept_scene_uses(tmp_path):
    store = ReferenceStore(tmp_path)
    a, b = put(store, "keep"), put(store, "gone")
    c = put(store, "keep", version=TRUTH_VERSION - 1)
    d = "d" * 32
    (tmp_path / f"{d}.npz").write_bytes(b"partial")
    (tmp_path / f".{a}.npz.123.tmp").write_bytes(b"tmp")
    now = time.time()
    young = {r.path.name for r in rc.prune_plan(store, {"keep"}, now=now)}
    # the incomplete entry and the temporary file may be writes in progress: left alone while young
    assert young == {f"{b}.json", f"{b}.npz", f"{c}.json", f"{c}.npz"}
    old = {r.path.name for r in rc.prune_plan(store, {"keep"}, now=now + rc.PRUNE_GRACE_S + 1)}
    assert old == young | {f"{d}.npz", f".{a}.npz.123.tmp"}
    removed = rc.prune(store, {"keep"})
    assert {r.path.name for r in removed} == young
    assert [x.key for x in rc.list_entries(store)] == sorted([a, d])
    assert store.get(a).truth is not None


def bump_first_vertex(ply: Path) -> None:
    """Move the first vertex of a binary little-endian PLY by 1 cm in x (same size, valid file)."""
    data = bytearray(ply.read_bytes())
    start = data.index(b"end_header\n") + len(b"end_header\n")
    assert b"binary_little_endian" in data[:start] and b"property float x" in data[:start]
    (x,) = struct.unpack_from("<f", data, start)
    struct.pack_into("<f", data, start, x + 0.01)
    ply.write_bytes(bytes(data))


@pytest.fixture
def scene_copies(tmp_path):
    d = tmp_path / "scenes"
    shutil.copytree(SCENES / "meshes", d / "meshes")
    for name in ("thin_touching.xml", "spot_box_sphere.xml"):
        shutil.copy(SCENES / name, d / name)
    return d


def keys_by_scene(store):
    out = {}
    for e in rc.list_entries(store):
        out.setdefault(Path(e.meta["scene"]).name, set()).add(e.key)
    return out


def test_changed_mesh_invalidates_exactly_its_entries(tmp_path, scene_copies):
    toml = tmp_path / "s.toml"
    toml.write_text('scenes = ["scenes/thin_touching.xml", "scenes/spot_box_sphere.xml"]\nlights = "all"\n'
                    "width = 64\nheight = 48\n[shadow]\nresolution = [256, 512]\n")
    store = ReferenceStore(tmp_path / "ref")
    first = sw.run_sweep(toml, tmp_path / "out1", reference=store.root, console=console()[0], show_table=False)
    assert first.truth_rendered == 2 and first.done == 4
    before = keys_by_scene(store)
    assert set(before) == {"thin_touching.xml", "spot_box_sphere.xml"} and all(len(k) == 1 for k in before.values())

    bump_first_vertex(scene_copies / "meshes" / "torus.ply")  # thin_touching uses it; spot_box_sphere does not
    con, buf = console()
    second = sw.run_sweep(toml, tmp_path / "out2", reference=store.root, console=con, show_table=False)
    assert second.truth_rendered == 1 and second.truth_from_store == 1
    assert "truth: 1 rendered, 1 from the reference store" in buf.getvalue()
    after = keys_by_scene(store)
    assert after["spot_box_sphere.xml"] == before["spot_box_sphere.xml"]
    assert len(after["thin_touching.xml"]) == 2 and before["thin_touching.xml"] < after["thin_touching.xml"]
    # the new rows are new runs (the scene content is part of the run id), each once
    rows1 = {r["run_id"]: r for r in read_rows(tmp_path / "out1")}
    rows2 = {r["run_id"]: r for r in read_rows(tmp_path / "out2")}
    changed = {rid for rid in rows2 if rid not in rows1}
    assert len(changed) == 2 and all(rows2[r]["scene"].endswith("thin_touching.xml") for r in changed)

    # prune keeping only the given (current) scenes removes exactly the stale thin_touching entry
    keep = rc.keep_hashes_for([toml], bundled=False)
    removed = rc.prune(store, set(keep))
    stale = before["thin_touching.xml"]
    assert {r.path.stem for r in removed} == stale and len(removed) == 2
    assert keys_by_scene(store)["thin_touching.xml"] == after["thin_touching.xml"] - stale


def cli():
    from shadowcheck.cli import main

    return main


def test_reference_cli_build_list_prune(tmp_path, scene_copies):
    ref = tmp_path / "ref"
    runner = CliRunner()
    toml = tmp_path / "s.toml"
    toml.write_text('scenes = ["scenes/spot_box_sphere.xml"]\nwidth = 64\nheight = 48\n[shadow]\nresolution = [256, 512]\n')
    r = runner.invoke(cli(), ["reference", "build", str(toml), "--reference", str(ref)])
    assert r.exit_code == 0, r.output
    assert "1 entries needed; truth: 1 rendered, 0 from the reference store" in r.output
    r = runner.invoke(cli(), ["reference", "build", str(toml), "--reference", str(ref)])
    assert r.exit_code == 0 and "truth: 0 rendered, 1 from the reference store" in r.output
    # a scene file: every sensor and light at the size asked
    r = runner.invoke(cli(), ["reference", "build", str(scene_copies / "thin_touching.xml"), "--width", "64",
                              "--height", "48", "--reference", str(ref)])
    assert r.exit_code == 0 and "truth: 1 rendered" in r.output, r.output
    r = runner.invoke(cli(), ["reference", "list", "--reference", str(ref), "--json"])
    assert r.exit_code == 0
    listed = json.loads(r.output)
    assert len(listed) == 2 and all(e["status"] == "ok" and e["size"] == "64x48" for e in listed)
    r = runner.invoke(cli(), ["reference", "list", "--reference", str(ref), "--verify"])
    assert r.exit_code == 0 and "2 entries" in r.output
    # the sweep only keeps spot_box_sphere's entry; a dry run removes nothing
    r = runner.invoke(cli(), ["reference", "prune", str(toml), "--no-bundled", "--dry-run", "--reference", str(ref)])
    assert r.exit_code == 0 and "would remove 1 entries" in r.output, r.output
    assert len(rc.list_entries(ReferenceStore(ref))) == 2
    r = runner.invoke(cli(), ["reference", "prune", "--reference", str(ref)])  # bundled scenes: both copies are identical
    assert r.exit_code == 0 and "removed 0 entries" in r.output, r.output
    r = runner.invoke(cli(), ["reference", "prune", str(toml), "--no-bundled", "--reference", str(ref)])
    assert r.exit_code == 0 and "removed 1 entries" in r.output
    assert [Path(e.meta["scene"]).name for e in rc.list_entries(ReferenceStore(ref))] == ["spot_box_sphere.xml"]


def test_reference_cli_bad_input(tmp_path):
    runner = CliRunner()
    r = runner.invoke(cli(), ["reference", "prune", "--no-bundled", "--reference", str(tmp_path)])
    assert r.exit_code == 2 and "name what to keep" in r.output
    r = runner.invoke(cli(), ["reference", "build", str(tmp_path / "none.toml"), "--reference", str(tmp_path)])
    assert r.exit_code == 2 and "none.toml: no such file" in r.output


def test_reference_build_takes_scene_parameters_and_search_paths(tmp_path):
    """`reference build SCENE -D name=value -a DIR`: the scene loads with them (its film width
    is $res), and without the -D its missing parameter is exit 2 in one line."""
    ref = tmp_path / "ref"
    runner = CliRunner()
    scene = str(Path(__file__).resolve().parents[2] / "scenes" / "real" / "params_spp_res.xml")
    r = runner.invoke(cli(), ["reference", "build", scene, "--reference", str(ref)])
    assert r.exit_code == 2 and "$res has no value" in r.output, r.output
    r = runner.invoke(cli(), ["reference", "build", scene, "-D", "res=64", "-D", "radius=0.3", "-a", str(tmp_path),
                              "--reference", str(ref)])
    assert r.exit_code == 0 and "truth: 1 rendered" in r.output, r.output
    (entry,) = rc.list_entries(ReferenceStore(ref))
    assert entry.describe()["size"].startswith("64x")
    toml = tmp_path / "s.toml"
    toml.write_text(f'scenes = ["{scene}"]\n')
    r = runner.invoke(cli(), ["reference", "build", str(toml), "-D", "res=64", "--reference", str(ref)])
    assert r.exit_code == 2 and "-D/-a apply to scene files only" in r.output
