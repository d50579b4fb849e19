"""The one option schema: every option of every command, sweep and check, declared once.

An `Option` says what a knob is (name, type, default, range or choices, unit,
help). Everything else is derived from the declarations here: the CLI flags
(`shadowcheck.cli.common`), the keys of sweep and check TOML files, validation,
the JSON `config` of a record, the units in the report and the command that
reproduces a run (`OptionSet.command_args`).

Names: an option's `name` is its key in TOML files and in a record's `config`;
its flag is `--name-with-dashes` unless a command spells it otherwise (the `truth`
command's `--ao-samples` is the AO truth's `samples`). Error messages name the
option as the user wrote it: `Spelling.cli()` on the command line,
`Spelling.toml(where)` in a file.

Techniques and map methods that need options of their own declare them in their
own module (`Option(...)`) and hand them to `shadowcheck.catalogue`, which builds
the shadow-map schema from this core and the registries.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any, Iterable

from shadowcheck.errors import InputError

#: Largest film side and shadow-map side (GL_MAX_TEXTURE_SIZE of common GPUs).
MAX_IMAGE_SIDE = 16384
#: Most pixels one run may have (the truth traces one wavefront of this many rays;
#: larger images need more memory than a workstation has: 4096 x 4096).
MAX_PIXELS = 1 << 24
#: Bound of every "any finite number" option (biases): beyond it float32 GL state is meaningless.
MAX_MAGNITUDE = 1e9
#: Seeds are unsigned 63-bit integers (they are mixed into numpy int64 / uint64 hashes).
MAX_SEED = 2**63 - 1


@dataclass(frozen=True)
class Option:
    """One knob.

    kind: bool, int, float or str. low / high: inclusive bounds (None: unbounded);
    low_open: the low bound itself is excluded (> instead of >=). choices: the allowed
    strings of a str option. nullable: None is a value ("let the technique choose").
    unit: what the number counts, shown in help, reports and docs. flag: the CLI
    flag, when it is not --name-with-dashes.
    """

    name: str
    kind: type
    default: Any
    help: str
    unit: str = ""
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    choices: tuple[str, ...] = ()
    nullable: bool = False
    flag: str | None = None

    @property
    def cli_flag(self) -> str:
        return self.flag or "--" + self.name.replace("_", "-")

    def renamed(self, name: str, **changes) -> "Option":
        return replace(self, name=name, flag=None, **changes)

    def range_text(self) -> str:
        if self.choices:
            return "one of " + ", ".join(self.choices)
        lo = "" if self.low is None else f"{'>' if self.low_open else '>='} {self.low:g}"
        if self.low is not None and self.high is not None and not self.low_open:
            return f"in [{self.low:g}, {self.high:g}]"
        hi = "" if self.high is None else f"<= {self.high:g}"
        return " and ".join(x for x in (lo, hi) if x) or "any value"

    def check(self, value, label: str):
        """The canonical value (ints given for floats become floats), or InputError
        "LABEL VALUE: why" (LABEL is how the user spelled the option)."""

        def bad(why):
            shown = value if isinstance(value, (int, float, str)) and not isinstance(value, bool) else repr(value)
            raise InputError(f"{label} {shown}: {why}")

        if value is None:
            if self.nullable:
                return None
            bad("a value is required")
        if self.kind is bool:
            if not isinstance(value, bool):
                bad("must be true or false")
            return value
        if self.kind is str:
            if not isinstance(value, str):
                bad("must be a string")
            if self.choices and value not in self.choices:
                bad(f"unknown {self.name.replace('_', ' ')} (choose from {', '.join(self.choices)})")
            return value
        number = isinstance(value, (int, float)) and not isinstance(value, bool)
        if self.kind is int:
            if not number or isinstance(value, float):
                bad(f"must be an integer {self.range_text()}")
        elif not number:
            bad(f"must be a number {self.range_text()}")
        else:
            value = float(value)
            if not math.isfinite(value):
                bad(f"must be a finite number {self.range_text()}")
        below = self.low is not None and (value <= self.low if self.low_open else value < self.low)
        above = self.high is not None and value > self.high
        if below or above:
            bad(f"must be {'an integer' if self.kind is int else 'a number'} {self.range_text()}")
        return value


@dataclass(frozen=True)
class Spelling:
    """How error messages name an option: `--flag` on the command line, the key in a file."""

    prefix: str = ""
    flags: bool = True
    rename: dict = field(default_factory=dict)  # option name -> how this command spells it

    @classmethod
    def cli(cls, rename: dict | None = None) -> "Spelling":
        return cls("", True, dict(rename or {}))

    @classmethod
    def toml(cls, where: str) -> "Spelling":
        return cls(f"{where}: " if where else "", False)

    def label(self, option: Option) -> str:
        if option.name in self.rename:
            return self.rename[option.name]
        return option.cli_flag if self.flags else option.name

    def fail(self, message: str):
        raise InputError(f"{self.prefix}{message}")


class OptionSet:
    """An ordered set of options (one config kind): validation, defaults, the command."""

    def __init__(self, title: str, options: Iterable[Option]):
        self.title = title
        self._options: dict[str, Option] = {}
        for o in options:
            self.add(o)

    def add(self, option: Option) -> None:
        if option.name in self._options:
            raise ValueError(f"option {option.name!r} declared twice in {self.title}")
        self._options[option.name] = option

    def __iter__(self):
        return iter(self._options.values())

    def __contains__(self, name) -> bool:
        return name in self._options

    def __getitem__(self, name: str) -> Option:
        return self._options[name]

    def names(self) -> tuple[str, ...]:
        return tuple(self._options)

    def defaults(self) -> dict:
        return {o.name: o.default for o in self}

    def with_choices(self, name: str, choices: Iterable[str]) -> "OptionSet":
        """A copy whose option `name` allows exactly `choices` (registries fill these)."""
        out = OptionSet(self.title, ())
        for o in self:
            out.add(replace(o, choices=tuple(choices)) if o.name == name else o)
        return out

    def validate(self, values: dict, spelling: Spelling | None = None, *, partial: bool = False) -> dict:
        """Every option's canonical value (defaults for the missing ones unless `partial`);
        InputError naming the option as `spelling` spells it."""
        spelling = spelling or Spelling.cli()
        if not isinstance(values, dict):
            spelling.fail(f"must be a table of {self.title} options")
        unknown = [k for k in values if k not in self._options]
        if unknown:
            known = ", ".join(spelling.label(o) for o in self)
            what = ", ".join(str(k) if not spelling.flags else "--" + str(k).replace("_", "-") for k in unknown)
            spelling.fail(f"unknown {self.title} option(s): {what} (known: {known})")
        out = {} if partial else self.defaults()
        for k, v in values.items():
            option = self._options[k]
            try:
                out[k] = option.check(v, spelling.label(option))
            except InputError as exc:
                spelling.fail(str(exc))
        return {o.name: out[o.name] for o in self if o.name in out}

    def command_args(self, values: dict, rename: dict | None = None) -> list[str]:
        """The flags that reproduce `values` on the command line (every option explicit;
        a false flag and a None value are left out: they are the defaults)."""
        rename = rename or {}
        args = []
        for o in self:
            if o.name not in values:
                continue
            value, flag = values[o.name], rename.get(o.name, o.cli_flag)
            if o.kind is bool:
                if value:
                    args.append(flag)
            elif value is not None:
                args += [flag, repr(value) if isinstance(value, float) else str(value)]
        return args


class Config:
    """Validated values of one `OptionSet`: frozen, hashable, attribute access.

    Subclasses set `schema`. `Cls(**values)` validates with CLI spelling;
    `Cls.from_dict(values, spelling)` with any other (a TOML file's keys)."""

    schema: OptionSet
    __slots__ = ("_values",)

    def __init__(self, **values):
        object.__setattr__(self, "_values", self.schema.validate(values, Spelling.cli()))

    @classmethod
    def from_dict(cls, values: dict, spelling: Spelling | None = None) -> "Config":
        obj = cls.__new__(cls)
        object.__setattr__(obj, "_values", cls.schema.validate(values, spelling))
        return obj

    def __getattr__(self, name):
        try:
            return object.__getattribute__(self, "_values")[name]
        except KeyError:
            raise AttributeError(name) from None

    def __setattr__(self, name, value):
        raise AttributeError(f"{type(self).__name__} is frozen")

    def as_dict(self) -> dict:
        return dict(self._values)

    def replace(self, **changes) -> "Config":
        return type(self)(**{**self._values, **changes})

    def __eq__(self, other):
        return type(other) is type(self) and other._values == self._values

    def __hash__(self):
        return hash((type(self).__name__, tuple(self._values.items())))

    def __repr__(self):
        return f"{type(self).__name__}({', '.join(f'{k}={v!r}' for k, v in self._values.items())})"


def config_class(name: str, schema: OptionSet, doc: str = "") -> type:
    return type(name, (Config,), {"schema": schema, "__slots__": (), "__doc__": doc or schema.title})


# ------------------------------------------------------------------------------ the view
VIEW_OPTIONS = OptionSet("view", (
    Option("sensor", int, 0, "Sensor index in file order.", low=0),
    Option("light", int, 0, "Light index (shadow-casting emitters in file order).", low=0),
    Option("width", int, None, "Film width (default: the scene's; keeps the field of view).", unit="pixels",
           low=1, high=MAX_IMAGE_SIDE, nullable=True),
    Option("height", int, None, "Film height (default: the scene's; keeps the field of view).", unit="pixels",
           low=1, high=MAX_IMAGE_SIDE, nullable=True),
))

# ------------------------------------------------------------------- shadow maps (core)
#: The shadow-map options every technique shares. `method` and `filter` get their
#: choices from the registries (shadowmaps.methods, raster.techniques) in
#: shadowcheck.catalogue, which also appends the options techniques declare.
SHADOW_CORE_OPTIONS = OptionSet("shadow-map", (
    Option("method", str, "uniform", "Shadow-map parameterisation (a point light always uses a cube map), or "
           "shadow-volume (stencil shadow volumes: no map; docs/techniques.md)."),
    Option("resolution", int, 2048, "Texels per map side.", unit="texels", low=16, high=MAX_IMAGE_SIDE),
    Option("cascades", int, 4, "Cascades for pssm methods.", unit="maps", low=1, high=8),
    Option("split_lambda", float, 0.75, "Practical split scheme weight: 1 = logarithmic, 0 = uniform.", low=0.0, high=1.0),
    Option("lispsm_n", float, None, "Override LiSPSM's optimal n.", unit="scene units", low=0.0, low_open=True,
           high=MAX_MAGNITUDE, nullable=True),
    Option("bias_constant", float, 2.0, "glPolygonOffset units (smallest depth steps).",
           unit="glPolygonOffset units (depth steps)", low=-MAX_MAGNITUDE, high=MAX_MAGNITUDE),
    Option("bias_slope", float, 2.0, "glPolygonOffset factor (multiples of the depth slope).",
           unit="glPolygonOffset factor (x depth slope)", low=-MAX_MAGNITUDE, high=MAX_MAGNITUDE),
    Option("bias_world", float, 0.0, "Constant depth bias in scene units along the light ray.",
           unit="scene units along the light ray", low=0.0, high=MAX_MAGNITUDE),
    Option("bias_normal", float, 0.0, "Normal-offset bias in texels, scaled by sin(angle to light).",
           unit="shadow-map texels x sin(angle)", low=0.0, high=MAX_MAGNITUDE),
    Option("receiver_plane", bool, False, "Receiver-plane depth bias for filtered lookups."),
    Option("filter", str, "hard", "Resolve technique: hard (one compare), pcf (N x N bilinear compares), "
           "pcf-light, pcss, vsm, evsm, msm (soft shadows; docs/techniques.md)."),
    Option("pcf_size", int, 3, "PCF kernel size N.", unit="texels", low=1, high=15),
    Option("snap_texels", bool, False, "Snap cascade fits to whole texels (stabilisation)."),
    # Light extent, read by the soft-shadow techniques (raster/techniques/pcf_light.py, pcss.py).
    Option("light_size", float, None, "Emitter diameter for soft shadows (pcf-light, pcss); default: the "
           "light's own (an area light's extent), 0 for point and spot lights.", unit="scene units",
           low=0.0, high=MAX_MAGNITUDE, nullable=True),
    Option("light_angle", float, None, "Angular diameter of a directional light for soft shadows (pcf-light, "
           "pcss); default: the light's own, 0.", unit="degrees", low=0.0, high=90.0, nullable=True),
))

# ------------------------------------------------------------------------ ambient occlusion
AO_METHODS = ("crytek", "hemisphere", "gtao")

#: The RMS standard error (over covered pixels) the AO truth's default sample count is
#: chosen for (`truth/ao_target.py`): SSIM noise floor >= 0.99 on the bundled AO scenes.
AO_TRUTH_TARGET_STDERR = 0.003

#: Ray-traced AO truth: world radius R, samples per pixel (None: chosen for
#: AO_TRUTH_TARGET_STDERR), sequence seed.
AO_TRUTH_OPTIONS = OptionSet("AO truth", (
    Option("radius", float, 0.5, "AO radius R.", unit="scene units", low=0.0, low_open=True, high=MAX_MAGNITUDE),
    Option("samples", int, None, "Ray-traced AO samples per pixel, a fixed count; default: as many as bring the "
           f"truth's RMS standard error to {AO_TRUTH_TARGET_STDERR:g} (64 to 4096).", unit="rays per pixel", low=1,
           high=65536, nullable=True),
    Option("seed", int, 0, "Seed of the truth's sample sequence.", low=0, high=MAX_SEED),
))

#: Screen-space AO on the raster side. radius is in scene units (the truth's R);
#: samples per pixel (directions x steps for gtao); bias in scene units; blur is the
#: half-width in pixels of the depth-aware blur (0: none).
SSAO_OPTIONS = OptionSet("SSAO", (
    Option("method", str, "gtao", "SSAO method: crytek (sphere, depth only), hemisphere (normal-oriented), "
           "gtao (horizon-based).", choices=AO_METHODS),
    Option("radius", float, 0.5, "AO radius R (truth and SSAO).", unit="scene units", low=0.0, low_open=True,
           high=MAX_MAGNITUDE),
    Option("samples", int, 16, "SSAO taps per pixel (gtao: slices x 2 sides x steps).", unit="taps per pixel",
           low=1, high=256),
    Option("bias", float, 0.01, "SSAO depth bias.", unit="scene units", low=0.0, high=MAX_MAGNITUDE),
    Option("blur", int, 2, "Half-width of the depth-aware blur (0: none).", unit="pixels", low=0, high=16),
    Option("blur_depth_sigma", float, 0.05, "Depth sigma of the blur, relative to the pixel's view depth.",
           low=0.0, low_open=True, high=MAX_MAGNITUDE),
))

#: The truth options an AO run (the `ao` command, an [ao] sweep section, an ao check)
#: carries beside the SSAO options, as a record's `config` names them.
AO_RUN_TRUTH_OPTIONS = OptionSet("AO truth", (
    AO_TRUTH_OPTIONS["samples"].renamed("truth_samples"),
    AO_TRUTH_OPTIONS["seed"],
))
#: An AO run's whole `config`: SSAO options + truth_samples + seed (the truth radius is the SSAO radius).
AO_RUN_OPTIONS = OptionSet("AO", (*SSAO_OPTIONS, *AO_RUN_TRUTH_OPTIONS))

#: Raster timing (`pipeline/frames.py`): every run times its raster passes over this many
#: frames after one warm-up frame; timing.raster_s is their median.
TIMING_OPTIONS = OptionSet("raster timing", (
    Option("timing_frames", int, 5, "Raster frames timed after one untimed warm-up frame: timing.raster_s and "
           "timing.raster_passes are their medians (min and max beside them).", unit="frames", low=1, high=1000),
))
TIMING_FRAMES = TIMING_OPTIONS["timing_frames"].default

#: How the `truth` command spells the AO truth options.
TRUTH_COMMAND_AO_FLAGS = {"radius": "--ao-radius", "samples": "--ao-samples", "seed": "--ao-seed"}

AOTruthConfig = config_class("AOTruthConfig", AO_TRUTH_OPTIONS, "Ray-traced AO: world radius R, samples per pixel, seed.")
SSAOConfig = config_class("SSAOConfig", SSAO_OPTIONS, "Screen-space AO options of one run.")


# ------------------------------------------------------------------------ area-light truth
#: The soft-shadow truth of area lights (truth/area.py `trace_area_light`): points on the
#: emitter per pixel, sequence seed, and the adaptive mode's target standard error. Part
#: of an area light's reference-store key. `light_model`: how the raster side draws an
#: area light ('area': the soft techniques with the emitter's size; 'centroid': a hard
#: light at its centroid, scored against the soft truth); not part of the truth's key.
AREA_TRUTH_OPTIONS = OptionSet("area-light truth", (
    # 256 = shadowcheck.truth.area.DEFAULT_SAMPLES (model/ may not import truth/; tests/truth/test_area_loader.py
    # holds them equal); 65536 = its MAX_SAMPLES.
    Option("light_samples", int, 256, "Points on an area light's emitter per pixel for the soft-shadow truth "
           "(per round in the adaptive mode).", unit="samples per pixel", low=1, high=65536),
    Option("light_seed", int, 0, "Seed of the area-light truth's sample sequence.", low=0, high=MAX_SEED),
    Option("light_target_stderr", float, None, "Adaptive mode: add rounds of --light-samples points until a "
           "pixel's standard error of visibility and irradiance ratio is at most this (at most 16 rounds); "
           "default: a fixed count.", low=0.0, low_open=True, high=0.5, nullable=True),
))
LIGHT_MODEL_OPTIONS = OptionSet("light model", (
    Option("light_model", str, "area", "How the raster side models an area light: area (soft techniques with the "
           "emitter's size) or centroid (a hard light at the emitter's centroid, scored against the soft truth).",
           choices=("area", "centroid")),
))
AreaTruthConfig = config_class("AreaTruthConfig", AREA_TRUTH_OPTIONS,
                               "Area-light truth: samples per pixel, seed, adaptive target standard error.")


def ao_run_configs(values: dict, spelling: Spelling | None = None) -> tuple["Config", "Config", dict]:
    """(SSAOConfig, AOTruthConfig, the run's canonical config dict) of an AO run's
    options (SSAO options + truth_samples + seed; the truth's radius is the SSAO radius)."""
    clean = AO_RUN_OPTIONS.validate(values, spelling)
    ssao = SSAOConfig.from_dict({k: clean[k] for k in SSAO_OPTIONS.names()}, spelling)
    truth = AOTruthConfig.from_dict({"radius": clean["radius"], "samples": clean["truth_samples"], "seed": clean["seed"]},
                                    spelling)
    return ssao, truth, clean


def reproduce_command(command: str, scene: str, schema: OptionSet, config: dict, *, sensor: int = 0,
                      light: int | None = None, width: int | None = None, height: int | None = None,
                      scene_params=None) -> str:
    """The shell command that reruns one run: `shadowcheck COMMAND SCENE` with the view
    and every option of `config` explicit (spelled as `schema` declares them); scene_params
    (`model.scene_params.SceneParams`): the scene's `-D` / `-a` flags."""
    import shlex

    words = ["shadowcheck", command, str(scene), *(scene_params.command_args() if scene_params else ()),
             "--sensor", str(sensor)]
    if light is not None:
        words += ["--light", str(light)]
    for name, value in (("width", width), ("height", height)):
        if value is not None:
            words += [f"--{name}", str(value)]
    return shlex.join(words + schema.command_args(config))
