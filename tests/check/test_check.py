"""`shadowcheck check`: the thresholds schema, pass/fail/bad-config exit codes, JUnit and Markdown.

Parsing and reporting are tested with a stand-in runner (made-up records); the
end-to-end tests run the real comparisons of the bundled shadowcheck.toml
against the committed reference store (skipped only where the renderers are
not importable).
"""

from __future__ import annotations

import json
import math
import re
import shutil
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

import cli_in_process

from shadowcheck.check import gate as ck
from shadowcheck.errors import InputError

ROOT = Path(__file__).resolve().parents[2]
BUNDLED = ROOT / "shadowcheck.toml"
SCENE = "scenes/spot_box_sphere.xml"


def cli(args):
    """The CLI in-process: (exit code, stdout, stderr)."""
    return cli_in_process.run(args)


def write(tmp_path, text, name="shadowcheck.toml"):
    path = tmp_path / name
    path.write_text(text.replace("@ROOT@", ROOT.as_posix()))
    return path


GOOD = """
reference = "ref"
[defaults]
width = 64
height = 48
thresholds = ["alignment.mismatch_fraction <= 0.01"]

[[check]]
name = "spot-a"
scene = "@ROOT@/scenes/spot_box_sphere.xml"
config = { method = "uniform", resolution = 512, bias_constant = 2 }
thresholds = ["misclassified_fraction <= 0.01", "ssim >= 0.97", "acne == 0"]

[[check]]
scene = "@ROOT@/scenes/sun_box_sphere.xml"
light = 0
config = { method = "pssm", resolution = 256, cascades = 2 }
thresholds = ["misclassified_fraction < 0.05"]
"""


def fake_record(spec, **metrics):
    base = {"misclassified_fraction": 0.005, "ssim": 0.99, "acne": 0, "peter_panning": 3}
    base.update(metrics)
    return {
        "scene": str(spec.scene), "sensor": spec.sensor, "light": spec.light, "width": spec.width, "height": spec.height,
        "config": spec.config, "metrics": base, "alignment": {"mismatch_fraction": 0.0, "mismatched_pixels": 0},
        "timing": {"truth_s": 0.0, "truth_cached": True, "raster_s": 0.001},
    }


def fake_runner(overrides=None):
    overrides = overrides or {}

    def run(spec):
        return fake_record(spec, **overrides.get(spec.name, {})), None

    return run


# ---------------------------------------------------------------- schema


def test_good_config_parses_with_defaults_merged(tmp_path):
    cfg = ck.load_config(write(tmp_path, GOOD))
    assert [c.name for c in cfg.checks] == ["spot-a", "sun_box_sphere-s0-l0-pssm-256"]
    a, b = cfg.checks
    assert (a.width, a.height, b.width, b.height) == (64, 48, 64, 48)
    assert a.config["bias_constant"] == 2.0 and isinstance(a.config["bias_constant"], float)
    assert b.config["cascades"] == 2
    assert [t.text for t in a.thresholds] == [
        "alignment.mismatch_fraction <= 0.01", "misclassified_fraction <= 0.01", "ssim >= 0.97", "acne == 0"]
    assert cfg.reference == tmp_path / "ref"


AO = """
[[check]]
kind = "ao"
scene = "@ROOT@/scenes/ao_crease.xml"
width = 64
height = 48
config = { method = "gtao", radius = 0.5, samples = 8, truth_samples = 32 }
thresholds = ["ssim >= 0.8", "rmse_edges <= 0.2", "truth.mean_stderr <= 0.02"]
"""


def test_ao_check_parses_with_truth_options(tmp_path):
    cfg = ck.load_config(write(tmp_path, AO))
    (c,) = cfg.checks
    assert c.kind == "ao" and c.name == "ao_crease-s0-ao-gtao-8"
    assert c.config["truth_samples"] == 32 and c.config["seed"] == 0 and c.config["blur"] == 2
    assert c.config["radius"] == 0.5 and isinstance(c.config["radius"], float)


@pytest.mark.parametrize("text, fragment", [
    (AO.replace('"ssim >= 0.8"', '"acne == 0"'), "unknown metric 'acne' for a ao check"),
    (AO.replace("samples = 8,", "samples = 8, resolution = 512,"), "unknown AO option(s): resolution"),
    (AO.replace('method = "gtao"', 'method = "hbao"'), "check[0].config: method hbao: unknown method"),
    (AO.replace("truth_samples = 32", "truth_samples = 0"), "check[0].config: truth_samples 0: must be an integer in [1, 65536]"),
    (AO.replace('kind = "ao"', 'kind = "pcss"'), "check[0].kind: 'pcss'"),
])
def test_bad_ao_config_is_exit_2(tmp_path, text, fragment):
    path = write(tmp_path, text)
    code, out, err = cli(["check", "--config", str(path)])
    assert code == 2 and fragment in err and err.count("\n") == 1, err


def test_pyproject_table_is_used_without_shadowcheck_toml(tmp_path):
    text = GOOD.replace("[defaults]", "[tool.shadowcheck.defaults]").replace("[[check]]", "[[tool.shadowcheck.check]]")
    text = text.replace('reference = "ref"', "")
    write(tmp_path, '[project]\nname = "x"\n' + text, name="pyproject.toml")
    cfg = ck.load_config(None, cwd=tmp_path)
    assert len(cfg.checks) == 2 and cfg.path.name == "pyproject.toml"


@pytest.mark.parametrize("text, fragment", [
    ("[[check]\nscene = 'x'", "malformed TOML"),
    (GOOD.replace('"ssim >= 0.97"', '"ssimm >= 0.97"'), "check[0].thresholds[1]: unknown metric 'ssimm'"),
    (GOOD.replace('"ssim >= 0.97"', '"ssim => 0.97"'), "unknown operator '=>'"),
    (GOOD.replace('"ssim >= 0.97"', '"ssim >= high"'), "'high' is not a number"),
    (GOOD.replace("spot_box_sphere.xml", "nope.xml"), "check[0].scene: "),
    (GOOD.replace('method = "pssm"', 'method = "cascaded"'), "check[1].config: method cascaded: unknown method"),
    (GOOD.replace("cascades = 2", "cascade = 2"), "check[1].config: unknown shadow-map option(s): cascade"),
    (GOOD.replace('name = "spot-a"', 'name = "spot-a"\nthreshold = []'), "check[0].threshold: unknown key"),
    (GOOD.replace("light = 0", "light = -1"), "check[1].light -1: must be an integer >= 0"),
    (GOOD.replace("width = 64", "width = '64'"), "check[0].width"),
    ('reference = "r"\n', "no [[check]] entries"),
    (GOOD.replace('name = "spot-a"', 'name = "a b"'), "check[0].name"),
    (GOOD.replace('thresholds = ["misclassified_fraction < 0.05"]', 'thresholds = "ssim > 1"'),
     "check[1].thresholds: must be a list"),
])
def test_bad_config_is_one_line_exit_2(tmp_path, text, fragment):
    path = write(tmp_path, text)
    with pytest.raises(InputError) as exc:
        ck.load_config(path)
    msg = str(exc.value)
    assert fragment in msg and "\n" not in msg
    assert str(path) in msg or "no such file" in msg
    code, out, err = cli(["check", "--config", str(path)])
    assert code == 2, (out, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("shadowcheck: error: ") and fragment in lines[0]
    assert "Traceback" not in err


def test_bad_config_is_noted_in_the_step_summary(tmp_path, monkeypatch):
    summary = tmp_path / "summary.md"
    monkeypatch.setenv("GITHUB_STEP_SUMMARY", str(summary))
    path = write(tmp_path, GOOD.replace('"acne == 0"', '"acne = 0"'))
    code, _, err = cli(["check", "--config", str(path)])
    assert code == 2 and "unknown operator '='" in err
    assert "bad input (exit 2)" in summary.read_text() and "unknown operator" in summary.read_text()


def test_report_of_the_checked_runs(tmp_path, monkeypatch):
    """--report without --out: the report is written and the temporary run folders go."""
    monkeypatch.delenv("GITHUB_STEP_SUMMARY", raising=False)
    import numpy as np

    from shadowcheck.pipeline import images

    def run(spec):
        def outputs(out_dir):
            out_dir.mkdir(parents=True, exist_ok=True)
            images.save_png(out_dir / "truth.png", np.zeros((8, 8, 3), np.uint8))
            images.save_png(out_dir / "raster.png", np.full((8, 8, 3), 255, np.uint8))
        return fake_record(spec), outputs

    rc = ck.check_main(write(tmp_path, GOOD), report_dir=tmp_path / "rep", runner=run)
    assert rc == 0
    page = (tmp_path / "rep" / "index.html").read_text()
    assert 'data-run="spot-a"' in page
    assert (tmp_path / "rep" / "runs" / "spot-a" / "truth.png").is_file()


def test_missing_config_file_is_exit_2(tmp_path):
    code, _, err = cli(["check", "--config", str(tmp_path / "none.toml")])
    assert code == 2 and "no such file" in err


@pytest.mark.parametrize("op, bound, value, passed, margin", [
    ("<=", 0.01, 0.004, True, 0.006), ("<=", 0.01, 0.01, True, 0.0), ("<", 0.01, 0.01, False, 0.0),
    (">=", 0.97, 0.99, True, 0.02), (">", 0.97, 0.96, False, -0.01), ("==", 0, 0, True, 0.0), ("==", 0, 3, False, -3.0),
])
def test_threshold_margin(op, bound, value, passed, margin):
    t = ck.parse_threshold(f"acne {op} {bound}", "x")
    ok, m = t.evaluate(value)
    assert ok is passed
    assert m == pytest.approx(margin, abs=1e-12)  # headroom by hand: bound - value for <=, value - bound for >=


def test_nan_metric_fails():
    ok, m = ck.parse_threshold("ssim >= 0.9", "x").evaluate(float("nan"))
    assert not ok and math.isnan(m)


# ---------------------------------------------------------------- running and reporting (stand-in runner)


def test_pass_and_fail_rows_named_in_junit_and_markdown(tmp_path, monkeypatch):
    summary = tmp_path / "step-summary.md"
    monkeypatch.setenv("GITHUB_STEP_SUMMARY", str(summary))
    junit, md = tmp_path / "junit.xml", tmp_path / "summary.md"
    monkeypatch.chdir(tmp_path)
    cfg = write(tmp_path, GOOD)
    rc = ck.check_main(cfg, junit, md, runner=fake_runner({"spot-a": {"acne": 7, "ssim": 0.9}}))
    assert rc == 1
    root = ET.parse(junit).getroot()
    suite = root.find("testsuite")
    assert suite.get("tests") == "6" and suite.get("failures") == "2" and suite.get("errors") == "0"
    failed = {(c.get("classname"), c.get("name")) for c in suite.iter("testcase") if c.find("failure") is not None}
    assert failed == {("shadowcheck.spot-a", "acne == 0"), ("shadowcheck.spot-a", "ssim >= 0.97")}
    msg = next(c.find("failure").get("message") for c in suite.iter("testcase") if c.get("name") == "acne == 0")
    assert "acne = 7" in msg and "margin -7" in msg
    text = md.read_text()
    assert "❌ failed" in text and "4/6 thresholds" in text and "`acne == 0`" in text
    assert "shadowcheck compare" in text  # the command reproducing the failure
    assert summary.read_text() == text + "\n"


def test_all_pass_exit_0(tmp_path, monkeypatch):
    monkeypatch.delenv("GITHUB_STEP_SUMMARY", raising=False)
    cfg = write(tmp_path, GOOD)
    assert ck.check_main(cfg, runner=fake_runner()) == 0


def test_a_crashing_check_is_an_error_not_a_pass(tmp_path, monkeypatch):
    monkeypatch.delenv("GITHUB_STEP_SUMMARY", raising=False)
    cfg = write(tmp_path, GOOD)

    def run(spec):
        if spec.name == "spot-a":
            raise RuntimeError("GL context lost")
        return fake_record(spec), None

    junit = tmp_path / "j.xml"
    assert ck.check_main(cfg, junit, runner=run) == 1
    suite = ET.parse(junit).getroot().find("testsuite")
    assert suite.get("errors") == "1"
    assert any(c.find("error") is not None and "GL context lost" in c.find("error").get("message")
               for c in suite.iter("testcase"))


def test_threshold_names_are_the_metric_table():
    """A threshold may name exactly the metrics of the one table (shadowcheck.metrics.names) for its
    kind: the keys of the record's "metrics" and the dotted paths (tests/metrics/test_names.py pins
    the table to real runs of each kind)."""
    from shadowcheck.metrics import names

    for kind in ("shadow", "ao"):
        assert set(ck.KNOWN_METRICS[kind]) == set(names.names(kind))
        assert {"alignment.mismatch_fraction", "alignment.mismatched_pixels", "timing.raster_s",
                "timing.truth_s"} <= set(ck.KNOWN_METRICS[kind])
    assert {"timing.ssao_s", "truth.mean_stderr", "truth.max_stderr"} <= set(ck.KNOWN_METRICS["ao"])
    assert "truth.mean_stderr" not in ck.KNOWN_METRICS["shadow"] and "acne" not in ck.KNOWN_METRICS["ao"]


def test_metric_names_match_the_metric_functions():
    """The table's keys are exactly what shadow_metrics / ao_metrics return (here on made-up buffers,
    without the renderers)."""
    import numpy as np

    from shadowcheck.metrics import names
    from shadowcheck.model.buffers import LIT, SHADOWED, GBuffer, LightTruth, ShadowRaster
    from shadowcheck.metrics.shadow import shadow_metrics
    from shadowcheck.model.scene import Light

    h, w = 4, 5
    gb = GBuffer(depth=np.ones((h, w), np.float32), position=np.zeros((h, w, 3), np.float32),
                 normal=np.tile(np.float32([0, 1, 0]), (h, w, 1)), shape_id=np.zeros((h, w), np.int32))
    z = np.zeros((h, w), np.float32)
    state = np.full((h, w), LIT, np.uint8)
    state[0] = SHADOWED
    raster = ShadowRaster(gbuffer=gb, visibility=z + 1, state=state, receiver_depth=z, occluder_depth=z,
                          occluder_shape=np.zeros((h, w), np.int32), texel=np.zeros((h, w, 2), np.float32),
                          map_index=np.zeros((h, w), np.int16), bias=z, depth_per_world=z, bias_world=z, texel_world=z)
    light = Light(index=0, name="sun", kind="directional", direction=np.array([0.0, -1.0, 0.0]))
    metrics, _ = shadow_metrics(gb, LightTruth(state=state, occluder_distance=z + np.inf), raster, light)
    from shadowcheck.metrics.map_use import MAP_USE_METRICS  # the record adds them beside (pipeline.shadow)

    assert set(metrics) | set(MAP_USE_METRICS) == set(names.names("shadow", dotted=False))

    from shadowcheck.metrics.ao import ao_metrics

    ao = np.full((h, w), 0.8, np.float32)
    metrics, _ = ao_metrics(ao, ao * 0.9, gb, raster_gb=gb, truth_stderr=ao * 0 + 0.01)
    assert set(metrics) == set(names.names("ao", dotted=False))


# ---------------------------------------------------------------- end to end: the bundled thresholds


@pytest.fixture(scope="module")
def bundled_run(tmp_path_factory):
    """The bundled gate, run once: its outputs and a private copy of the reference store."""
    tmp = tmp_path_factory.mktemp("bundled")
    ref = tmp / "reference"
    if (ROOT / "reference").is_dir():
        shutil.copytree(ROOT / "reference", ref)
    out, junit = tmp / "out", tmp / "junit.xml"
    import os

    old = os.getcwd()
    os.chdir(ROOT)
    try:
        code, stdout, stderr = cli(["check", "--config", str(BUNDLED), "--reference", str(ref), "--junit", str(junit),
                                    "--out", str(out)])
    finally:
        os.chdir(old)
    return {"code": code, "stdout": stdout, "stderr": stderr, "ref": ref, "out": out, "junit": junit}


@pytest.mark.slow
def test_bundled_thresholds_pass(bundled_run):
    assert bundled_run["code"] == 0, bundled_run["stdout"] + bundled_run["stderr"]
    suite = ET.parse(bundled_run["junit"]).getroot().find("testsuite")
    assert suite.get("failures") == "0" and suite.get("errors") == "0" and int(suite.get("tests")) >= 3
    rows = [json.loads(line) for line in (bundled_run["out"] / "results.jsonl").read_text().splitlines()]
    assert rows and all(r["check"]["passed"] for r in rows)
    for r in rows:
        assert (bundled_run["out"] / "runs" / r["run_id"] / ("ao_truth.png" if r["kind"] == "ao" else "truth.png")).exists()
        assert (bundled_run["out"] / "runs" / r["run_id"] / "index.html").exists()


@pytest.mark.slow
def test_bundled_references_are_used(bundled_run):
    """Nothing changed, so no truth was traced: every run read the committed store."""
    rows = [json.loads(line) for line in (bundled_run["out"] / "results.jsonl").read_text().splitlines()]
    not_cached = [r["run_id"] for r in rows if not r["timing"]["truth_cached"]]
    assert not not_cached, f"truth traced for {not_cached}: run `shadowcheck reference build` and commit reference/"


@pytest.mark.slow
def test_tightened_threshold_fails_naming_the_row(bundled_run, tmp_path, monkeypatch):
    """Bounds just past the measured values (a shadow and an AO check) fail exactly those rows."""
    import tomllib

    monkeypatch.delenv("GITHUB_STEP_SUMMARY", raising=False)
    rows = {json.loads(line)["run_id"]: json.loads(line)
            for line in (bundled_run["out"] / "results.jsonl").read_text().splitlines()}
    data = tomllib.loads(BUNDLED.read_text())
    defaults = data.get("defaults", {})
    shadow = [c for c in data["check"] if c.get("kind", "shadow") == "shadow"]
    ao = [c for c in data["check"] if c.get("kind") == "ao"]
    victim = next(c for c in shadow if rows[c["name"]]["metrics"]["misclassified_fraction"] > 0)
    other = next(c for c in shadow if c["name"] != victim["name"])
    m = rows[victim["name"]]["metrics"]
    extra = {victim["name"]: [f"misclassified_fraction <= {m['misclassified_fraction'] * 0.5!r}", f"ssim > {m['ssim']!r}"],
             other["name"]: []}
    chosen = [victim, other]
    if ao:
        chosen.append(ao[0])
        extra[ao[0]["name"]] = [f"rmse < {rows[ao[0]['name']]['metrics']['rmse']!r}"]
    lines = [f'reference = "{bundled_run["ref"].as_posix()}"']
    for c in chosen:
        cfg = ", ".join(f"{k} = {json.dumps(v)}" for k, v in c.get("config", {}).items())
        lines += ["[[check]]", f'name = "{c["name"]}"', f'kind = "{c.get("kind", "shadow")}"',
                  f'scene = "{(ROOT / c["scene"]).as_posix()}"', f"sensor = {c.get('sensor', 0)}",
                  f"light = {c.get('light', 0)}", f"width = {c.get('width', defaults.get('width'))}",
                  f"height = {c.get('height', defaults.get('height'))}", f"config = {{ {cfg} }}",
                  f"thresholds = {json.dumps(list(c['thresholds']) + extra[c['name']])}"]
    path = tmp_path / "tight.toml"
    path.write_text("\n".join(lines) + "\n")
    junit = tmp_path / "junit.xml"
    monkeypatch.chdir(ROOT)
    code, out, err = cli(["check", "--config", str(path), "--junit", str(junit)])
    assert code == 1, out + err
    suite = ET.parse(junit).getroot().find("testsuite")
    failed = {(c.get("classname"), c.get("name")) for c in suite.iter("testcase") if c.find("failure") is not None}
    assert failed == {(f"shadowcheck.{name}", t) for name, ts in extra.items() for t in ts}
    assert f"failed: {victim['name']}" in out and f"failed: {other['name']}" not in out


def test_the_example_in_docs_ci_md_parses(tmp_path):
    """docs/ci.md's thresholds example is a valid file (scenes made absolute)."""
    text = (ROOT / "docs" / "ci.md").read_text()
    block = re.search(r"```toml\n(.*?)```", text, flags=re.S).group(1)
    block = block.replace('"scenes/', f'"{ROOT.as_posix()}/scenes/')
    cfg = ck.load_config(write(tmp_path, block))
    assert [c.kind for c in cfg.checks] == ["shadow", "ao"]
    assert cfg.checks[0].thresholds[0].text == "alignment.mismatch_fraction <= 0.001"
    assert cfg.checks[0].config["resolution"] == 1024 and cfg.checks[1].config["truth_samples"] == 64
