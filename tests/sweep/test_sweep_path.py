"""Sweeps along camera paths (issue 19): a [path] section, one row per configuration with the path metrics."""

from __future__ import annotations

import json
from pathlib import Path

from cli_in_process import run as run_cli
from path_files import long_view_dolly_text, write_long_view_dolly

ROOT = Path(__file__).resolve().parents[2]
SWEEP = f"""scenes = ["{ROOT / 'scenes' / 'long_view.xml'}"]
width = 64
height = 48
[path]
path = "{{path}}"
method = "pssm"
resolution = 1024
fit = [{{{{ cascade_fit = "tight", snap_texels = false }}}}, {{{{ cascade_fit = "sphere", snap_texels = true }}}}]
"""


def test_a_path_sweep_writes_one_row_per_configuration_with_the_flicker(tmp_path):
    write_long_view_dolly(tmp_path, frames=4)
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(SWEEP.format(path="dolly.toml"))
    code, _, err = run_cli(["sweep", str(sweep), "--out", str(tmp_path / "out"), "--reference", str(tmp_path / "ref")])
    assert code == 0, err
    rows = [json.loads(line) for line in (tmp_path / "out" / "results.jsonl").read_text().splitlines()]
    assert [r["kind"] for r in rows] == ["path", "path"] and all(len(r["frames"]) == 4 for r in rows)
    by_fit = {r["config"]["cascade_fit"]: r for r in rows}
    tight, stable = (by_fit[k]["metrics"]["flicker_toggle_rate"] for k in ("tight", "sphere"))
    assert tight > 0.005 and 5 * stable <= tight
    assert all("--path" in r["command"] and "dolly.toml" in r["command"] for r in rows)
    # the report: a flicker-vs-error chart for the group, a table of the runs, each run's flip-book
    code, _, err = run_cli(["report", str(tmp_path / "out"), "-o", str(tmp_path / "rep")])
    assert code == 0, err
    index = (tmp_path / "rep" / "index.html").read_text()
    assert 'id="paths"' in index and "sphere fit" in index
    assert (tmp_path / "rep" / "plots" / "g0-flicker.png").is_file()
    from PIL import Image

    for r in rows:
        book = Image.open(tmp_path / "rep" / "runs" / r["run_id"] / "flipbook.png")
        assert book.n_frames == 4 and book.size == (3 * 64, 48)  # truth | raster | error, every frame
        assert "flipbook.png" in (tmp_path / "rep" / "runs" / r["run_id"] / "index.html").read_text()


def test_a_path_sweep_names_a_bad_path_file(tmp_path):
    bad = long_view_dolly_text(frames=4).replace("up = [0.0, 1.0, 0.0]", "up = [0, 0, 0]", 1)  # keyframe[0]
    (tmp_path / "dolly.toml").write_text(bad)
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(SWEEP.format(path="dolly.toml"))
    code, _, err = run_cli(["sweep", str(sweep), "--out", str(tmp_path / "out")])
    assert code == 2 and "dolly.toml: keyframe[0].up" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()


def test_a_path_sweep_leaves_out_lights_its_method_does_not_apply_to(tmp_path):
    """pssm along a path on a spot light is left out of the plan (counted), as [shadow] does: never a failed run."""
    write_long_view_dolly(tmp_path, frames=4)
    sweep = tmp_path / "sweep.toml"
    text = SWEEP.format(path="dolly.toml").replace(
        f'scenes = ["{ROOT / "scenes" / "long_view.xml"}"]',
        f'scenes = ["{ROOT / "scenes" / "long_view.xml"}", "{ROOT / "scenes" / "spot_box_sphere.xml"}"]')
    text = text.replace('fit = [{ cascade_fit = "tight", snap_texels = false }, '
                        '{ cascade_fit = "sphere", snap_texels = true }]', 'cascade_fit = "sphere"')
    assert "spot_box_sphere.xml" in text and 'cascade_fit = "sphere"\n' in text
    sweep.write_text(text)
    code, out, err = run_cli(["sweep", str(sweep), "--out", str(tmp_path / "out"), "--reference", str(tmp_path / "ref"),
                              "--no-images"])
    assert code == 0, err
    rows = [json.loads(line) for line in (tmp_path / "out" / "results.jsonl").read_text().splitlines()]
    assert [Path(r["scene"]).name for r in rows] == ["long_view.xml"]
    assert not (tmp_path / "out" / "errors.log").exists()
    assert "pssm" in out and "spot" in out  # the plan says what it left out
