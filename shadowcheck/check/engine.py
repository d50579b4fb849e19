"""Engine checks: a `[[check]]` that names an engine's `image` (and optionally its `depth`
and `ao`) instead of a technique config, scored with `pipeline.score.run_score`, so an
engine's CI gates its own shadows on the same thresholds (docs/ci.md).

Keys of such a check, beside name / scene / sensor / light / width / height / thresholds
(paths relative to the thresholds file)::

    image = "out/spot_mask.exr"     # the engine's visibility (1 lit), PNG / EXR / .npy
    channel = "R"                    # when the file has several channels
    invert = false                   # true: the file holds shadow = 1
    flip_y = false                   # true: the file's first row is the bottom one
    lit_threshold = 0.5              # visibility from which a pixel is lit (score --threshold)
    depth = "out/spot_depth.exr"     # checked against the truth's depth first (99 %)
    depth_kind = "window"            # linear | distance | window
    depth_convention = "reversed"    # gl | d3d | reversed (window depth)
    depth_channel = "Z"
    ao = "out/ao.exr"                # the engine's AO buffer: the AO metrics
    ao_channel = "Y"
    config = { light_samples = 64, ao_radius = 0.5 }   # the truth's options only
"""

from __future__ import annotations

from pathlib import Path

from shadowcheck.errors import InputError
from shadowcheck.metrics.registration import DEPTH_CONVENTIONS, DEPTH_KINDS
from shadowcheck.metrics.tolerances import LIT_THRESHOLD
from shadowcheck.model.options import AO_TRUTH_OPTIONS, AREA_TRUTH_OPTIONS, AOTruthConfig, AreaTruthConfig, OptionSet, \
    Spelling

#: The keys an engine check adds to a [[check]] entry.
ENGINE_KEYS = ("image", "channel", "invert", "flip_y", "lit_threshold", "depth", "depth_kind", "depth_convention",
               "depth_channel", "ao", "ao_channel")
_PATHS = ("image", "depth", "ao")
_CHANNELS = ("channel", "depth_channel", "ao_channel")
#: What `config` of an engine check takes: the truth's options (no technique: the engine drew the shadows).
ENGINE_CONFIG = OptionSet("engine check", (*AREA_TRUTH_OPTIONS, AO_TRUTH_OPTIONS["radius"].renamed("ao_radius"),
                                           AO_TRUTH_OPTIONS["samples"].renamed("ao_samples"),
                                           AO_TRUTH_OPTIONS["seed"].renamed("ao_seed")))


def engine_entry(entry: dict, where: str, base: Path) -> dict | None:
    """The EngineInputs fields of a [[check]] entry that names an `image` (paths made
    absolute against `base`, each checked to exist), None for a technique check; InputError
    naming the key for anything wrong, or for an engine key in a check without an image."""
    given = [k for k in ENGINE_KEYS if k in entry]
    if "image" not in entry:
        if given:
            raise InputError(f"{where}.{given[0]}: only for a check that names an engine's image (image = \"FILE\")")
        return None
    out = {}
    for key in _PATHS:
        if key not in entry:
            continue
        text = entry[key]
        if not isinstance(text, str) or not text:
            raise InputError(f"{where}.{key}: must be a file path string")
        path = Path(text) if Path(text).is_absolute() else base / text
        if not path.is_file():
            raise InputError(f"{where}.{key}: {text}: no such file")
        out[key] = str(path)
    for key in _CHANNELS:
        if key in entry:
            value = entry[key]
            if isinstance(value, bool) or not isinstance(value, (str, int)) or value == "":
                raise InputError(f"{where}.{key}: must be a channel name (\"R\", \"Y\", ...) or an index")
            out[key] = str(value)
    for key in ("invert", "flip_y"):
        if key in entry:
            if not isinstance(entry[key], bool):
                raise InputError(f"{where}.{key}: must be true or false")
            out[key] = entry[key]
    if "lit_threshold" in entry:  # `score --threshold` (not named "threshold": one letter from "thresholds")
        t = entry["lit_threshold"]
        if isinstance(t, bool) or not isinstance(t, (int, float)) or not 0.0 < float(t) <= 1.0:
            raise InputError(f"{where}.lit_threshold: {t!r}: must be a number in (0, 1] (the visibility from which "
                             "a pixel is lit)")
        out["threshold"] = float(t)
    else:
        out["threshold"] = LIT_THRESHOLD
    for key, choices in (("depth_kind", DEPTH_KINDS), ("depth_convention", DEPTH_CONVENTIONS)):
        if key in entry:
            if entry[key] not in choices:
                raise InputError(f"{where}.{key}: {entry[key]!r}: choose from {', '.join(choices)}")
            out[key] = entry[key]
    if ("depth_kind" in out or "depth_convention" in out or "depth_channel" in out) and "depth" not in out:
        raise InputError(f"{where}.{next(k for k in ('depth_kind', 'depth_convention', 'depth_channel') if k in out)}: "
                         "needs depth = \"FILE\"")
    if "ao_channel" in out and "ao" not in out:
        raise InputError(f"{where}.ao_channel: needs ao = \"FILE\"")
    return out


def refuse_unmeasured(thresholds, where: str) -> None:
    """InputError for a threshold on a metric an engine image cannot have (it needs the
    shadow map's internals: `pipeline.score.MAP_INTERNAL_METRICS`)."""
    from shadowcheck.pipeline.score import MAP_INTERNAL_METRICS

    for k, t in enumerate(thresholds):
        if t.metric in MAP_INTERNAL_METRICS:
            raise InputError(f"{where}.thresholds: {t.text!r}: {t.metric} is not measured for an engine's image (it "
                             "needs the shadow map's internals); bound misclassified_fraction, false_lit, false_shadow, "
                             "ssim or the soft_* metrics")


def engine_config(values: dict, where: str) -> dict:
    """An engine check's config (the truth's options), validated; errors name the TOML key."""
    return ENGINE_CONFIG.validate(values, Spelling.toml(where))


def engine_name(scene: Path, sensor: int, light: int, engine: dict) -> str:
    """The default name of an engine check."""
    return f"{scene.stem}-s{sensor}-l{light}-image-{Path(engine['image']).stem}"


def run_engine_check(scene, spec, store):
    """The ScoreRun of an engine check (`pipeline.score.run_score`)."""
    from shadowcheck.pipeline.score import EngineInputs, run_score
    from shadowcheck.pipeline.shadow import select

    view, light = select(scene, spec.sensor, spec.light, spec.width, spec.height)
    cfg = engine_config(spec.config, spec.where)
    area = AreaTruthConfig(**{o.name: cfg[o.name] for o in AREA_TRUTH_OPTIONS})
    ao = AOTruthConfig(radius=cfg["ao_radius"], samples=cfg["ao_samples"], seed=cfg["ao_seed"])
    return run_score(scene, view, light, EngineInputs(**spec.engine), sensor=spec.sensor, store=store,
                     area_truth_config=area, ao_config=ao)


def engine_command(spec, record: dict | None, scene_text: str) -> str:
    """The `shadowcheck score` command of an engine check."""
    from shadowcheck.pipeline.score import EngineInputs, score_command

    width = (record or {}).get("width", spec.width)
    height = (record or {}).get("height", spec.height)
    cfg = engine_config(spec.config, spec.where)
    extra = []
    for o in ENGINE_CONFIG:
        if cfg[o.name] != o.default:
            flag = {"ao_radius": "--ao-radius", "ao_samples": "--ao-samples", "ao_seed": "--ao-seed"}.get(o.name, o.cli_flag)
            extra += [flag, str(cfg[o.name])]
    params = getattr(spec, "params", None)
    if params:
        extra += params.command_args()
    return score_command(scene_text, spec.sensor, spec.light, width, height, EngineInputs(**spec.engine),
                         extra=tuple(extra))
