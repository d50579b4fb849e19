"""The one option schema: declarations drive validation, the CLI, TOML keys, the
reproducing command and the spelling of error messages."""

from __future__ import annotations

import math
import re
import shlex
from pathlib import Path

import pytest

from shadowcheck.errors import InputError
from shadowcheck.model import options as opt
from shadowcheck.catalogue import ShadowConfig
from shadowcheck.model.options import (AO_RUN_OPTIONS, AOTruthConfig, SSAOConfig, Spelling, ao_run_configs,
                                       reproduce_command)

ROOT = Path(__file__).resolve().parents[2]


def test_defaults_and_canonical_values():
    cfg = ShadowConfig(bias_slope=1)  # an int for a float option is the same configuration as the float
    assert cfg == ShadowConfig(bias_slope=1.0) and hash(cfg) == hash(ShadowConfig(bias_slope=1.0))
    assert isinstance(cfg.bias_slope, float) and cfg.resolution == 2048 and cfg.lispsm_n is None
    assert set(cfg.as_dict()) == set(ShadowConfig.schema.names())
    assert cfg.replace(resolution=512).resolution == 512 and cfg.resolution == 2048
    with pytest.raises(AttributeError):
        cfg.resolution = 4


@pytest.mark.parametrize("values, message", [
    ({"resolution": 8}, "--resolution 8: must be an integer in [16, 16384]"),
    ({"resolution": 1.5}, "--resolution 1.5: must be an integer in [16, 16384]"),
    ({"method": "cascaded"}, "--method cascaded: unknown method (choose from "  # the registered methods, in order
     + ", ".join(ShadowConfig.schema["method"].choices) + ")"),
    ({"lispsm_n": math.inf}, "--lispsm-n inf: must be a finite number > 0 and <= 1e+09"),
    ({"lispsm_n": 0.0}, "--lispsm-n 0.0: must be a number > 0 and <= 1e+09"),
    ({"bias_constant": math.nan}, "--bias-constant nan: must be a finite number in [-1e+09, 1e+09]"),
    ({"bias_constant": 1e30}, "--bias-constant 1e+30: must be a number in [-1e+09, 1e+09]"),
    ({"receiver_plane": 1}, "--receiver-plane 1: must be true or false"),
    ({"pcf_sizes": 3}, "unknown shadow-map option(s): --pcf-sizes"),
])
def test_cli_spelling(values, message):
    with pytest.raises(InputError) as exc:
        ShadowConfig(**values)
    assert str(exc.value).startswith(message), str(exc.value)


def test_toml_spelling_names_the_key_not_the_flag():
    with pytest.raises(InputError) as exc:
        ShadowConfig.from_dict({"bias_normal": -1}, Spelling.toml("s.toml: [shadow]"))
    assert str(exc.value) == "s.toml: [shadow]: bias_normal -1.0: must be a number in [0, 1e+09]"
    with pytest.raises(InputError) as exc:
        ao_run_configs({"truth_samples": 0}, Spelling.toml("c.toml: check[2].config"))
    assert str(exc.value) == "c.toml: check[2].config: truth_samples 0: must be an integer in [1, 65536]"


def test_commands_spell_the_ao_truth_their_own_way():
    # `truth` says --ao-samples, `ao` says --truth-samples; both are AO_TRUTH_OPTIONS["samples"].
    with pytest.raises(InputError, match=r"^--ao-samples 0:"):
        AOTruthConfig.from_dict({"samples": 0}, Spelling.cli(opt.TRUTH_COMMAND_AO_FLAGS))
    with pytest.raises(InputError, match=r"^--truth-samples 0:"):
        ao_run_configs({"truth_samples": 0})
    with pytest.raises(InputError, match=r"^--seed 9223372036854775808: must be an integer in \[0, 9.22337e\+18\]"):
        ao_run_configs({"seed": 2**63})
    ssao, truth, clean = ao_run_configs({"radius": 2, "truth_samples": 16})
    assert (ssao.radius, truth.radius, truth.samples) == (2.0, 2.0, 16)
    assert list(clean) == list(AO_RUN_OPTIONS.names())


def test_every_option_is_a_flag_of_its_command():
    from shadowcheck.cli.ao import ao
    from shadowcheck.cli.compare import compare
    from shadowcheck.cli.truth import truth

    def flags(command):
        return {f for p in command.params for f in p.opts}

    assert {o.cli_flag for o in ShadowConfig.schema} <= flags(compare)
    assert {o.cli_flag for o in AO_RUN_OPTIONS} <= flags(ao)
    assert {"--ao-radius", "--ao-samples", "--ao-seed"} <= flags(truth)
    by_flag = {p.opts[0]: p for p in compare.params}
    for o in ShadowConfig.schema:  # defaults and choices come from the declaration
        p = by_flag[o.cli_flag]
        assert p.default == (False if o.kind is bool else o.default)
        if o.choices:
            assert tuple(p.type.choices) == o.choices


def test_reproduced_command_parses_back_for_every_option():
    from shadowcheck.cli.ao import ao
    from shadowcheck.cli.common import config_from
    from shadowcheck.cli.compare import compare

    cfg = ShadowConfig(method="lispsm-pssm", resolution=1024, cascades=3, split_lambda=0.5, lispsm_n=2.5,
                       bias_constant=0.5, bias_slope=1.25, bias_world=0.01, bias_normal=0.5, receiver_plane=True,
                       filter="pcf", pcf_size=5, snap_texels=True, light_size=0.3, light_angle=2.0,
                       penumbra_width=0.2, filter_samples=16, sample_pattern="poisson", fixed_pattern=True,
                       soft_max_radius=20.0, blocker_samples=8, moment_blur=3, moment_filter="box", min_variance=1e-4,
                       bleed_reduction=0.2, evsm_positive=30.0, evsm_negative=10.0, evsm_positive_only=True,
                       msm_storage="float32", msm_alpha=1e-4, cascade_fit="sphere", light_rotation="view",
                       blend_width=0.1, blend_mode="linear", sdsm_tight_xy=True).as_dict()
    assert all(cfg[o.name] != o.default for o in ShadowConfig.schema)  # every option differs from its default
    words = shlex.split(reproduce_command("compare", "a b.xml", ShadowConfig.schema, cfg, sensor=1, light=2,
                                          width=64, height=48))
    ctx = compare.make_context("compare", words[2:])
    assert config_from(ctx.params).as_dict() == cfg
    assert (ctx.params["sensor"], ctx.params["light_index"], ctx.params["width"]) == (1, 2, 64)
    _, _, clean = ao_run_configs({"method": "crytek", "radius": 0.25, "samples": 8, "bias": 0.02, "blur": 0,
                                  "blur_depth_sigma": 0.1, "truth_samples": 128, "seed": 7})
    words = shlex.split(reproduce_command("ao", "x.xml", AO_RUN_OPTIONS, clean, sensor=0))
    ctx = ao.make_context("ao", words[2:])
    assert {k: ctx.params[k] for k in clean} == clean


def test_limits_are_declared_once():
    """The film / map size limit appears once in the source (model/options.py)."""
    hits = [p for p in (ROOT / "shadowcheck").rglob("*.py") if re.search(r"\b16384\b", p.read_text())]
    assert [p.relative_to(ROOT).as_posix() for p in hits] == ["shadowcheck/model/options.py"]


def test_report_units_come_from_the_schema():
    from shadowcheck.report.viewmodel import BIAS_KNOBS

    assert BIAS_KNOBS["bias_world"] == ShadowConfig.schema["bias_world"].unit == "scene units along the light ray"
    assert SSAOConfig().samples == 16


def test_options_a_technique_declares_join_the_schema(monkeypatch):
    """The extension point: a technique's own Option becomes a validated option, a flag
    and part of the reproducing command without touching model/options.py."""
    from shadowcheck import catalogue
    from shadowcheck.model.options import Option, config_class
    from shadowcheck.raster.techniques.base import ShadowMapTechnique

    class Blur(ShadowMapTechnique):
        name = "blurry"
        own_options = (Option("blur_texels", int, 2, "Blur radius.", unit="texels", low=0, high=8),)

    monkeypatch.setitem(catalogue.TECHNIQUES, "blurry", Blur())
    schema = catalogue._shadow_options()
    assert "blurry" in schema["filter"].choices and schema["blur_texels"].unit == "texels"
    cls = config_class("Cfg", schema)
    assert cls(filter="blurry").blur_texels == 2
    with pytest.raises(InputError, match=r"^--blur-texels 9: must be an integer in \[0, 8\]"):
        cls(blur_texels=9)
    assert "--blur-texels" in schema.command_args(cls(blur_texels=3).as_dict())
