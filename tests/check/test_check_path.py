"""`shadowcheck check` on camera paths (issue 19): `path = ...` in a check, flicker thresholds."""

from __future__ import annotations

from pathlib import Path

from cli_in_process import run as run_cli
from path_files import write_long_view_dolly

ROOT = Path(__file__).resolve().parents[2]
SCENE = ROOT / "scenes" / "long_view.xml"


def check_file(tmp_path, checks: str) -> Path:
    write_long_view_dolly(tmp_path, frames=4)
    cfg = tmp_path / "shadowcheck.toml"
    cfg.write_text(f'reference = "ref"\n{checks}')
    return cfg


def entry(name, config, thresholds, path='"dolly.toml"'):
    return (f'[[check]]\nname = "{name}"\nscene = "{SCENE}"\nwidth = 64\nheight = 48\npath = {path}\n'
            f"config = {config}\nthresholds = {thresholds}\n")


def test_flicker_thresholds_pass_for_the_stable_fit_and_fail_for_the_tight_one(tmp_path):
    cfg = check_file(tmp_path, entry("stable", '{ method = "pssm", resolution = 1024, cascade_fit = "sphere", '
                                               'snap_texels = true }',
                                     '["flicker_toggle_rate <= 0.001", "frame_misclassified_fraction_max <= 0.2"]')
                     + entry("tight", '{ method = "pssm", resolution = 1024 }', '["flicker_toggle_rate <= 0.001"]'))
    code, out, err = run_cli(["check", "--config", str(cfg)])
    assert code == 1, err
    lines = {line.split()[1]: line for line in out.splitlines() if line.startswith("│ stable") or
             line.startswith("│ tight")}
    assert "pass" in lines["stable"] and "FAIL" in lines["tight"]
    assert "--path" in out  # the failing check's reproducing command names the path


def test_a_path_check_refuses_single_frame_metrics_and_bad_path_files(tmp_path):
    cfg = check_file(tmp_path, entry("a", '{ method = "pssm" }', '["ssim >= 0.9"]'))
    code, _, err = run_cli(["check", "--config", str(cfg)])
    assert code == 2 and "unknown metric 'ssim'" in err and len(err.strip().splitlines()) == 1
    cfg = check_file(tmp_path, entry("b", '{ method = "pssm" }', '["flicker_toggle_rate <= 0.01"]', '"none.toml"'))
    code, _, err = run_cli(["check", "--config", str(cfg)])
    assert code == 2 and "none.toml: no such path file" in err
