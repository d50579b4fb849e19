"""What shadowcheck can run, assembled from its registries: light kinds
(`shadowcheck.lights`), shadow-map methods (`shadowcheck.shadowmaps.methods`) and
resolve techniques (`shadowcheck.raster.techniques`), and the shadow-map option
schema they make together with the shared core of `shadowcheck.model.options`.

`ShadowConfig` lives here because its schema depends on the registries: `--method`
takes the registered methods (a light kind's *sole* method, the point light's cube,
is never named), `--filter` the registered techniques, and every option a method or
technique declares (`own_options`) joins the core. Nothing below this module
imports it (the registries know nothing of the schema's assembly).

Which `--method` applies to which light is decided here, once (`applicable_method`),
when a run is planned: `compare` refuses a method that does not apply (exit 2, before
anything is traced), a sweep leaves such combinations out of its plan and says how
many, `check` refuses the check. `uniform`, the default, means the light's default
maps: a point light's run is recorded as `config.method = "uniform"` with
`shadow_maps.method = "cube"` (what was drawn).
"""

from __future__ import annotations

from shadowcheck.errors import InputError
from shadowcheck.lights import LIGHT_KINDS, light_kind
from shadowcheck.model.options import SHADOW_CORE_OPTIONS, OptionSet, config_class
from shadowcheck.raster.techniques import TECHNIQUES, technique_for
from shadowcheck.shadowmaps.methods import METHODS, applies


def _shadow_options() -> OptionSet:
    schema = SHADOW_CORE_OPTIONS.with_choices("method", [n for n, m in METHODS.items() if not m.sole])
    # a technique its map method draws (shadow-volume) is no --filter choice
    schema = schema.with_choices("filter", [n for n, t in TECHNIQUES.items() if t.selected_by == "filter"])
    for owner in (*METHODS.values(), *TECHNIQUES.values()):
        for option in getattr(owner, "own_options", ()):
            schema.add(option)
    return schema


#: Every shadow-map option: the core plus what registered methods and techniques declare.
SHADOW_OPTIONS = _shadow_options()
ShadowConfig = config_class("ShadowConfig", SHADOW_OPTIONS, "One shadow-map configuration (docs/techniques.md).")


def applicable_method(method: str, kind: str) -> str | None:
    """The map method whose maps a run of `--method method` draws for a light of kind
    `kind`, or None when the method does not apply to it: the one applicability rule
    of compare, sweep planning and check. The default method (`uniform`) means "the
    light's default maps" (a point light's cube, its sole method); any other method
    must apply to the kind itself (`shadowmaps.methods.applies`)."""
    if method == SHADOW_OPTIONS["method"].default:
        return light_kind(kind).default_method
    return method if applies(method, kind) else None


def technique_conflict(method: str, filter_name: str) -> str | None:
    """Why `--method method` with `--filter filter_name` is no run (a method that draws its
    own technique, shadow-volume, has no shadow map to filter), or None. Compare and check
    refuse such a config (`require_technique`), a sweep leaves it out of its plan."""
    m = METHODS.get(method)
    if m is None or m.technique is None or filter_name == SHADOW_OPTIONS["filter"].default:
        return None
    return f"--method {method} draws its own hard shadows; --filter {filter_name} has no shadow map to filter"


def require_technique(config) -> None:
    """InputError when the config's method and filter do not go together (`technique_conflict`)."""
    technique_for(config)


def methods_taken(kind: str) -> tuple[str, ...]:
    """The `--method` values that apply to lights of kind `kind`."""
    return tuple(m for m in SHADOW_OPTIONS["method"].choices if applicable_method(m, kind) is not None)


def require_applicable(method: str, light, label: str = "--method") -> str:
    """`applicable_method` for one light, or an InputError "LABEL METHOD: ..." that says
    what the light's kind takes. label: how the user spelled the option."""
    used = applicable_method(method, light.kind)
    if used is None:
        drawn = {m: applicable_method(m, light.kind) for m in methods_taken(light.kind)}
        taken = " or ".join(m if d == m else f"{m} (which draws the {d} maps)" for m, d in drawn.items())
        raise InputError(f"{label} {method}: does not apply to light {light.index} ({light.name}), "
                         f"a {light.kind} light; {light.kind} lights take {taken}")
    return used


__all__ = ["LIGHT_KINDS", "METHODS", "SHADOW_OPTIONS", "ShadowConfig", "TECHNIQUES", "applicable_method",
           "require_technique", "technique_conflict",
           "methods_taken", "require_applicable"]
