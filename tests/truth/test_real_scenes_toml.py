"""-D / -a in sweep and check TOML files (issue 15 item 1): `defines = {spp = 16}` and
`search_path = ["..."]` at the top / in [defaults] and per scene entry / check, folders
relative to the file; the runs load the scene with them, rows and records carry them and the
reproducing commands repeat them."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from cli_in_process import run
from shadowcheck.errors import InputError
from shadowcheck.model.scene_params import SceneParams
from shadowcheck.sweep.sweep_file import load_sweep

REAL = Path(__file__).resolve().parents[2] / "scenes" / "real"
COMMON = REAL / "common"


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def test_sweep_defines_and_search_path_merge_over_the_top_level(tmp_path):
    (tmp_path / "extra").mkdir()
    toml = _write(tmp_path / "s.toml", f"""
defines = {{ res = 64, spp = 4, gamma = 2.2, fast = true }}
search_path = ["extra"]
scenes = ["{REAL / 'params_spp_res.xml'}",
          {{ path = "{REAL / 'curves.xml'}", defines = {{ res = 32 }}, search_path = ["{COMMON}"] }}]
[shadow]
""")
    sweep = load_sweep(toml)
    first, second = sweep.scenes
    extra = str(tmp_path / "extra")  # relative to the TOML file's folder
    # TOML numbers and booleans as Mitsuba's parser reads a -D value
    assert first.params == SceneParams((("fast", "true"), ("gamma", "2.2"), ("res", "64"), ("spp", "4")), (extra,))
    assert second.params == SceneParams((("fast", "true"), ("gamma", "2.2"), ("res", "32"), ("spp", "4")),
                                        (str(COMMON), extra))


@pytest.mark.parametrize("line, fragment", [
    ("defines = 3", "s.toml: defines: must be a table"),
    ("defines = { res = [1] }", "s.toml: defines.res: must be a string, number or boolean"),
    ('defines = { "2x" = 1 }', "'2x' is not a parameter name"),
    ('search_path = ["nowhere"]', "s.toml: search_path: nowhere: no such folder"),
    ("search_path = [1]", "s.toml: search_path: must be a list of folder paths"),
])
def test_bad_sweep_keys_are_one_line(tmp_path, line, fragment):
    toml = _write(tmp_path / "s.toml", f'{line}\nscenes = ["{REAL / "instances.xml"}"]\n[shadow]\n')
    with pytest.raises(InputError) as exc:
        load_sweep(toml)
    assert fragment in str(exc.value) and "\n" not in str(exc.value)


def test_a_sweep_runs_a_parameterised_scene_and_its_rows_reproduce(tmp_path):
    toml = _write(tmp_path / "s.toml", f"""
scenes = [{{ path = "{REAL / 'params_spp_res.xml'}", defines = {{ res = 48 }} }}]
width = 48
height = 36
[shadow]
resolution = 256
""")
    code, out, err = run(["sweep", str(toml), "--out", str(tmp_path / "out"), "--reference", str(tmp_path / "ref")])
    assert code == 0, err
    rows = [json.loads(line) for line in (tmp_path / "out" / "results.jsonl").read_text().splitlines()]
    assert len(rows) == 1
    row = rows[0]
    assert row["scene_defines"] == {"res": "48"}
    assert " -D res=48 " in row["command"]
    # the row's command, run as it stands, gives the same scene (hash) and the same numbers
    words = row["command"].split()[1:] + ["--reference", str(tmp_path / "ref"), "--json", str(tmp_path / "again.json")]
    code, _, err = run(words)
    assert code == 0, err
    again = json.loads((tmp_path / "again.json").read_text())
    assert again["scene_hash"] == row["scene_hash"]
    assert again["metrics"]["misclassified_fraction"] == row["metrics"]["misclassified_fraction"]
    # `reference prune s.toml` keeps the entries of the scene as the sweep loads it (with its -D)
    from shadowcheck.sweep.store_maintenance import keep_hashes_for

    assert row["scene_hash"] in keep_hashes_for([toml], bundled=False)


def test_check_defines_from_defaults_and_per_check(tmp_path):
    from shadowcheck.check.gate import command_for, load_config

    cfg = _write(tmp_path / "shadowcheck.toml", f"""
[defaults]
width = 48
height = 36
defines = {{ res = 48, spp = 2 }}
thresholds = ["alignment.mismatch_fraction <= 0.001"]

[[check]]
name = "params"
scene = "{REAL / 'params_spp_res.xml'}"
defines = {{ radius = 0.3 }}
config = {{ resolution = 256 }}

[[check]]
name = "hair"
scene = "{REAL / 'curves.xml'}"
search_path = ["{COMMON}"]
config = {{ resolution = 256 }}
""")
    checks = load_config(cfg).checks
    assert checks[0].params == SceneParams((("radius", "0.3"), ("res", "48"), ("spp", "2")), ())
    assert checks[1].params.search_path == (str(COMMON),)
    assert "-D radius=0.3 -D res=48 -D spp=2" in command_for(checks[0], None, None)
    code, out, err = run(["check", "--config", str(cfg), "--reference", str(tmp_path / "ref")])
    assert code == 0, out + err
    assert "2/2 thresholds passed in 2 checks" in out, out


def test_bad_check_keys_are_one_line(tmp_path):
    from shadowcheck.check.gate import load_config

    cfg = _write(tmp_path / "shadowcheck.toml", f"""
[[check]]
scene = "{REAL / 'instances.xml'}"
defines = "res=64"
thresholds = ["ssim >= 0"]
""")
    with pytest.raises(InputError) as exc:
        load_config(cfg)
    assert "check[0].defines: must be a table" in str(exc.value)


def test_reproduced_command_parses_back_to_the_same_scene_params():
    import shlex

    from shadowcheck.catalogue import ShadowConfig
    from shadowcheck.cli.ao import ao
    from shadowcheck.cli.common import command_scene_params
    from shadowcheck.cli.compare import compare
    from shadowcheck.model.options import AO_RUN_OPTIONS, ao_run_configs, reproduce_command

    params = SceneParams((("res", "64"), ("title", "a b")), (str(COMMON),))
    words = shlex.split(reproduce_command("compare", "a b.xml", ShadowConfig.schema, ShadowConfig().as_dict(),
                                          scene_params=params))
    ctx = compare.make_context("compare", words[2:])
    with ctx:
        assert command_scene_params() == params
    clean = ao_run_configs({"method": "crytek"})[2]
    ctx = ao.make_context("ao", shlex.split(reproduce_command("ao", "x.xml", AO_RUN_OPTIONS, clean, scene_params=params))[2:])
    with ctx:
        assert command_scene_params() == params
