"""Honest numbers (issue 12 items 7, 8, 11, 18): no score where nothing was compared,
seeds and LiSPSM's n as the schema allows them and as they were used, and a map method
run only where it applies to the light.

Scenes are small Mitsuba files written into tmp_path; every command gets a private
reference store (--reference / `reference = ...`), so the repository's store is never
touched.
"""

from __future__ import annotations

import json
import math
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

import cli_in_process

ROOT = Path(__file__).resolve().parents[2]
SPOT_SCENE = ROOT / "scenes" / "spot_box_sphere.xml"  # one spot light
SUN_SCENE = ROOT / "scenes" / "sun_box_sphere.xml"  # one directional light
POINT_SCENE = ROOT / "scenes" / "room_point.xml"  # one point light
AO_SCENE = ROOT / "scenes" / "ao_crease.xml"
SMALL = ("--width", "32", "--height", "24")
BIG_SEED = 2**63  # one past model.options.MAX_SEED
LARGEST_SEED = 2**63 - 1

# Accuracy metrics of each kind that must have no value when no pixel is evaluated.
SHADOW_SCORES = ("misclassified_fraction", "ssim", "visibility_mae", "aliasing_factor_max", "aliasing_factor_mean",
                 "aliasing_factor_p95")
SHADOW_COUNTS = ("evaluated_pixels", "false_lit", "false_shadow", "acne", "peter_panning", "aliasing")
AO_SCORES = ("ssim", "rmse", "mean_bias", "mae", "rmse_edges", "rmse_interior", "truth_mean", "raster_mean")


def _film(width: int, height: int) -> str:
    return (f'<film type="hdrfilm"><integer name="width" value="{width}"/>'
            f'<integer name="height" value="{height}"/></film>')


def _camera(origin: str, target: str, up: str = "0, 1, 0", width: int = 32, height: int = 24) -> str:
    return (f'<sensor type="perspective"><float name="fov" value="45"/><float name="near_clip" value="0.1"/>'
            f'<transform name="to_world"><lookat origin="{origin}" target="{target}" up="{up}"/></transform>'
            f"{_film(width, height)}</sensor>")


FLOOR = ('<shape type="rectangle"><transform name="to_world"><scale value="3"/><rotate x="1" angle="-90"/>'
         "</transform></shape>")
BOX = ('<shape type="cube"><transform name="to_world"><scale value="0.5"/><translate y="0.5"/></transform>'
       "</shape>")
SPOT = ('<emitter type="spot"><transform name="to_world"><lookat origin="0, 5, 0" target="0, 0, 0" up="0, 0, 1"/>'
        '</transform><float name="cutoff_angle" value="40"/></emitter>')
SUN_FROM_ABOVE = '<emitter type="directional"><vector name="direction" value="0.3, -1, 0.2"/></emitter>'

SCENES = {
    # the camera looks along +z, away from every shape (all at z in [-3, 3])
    "away": _camera("0, 1, 5", "0, 1, 10") + FLOOR + BOX + SPOT,
    # a closed box with a point light inside, seen from outside: every visible face looks away from the light
    "light_in_box": (_camera("4, 3, 5", "0, 0, 0") + '<shape type="cube"/>'
                     '<emitter type="point"><point name="position" value="0, 0, 0"/></emitter>'),
    # a sun shining upwards through the floor: the floor and the box's top and sides all face away from it
    "sun_below": (_camera("0, 4, 4", "0, 0, 0") + FLOOR + BOX
                  + '<emitter type="directional"><vector name="direction" value="0, 1, 0"/></emitter>'),
    # a 1x1 film looking straight down at a sunlit floor: one evaluated pixel, too small for SSIM
    "one_pixel": _camera("0, 3, 0", "0, 0, 0", up="0, 0, -1", width=1, height=1) + FLOOR + SUN_FROM_ABOVE,
    # a spot, a point and a directional light over a box (item 18's sweep over lights = "all")
    "three_lights": (_camera("4, 3, 5", "0, 0.3, 0", width=24, height=16) + FLOOR + BOX + SPOT + SUN_FROM_ABOVE
                     + '<emitter type="point"><point name="position" value="1, 2, 1"/></emitter>'),
}
UNEVALUATED = ("away", "light_in_box", "sun_below")


@pytest.fixture(autouse=True)
def private_default_store(tmp_path, monkeypatch):
    """A command that is not given a store uses this one, never the repository's."""
    monkeypatch.setenv("SHADOWCHECK_REFERENCE", str(tmp_path / "default-reference"))


@pytest.fixture
def scene(tmp_path):
    """scene(name) -> path of that scene of SCENES, written into tmp_path."""
    def write(name: str) -> Path:
        path = tmp_path / f"{name}.xml"
        path.write_text(f'<scene version="3.0.0">{SCENES[name]}</scene>')
        return path
    return write


def run(args) -> tuple[int, str, str]:
    """(exit code, stdout, stderr) of `shadowcheck ARGS` in this process (paths as str)."""
    return cli_in_process.run([str(a) for a in args])


def one_line_error(code: int, err: str, *fragments: str) -> str:
    """Exit 2 with exactly one line on stderr, no traceback, holding every fragment."""
    lines = [line for line in err.splitlines() if line.strip()]
    assert code == 2, (code, err)
    assert len(lines) == 1, err
    assert "Traceback" not in err
    for fragment in fragments:
        assert fragment in lines[0], lines[0]
    return lines[0]


def warnings_of(err: str) -> list[str]:
    return [line for line in err.splitlines() if line.startswith("shadowcheck: warning:")]


def store_entries(ref: Path) -> list[Path]:
    return sorted(ref.glob("*.npz")) if ref.is_dir() else []


def flat(text: str) -> str:
    """Terminal output with table borders and line breaks removed (rich folds long cells)."""
    return re.sub(r"\s+", " ", re.sub(r"[│┃|]", " ", text))


# ====================================================================== item 8: no pixel evaluated, no score


@pytest.mark.parametrize("name", UNEVALUATED)
def test_compare_with_no_evaluated_pixel_scores_null_and_warns(scene, tmp_path, name):
    """issue 12 item 8: a view where no pixel is evaluated (camera looking away, light inside a
    closed box, sun from below) was reported as perfect (misclassified 0, SSIM 1). Now its
    accuracy metrics are null, its counts 0, and compare warns (stderr and record["warnings"])."""
    out = tmp_path / "r.json"
    code, stdout, err = run(["compare", scene(name), "--json", out, "--reference", tmp_path / "ref"])
    assert code == 0, err
    record = json.loads(out.read_text())
    m = record["metrics"]
    assert all(m[k] is None for k in SHADOW_SCORES), m
    assert all(m[k] == 0 for k in SHADOW_COUNTS), m
    said = warnings_of(err)
    assert len(said) == 1 and "no pixel evaluated" in said[0], err
    assert record["warnings"] and "no pixel evaluated" in record["warnings"][0]
    if name == "light_in_box":  # the warning says why: every covered pixel faces away from the light
        assert "facing away" in said[0], said[0]
    if name == "away":
        assert "sees no geometry" in said[0], said[0]
        # no covered pixel: no depth was compared either
        assert record["alignment"]["depth_rel_error_max"] is None
    assert "n/a" in stdout  # the printed table shows no score, not 0 or 1


def test_one_pixel_film_has_no_ssim_but_its_other_metrics(scene, tmp_path):
    """issue 12 item 8: a 1x1 film scored SSIM 1 (a plain equality score below the 11-pixel
    window). SSIM is undefined there: null with the reason; the pixel itself is still measured."""
    out = tmp_path / "r.json"
    code, _, err = run(["compare", scene("one_pixel"), "--json", out, "--reference", tmp_path / "ref"])
    assert code == 0, err
    record = json.loads(out.read_text())
    assert record["width"] == record["height"] == 1
    assert record["metrics"]["evaluated_pixels"] == 1  # the floor under the sun, seen by both renderers
    assert record["metrics"]["misclassified_fraction"] in (0.0, 1.0)
    assert record["metrics"]["ssim"] is None
    said = warnings_of(err)
    assert len(said) == 1 and "smaller than SSIM's 11-pixel window" in said[0], err
    assert record["warnings"] == [said[0].removeprefix("shadowcheck: warning: ")]


def test_ssim_of_images_smaller_than_its_window_is_nan():
    """issue 12 item 8: metrics.ssim returned the fraction of equal pixels for images smaller
    than the Gaussian window (1.0 for identical 1x1 images); it is nan now, and 11x11 is measured."""
    import numpy as np

    from shadowcheck.metrics.ssim import SSIM_WINDOW, ssim, ssim_undefined

    assert SSIM_WINDOW == 11
    for h, w in ((1, 1), (10, 40), (40, 10)):
        a = np.zeros((h, w))
        assert math.isnan(ssim(a, a)), (h, w)
        assert ssim_undefined(w, h)
    a = np.linspace(0, 1, 121).reshape(11, 11)
    assert ssim(a, a) == pytest.approx(1.0) and ssim_undefined(11, 11) is None


def test_ao_with_no_evaluated_pixel_scores_null_and_warns(scene, tmp_path):
    """issue 12 item 8: `ao` on a view that sees no geometry gave SSIM 1. Now ssim, rmse, mean_bias
    ... are null, the counts 0, with a one-line warning (stderr and record["warnings"])."""
    out = tmp_path / "ao.json"
    code, _, err = run(["ao", scene("away"), "--samples", "4", "--truth-samples", "4", "--json", out,
                        "--reference", tmp_path / "ref"])
    assert code == 0, err
    record = json.loads(out.read_text())
    m = record["metrics"]
    assert all(m[k] is None for k in AO_SCORES), m
    assert m["evaluated_pixels"] == m["edge_pixels"] == m["interior_pixels"] == 0
    said = warnings_of(err)
    assert len(said) == 1 and "no pixel evaluated" in said[0], err
    assert record["warnings"] == [said[0].removeprefix("shadowcheck: warning: ")]


def test_check_fails_every_threshold_on_a_metric_with_no_value(scene, tmp_path):
    """issue 12 item 8: `check` passed `ssim >= 0.99` on a view with no evaluated pixel. Every
    threshold on a metric measured over evaluated pixels fails now, a count such as `acne == 0`
    too, and the output says why ("no evaluated pixels"; SSIM's window on a 1x1 film); a metric
    over all pixels (alignment.mismatch_fraction) is still judged on its value."""
    away, one = scene("away"), scene("one_pixel")
    config = tmp_path / "shadowcheck.toml"
    config.write_text(f'''reference = "ref"
[[check]]
name = "away"
scene = "{away}"
thresholds = ["ssim >= 0.99", "misclassified_fraction <= 0.01", "acne == 0", "alignment.mismatch_fraction <= 0.001"]

[[check]]
name = "away-ao"
kind = "ao"
scene = "{away}"
config = {{ samples = 4, truth_samples = 4 }}
thresholds = ["ssim >= 0.5", "rmse <= 0.2"]

[[check]]
name = "one-pixel"
scene = "{one}"
thresholds = ["ssim >= 0.5", "misclassified_fraction <= 1"]
''')
    junit = tmp_path / "junit.xml"
    code, stdout, err = run(["check", "--config", config, "--junit", junit])
    assert code == 1, (stdout, err)
    cases = {(c.get("classname").removeprefix("shadowcheck."), c.get("name")): c.find("failure") is None
             for c in ET.parse(junit).getroot().iter("testcase")}
    assert cases == {
        ("away", "ssim >= 0.99"): False,
        ("away", "misclassified_fraction <= 0.01"): False,
        ("away", "acne == 0"): False,
        ("away", "alignment.mismatch_fraction <= 0.001"): True,
        ("away-ao", "ssim >= 0.5"): False,
        ("away-ao", "rmse <= 0.2"): False,
        ("one-pixel", "ssim >= 0.5"): False,
        ("one-pixel", "misclassified_fraction <= 1"): True,
    }
    text = flat(stdout)  # the table's cells fold, so only the start of a long note is asserted
    assert "0 (no evaluated pixels)" in text and "n/a (no evaluated pixels)" in text, stdout
    assert "n/a (undefined: the 1x1 film is smaller" in text, stdout


def test_gate_fails_old_rows_that_recorded_a_perfect_score_for_nothing():
    """issue 12 item 8: a record written before the fix says misclassified 0 and SSIM 1 with 0
    evaluated pixels; the gate reads evaluated_pixels and fails the thresholds all the same."""
    from shadowcheck.check.gate import evaluate, parse_threshold
    from shadowcheck.check.model import CheckSpec

    texts = ["ssim >= 0.99", "misclassified_fraction <= 0.01", "acne == 0", "evaluated_pixels >= 0"]
    spec = CheckSpec(0, "old", "shadow", Path("s.xml"), "s.xml", 0, 0, 32, 24, {},
                     [parse_threshold(t, "x") for t in texts])
    record = {"width": 32, "height": 24, "metrics": {"evaluated_pixels": 0, "misclassified_fraction": 0.0,
                                                     "ssim": 1.0, "acne": 0}}
    outcomes = evaluate(spec, record)
    assert [o.passed for o in outcomes] == [False, False, False, True]
    assert [o.note for o in outcomes[:3]] == ["no evaluated pixels"] * 3


def _row(run_id, ms, evaluated, misclassified, ssim):
    return {"run_id": run_id, "kind": "shadow", "scene": "s.xml", "scene_hash": "h", "sensor": 0, "light": 0,
            "width": 32, "height": 24, "config": {"method": "uniform", "resolution": 512},
            "metrics": {"evaluated_pixels": evaluated, "misclassified_fraction": misclassified, "ssim": ssim,
                        "acne": 0, "peter_panning": 0, "aliasing": 0},
            "timing": {"raster_s": ms / 1e3, "timer": "wall", "device": "cpu"}}


MIXED = [_row("slow-good", 4.0, 100, 0.05, 0.95), _row("fast-bad", 2.0, 100, 0.10, 0.90),
         _row("blind-old", 1.0, 0, 0.0, 1.0),  # an old row: fastest and "perfect" on nothing
         _row("blind-new", 0.5, 0, None, None)]


def test_pareto_fronts_leave_out_runs_that_evaluated_nothing():
    """issue 12 item 8: the sweep put a run with no evaluated pixel on the Pareto front (its
    error read 0); such runs are never on a front now, and the others' fronts are unchanged."""
    from shadowcheck.sweep import pareto

    rows = pareto.mark([dict(r) for r in MIXED])
    marks = {r["run_id"]: r["pareto"] for r in rows}
    assert marks["slow-good"] == marks["fast-bad"] == {"time_vs_misclassified": True, "time_vs_ssim": True}
    for blind in ("blind-old", "blind-new"):
        assert not any(marks[blind].values()), marks[blind]


def test_report_best_per_budget_and_pareto_leave_out_runs_that_evaluated_nothing():
    """issue 12 item 8: the report named a run with no evaluated pixel "best" at every time
    budget and put it on its Pareto chart; now it is left out of both and listed as unevaluated."""
    from shadowcheck.report.viewmodel import build_view

    view = build_view([dict(r) for r in MIXED])
    (group,) = view["groups"]
    assert {b["run_id"] for b in group["budgets"]} == {"slow-good", "fast-bad"}
    assert {f["run_id"] for f in group["front"]} == {"slow-good", "fast-bad"}
    (chart,) = [p for p in group["plots"] if p["kind"] == "pareto"]
    assert {p["id"] for p in chart["points"]} == {"slow-good", "fast-bad"}
    assert sorted(group["unevaluated"]) == ["blind-new", "blind-old"]
    pareto_column = {r["run_id"]: r["pareto"] for r in view["rows"]}
    assert not pareto_column["blind-old"] and not pareto_column["blind-new"]


def test_sweep_and_report_on_views_that_evaluate_nothing(scene, tmp_path):
    """issue 12 item 8: end to end, a sweep over views with no evaluated pixel: its rows have
    null scores and no Pareto mark, it warns, its summary says so, and the report names no best."""
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(f'scenes = ["{scene("away")}", "{scene("sun_below")}"]\n[shadow]\nresolution = [256, 512]\n')
    out, ref = tmp_path / "out", tmp_path / "ref"
    code, stdout, err = run(["sweep", sweep, "--out", out, "--reference", ref, "--no-images"])
    assert code == 0, (stdout, err)
    rows = [json.loads(line) for line in (out / "results.jsonl").read_text().splitlines()]
    assert len(rows) == 4
    for row in rows:
        assert row["metrics"]["misclassified_fraction"] is None and row["metrics"]["ssim"] is None
        assert not any(row["pareto"].values()), row["pareto"]
        assert "no pixel evaluated" in row["warnings"][0]
    text = flat(stdout)
    assert "warning:" in text and "no pixel evaluated" in text
    assert "2 evaluated no pixel: no score" in text, stdout
    report = tmp_path / "report"
    code, _, err = run(["report", out, "-o", report])
    assert code == 0, err
    model = json.loads((report / "report.json").read_text())
    assert len(model["groups"]) == 2
    for group in model["groups"]:
        assert group["budgets"] == [] and group["front"] == [] and len(group["unevaluated"]) == 2


# ====================================================================== item 7: seeds


def test_ao_seed_out_of_range_is_bad_input(tmp_path):
    """issue 12 item 7: `ao --seed 2**63` raised OverflowError (a traceback); exit 2, one line."""
    code, _, err = run(["ao", AO_SCENE, "--seed", str(BIG_SEED), "--reference", tmp_path / "ref"])
    one_line_error(code, err, "--seed", str(BIG_SEED))


def test_truth_ao_seed_out_of_range_is_bad_input(tmp_path):
    """issue 12 item 7: `truth --ao-seed 2**63` raised OverflowError; exit 2, one line, nothing written."""
    out = tmp_path / "t.npz"
    code, _, err = run(["truth", AO_SCENE, "--ao-radius", "0.5", "--ao-seed", str(BIG_SEED), "--out", out,
                        "--reference", tmp_path / "ref"])
    one_line_error(code, err, "--ao-seed", str(BIG_SEED))
    assert not out.exists()


def test_sweep_ao_seed_out_of_range_is_bad_input(tmp_path):
    """issue 12 item 7: an [ao] seed of 2**63 in a sweep counted as a failed run (exit 1); it is
    bad input now (exit 2, one line naming the file and key) and no results folder is made."""
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(f'scenes = ["{AO_SCENE}"]\nwidth = 16\nheight = 12\n[ao]\nseed = {BIG_SEED}\n')
    out = tmp_path / "out"
    code, _, err = run(["sweep", sweep, "--out", out, "--reference", tmp_path / "ref"])
    one_line_error(code, err, str(sweep), "[ao]", "seed")
    assert not out.exists()


def test_check_ao_seed_out_of_range_is_bad_input(tmp_path):
    """issue 12 item 7: an ao check with config seed 2**63 counted as a failed check (exit 1);
    bad input now (exit 2, one line naming the file and the check's config)."""
    config = tmp_path / "shadowcheck.toml"
    config.write_text(f'reference = "ref"\n[[check]]\nkind = "ao"\nscene = "{AO_SCENE}"\n'
                      f'config = {{ seed = {BIG_SEED} }}\nthresholds = ["ssim >= 0.1"]\n')
    code, _, err = run(["check", "--config", config])
    one_line_error(code, err, str(config), "check[0].config", "seed")
    assert not (tmp_path / "ref").exists()


def test_largest_seed_runs_end_to_end_and_is_recorded_exactly(tmp_path):
    """issue 12 item 7: the largest valid seed, 2**63 - 1, through the whole AO truth path: traced,
    stored, read back from the store, and recorded exactly both times (a truth file keeps the
    seed as a float64, which read back as 2**63: out of range, and not the seed used)."""
    ref = tmp_path / "ref"
    records = []
    for k in range(2):
        out = tmp_path / f"ao{k}.json"
        code, _, err = run(["ao", AO_SCENE, "--width", "16", "--height", "12", "--samples", "4",
                            "--truth-samples", "4", "--seed", str(LARGEST_SEED), "--json", out, "--reference", ref])
        assert code == 0, err
        records.append(json.loads(out.read_text()))
    assert [r["timing"]["truth_cached"] for r in records] == [False, True]
    for r in records:
        assert r["config"]["seed"] == r["truth"]["seed"] == LARGEST_SEED
    assert records[0]["metrics"] == records[1]["metrics"]
    npz = tmp_path / "t.npz"
    code, _, err = run(["truth", AO_SCENE, "--width", "16", "--height", "12", "--ao-radius", "0.5",
                        "--ao-samples", "4", "--ao-seed", str(LARGEST_SEED), "--out", npz, "--no-cache",
                        "--reference", ref])
    assert code == 0 and npz.is_file(), err


# ====================================================================== item 11: LiSPSM's n


@pytest.mark.parametrize("value", ["inf", "-inf", "nan"])
def test_lispsm_n_not_finite_is_bad_input_on_the_command_line(tmp_path, value):
    """issue 12 item 11: `--lispsm-n inf` was accepted, changed the result and was recorded as null."""
    out = tmp_path / "r.json"
    code, _, err = run(["compare", SUN_SCENE, "--method", "lispsm", "--lispsm-n", value, *SMALL, "--json", out,
                        "--reference", tmp_path / "ref"])
    one_line_error(code, err, "--lispsm-n")
    assert not out.exists() and not store_entries(tmp_path / "ref")


@pytest.mark.parametrize("value", ["inf", "nan"])
def test_lispsm_n_not_finite_is_bad_input_in_sweep_and_check_files(tmp_path, value):
    """issue 12 item 11: the same non-finite n from TOML (a sweep's [shadow], a check's config)."""
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(f'scenes = ["{SUN_SCENE}"]\n[shadow]\nmethod = "lispsm"\nlispsm_n = {value}\n')
    code, _, err = run(["sweep", sweep, "--out", tmp_path / "out", "--reference", tmp_path / "ref"])
    one_line_error(code, err, str(sweep), "lispsm_n")
    assert not (tmp_path / "out").exists()
    config = tmp_path / "shadowcheck.toml"
    config.write_text(f'reference = "ref"\n[[check]]\nscene = "{SUN_SCENE}"\n'
                      f'config = {{ method = "lispsm", lispsm_n = {value} }}\nthresholds = ["ssim >= 0.1"]\n')
    code, _, err = run(["check", "--config", config])
    one_line_error(code, err, str(config), "lispsm_n")


def test_record_says_which_n_lispsm_used(tmp_path):
    """issue 12 item 11: the record's config keeps the option as given (lispsm_n null = LiSPSM's
    optimum) and `shadow_maps.params` says which n was used: the optimum, or the override."""
    used = {}
    for given in (None, 3.0):
        out = tmp_path / f"r{given}.json"
        extra = [] if given is None else ["--lispsm-n", str(given)]
        code, _, err = run(["compare", SUN_SCENE, "--method", "lispsm", *extra, *SMALL, "--resolution", "256",
                            "--json", out, "--reference", tmp_path / "ref"])
        assert code == 0, err
        record = json.loads(out.read_text())
        assert record["config"]["lispsm_n"] == given
        maps = record["shadow_maps"]
        assert maps["method"] == "lispsm" and maps["count"] == 1
        used[given] = maps["params"][0]
    assert math.isfinite(used[None]["n"]) and used[None]["n"] == pytest.approx(used[None]["n_opt"])
    assert used[3.0]["n"] == pytest.approx(3.0) and used[3.0]["n_opt"] == pytest.approx(used[None]["n_opt"])


# ====================================================================== item 18: method applicability


@pytest.mark.parametrize("scene_path, method, kind, takes", [
    (SPOT_SCENE, "pssm", "spot", "uniform or lispsm"),
    (SPOT_SCENE, "lispsm-pssm", "spot", "uniform or lispsm"),
    (POINT_SCENE, "pssm", "point", "uniform (which draws the cube maps)"),
    (POINT_SCENE, "lispsm", "point", "uniform (which draws the cube maps)"),
])
def test_compare_refuses_a_method_that_does_not_apply_before_tracing(tmp_path, scene_path, method, kind, takes):
    """issue 12 item 18: a spot light with --method pssm failed at run time, and a point light with
    --method pssm silently drew a cube map recorded as "pssm". Both are refused when the run is
    planned: exit 2, one line saying what the light takes, nothing traced or written."""
    out, ref = tmp_path / "r.json", tmp_path / "ref"
    code, _, err = run(["compare", scene_path, "--method", method, *SMALL, "--json", out, "--reference", ref])
    one_line_error(code, err, f"--method {method}", f"a {kind} light", f"{kind} lights take {takes}")
    assert not out.exists() and not store_entries(ref)


def test_point_light_run_is_recorded_as_the_maps_it_drew(tmp_path):
    """issue 12 item 18: a point light's run (the default `uniform`: the light's default maps)
    records config.method "uniform" and shadow_maps.method "cube" (six faces): never a name it did
    not run."""
    out = tmp_path / "r.json"
    code, stdout, err = run(["compare", POINT_SCENE, *SMALL, "--resolution", "256", "--json", out,
                             "--reference", tmp_path / "ref"])
    assert code == 0, err
    record = json.loads(out.read_text())
    assert record["light_type"] == "point"
    assert record["config"]["method"] == "uniform"
    maps = dict(record["shadow_maps"])
    assert len(maps.pop("texel_utilisation")) == 6  # issue 19: one utilisation per face, beside the error
    assert maps == {"method": "cube", "count": 6}
    assert "uniform (cube maps)" in stdout


def test_sweep_leaves_out_combinations_whose_method_does_not_apply(scene, tmp_path):
    """issue 12 item 18: a sweep over lights = "all" with pssm counted every spot-light run as a
    failed run ("rerun the sweep to retry them"). Now planning leaves those combinations out and
    says how many and why: no failed run, no errors.log, exit 0, only applicable rows."""
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(f'scenes = ["{scene("three_lights")}"]\nlights = "all"\n'
                     '[shadow]\nmethod = ["uniform", "lispsm", "pssm"]\nresolution = 256\n')
    out = tmp_path / "out"
    code, stdout, err = run(["sweep", sweep, "--out", out, "--reference", tmp_path / "ref", "--no-images"])
    assert code == 0, (stdout, err)
    rows = [json.loads(line) for line in (out / "results.jsonl").read_text().splitlines()]
    ran = sorted((r["light_type"], r["config"]["method"], r["shadow_maps"]["method"]) for r in rows)
    assert ran == [("directional", "lispsm", "lispsm"), ("directional", "pssm", "pssm"),
                   ("directional", "uniform", "uniform"), ("point", "uniform", "cube"),
                   ("spot", "lispsm", "lispsm"), ("spot", "uniform", "uniform")]
    text = flat(stdout)
    assert "left out 3 combinations whose method does not apply to their light" in text, stdout
    assert "method lispsm with a point light: 1" in text and "method pssm with a spot light: 1" in text
    assert "0 failed" in text and "rerun" not in text.lower()
    assert not (out / "errors.log").exists()


def test_sweep_with_no_applicable_combination_is_bad_input(tmp_path):
    """issue 12 item 18: a sweep whose every combination is left out has nothing to run: exit 2,
    one line naming the sweep file, and no results folder."""
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(f'scenes = ["{SPOT_SCENE}"]\n[shadow]\nmethod = "pssm"\n')
    out = tmp_path / "out"
    code, _, err = run(["sweep", sweep, "--out", out, "--reference", tmp_path / "ref"])
    one_line_error(code, err, str(sweep), "nothing to run", "method pssm with a spot light: 1")
    assert not out.exists()


def test_check_refuses_a_check_whose_method_does_not_apply(tmp_path):
    """issue 12 item 18: a check of a spot light with method pssm is refused (exit 2, one line
    naming the file and the check), before its truth is traced."""
    config = tmp_path / "shadowcheck.toml"
    config.write_text(f'reference = "ref"\n[[check]]\nname = "spot-cascades"\nscene = "{SPOT_SCENE}"\n'
                      'config = { method = "pssm" }\nthresholds = ["ssim >= 0.1"]\n')
    junit = tmp_path / "junit.xml"
    code, _, err = run(["check", "--config", config, "--junit", junit])
    one_line_error(code, err, str(config), "spot-cascades", "method pssm", "spot lights take uniform or lispsm")
    assert not store_entries(tmp_path / "ref")
