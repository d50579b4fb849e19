"""Resolve techniques ("filters") as registered objects: `TECHNIQUES` by the name
`--filter` takes, `technique(name)` to look one up.

| module    | name   | options                  | shader variant (resolve_fs.glsl)       | sampler |
| --------- | ------ | ------------------------ | -------------------------------------- | ------- |
| `hard.py` | hard   | -                        | (default)                              | nearest |
| `pcf.py`  | pcf    | pcf_size, receiver_plane | FILTER_PCF, PCF_SIZE, RECEIVER_PLANE   | linear  |
| `pcf_light.py` | pcf-light | light_size, light_angle, penumbra_width, filter_samples, sample_pattern, fixed_pattern, soft_max_radius, receiver_plane | FILTER_PCF_LIGHT, FILTER_SAMPLES, FIXED_PATTERN, RECEIVER_PLANE | linear |
| `pcss.py` | pcss   | pcf-light's (but penumbra_width) + blocker_samples | FILTER_PCSS, BLOCKER_SAMPLES, FILTER_SAMPLES, FIXED_PATTERN, RECEIVER_PLANE | linear |
| `vsm.py`  | vsm    | moment_blur, moment_filter, min_variance, bleed_reduction | FILTER_VSM, MOMENTS; passes 'moments', 'filter' | nearest |
| `evsm.py` | evsm   | evsm_positive, evsm_negative, evsm_positive_only + vsm's | FILTER_EVSM, EVSM_NEGATIVE, MOMENTS | nearest |
| `msm.py`  | msm    | msm_storage, msm_alpha + vsm's (but min_variance) | FILTER_MSM, MSM_QUANTIZED, MOMENTS | nearest |
| `volumes.py` | shadow-volume | - (chosen by `--method shadow-volume`, not by --filter) | none: its own passes (volume_vs/fs.glsl) | - |

`base.py` says what a technique is and which hooks a new one overrides; `soft.py` what
the soft ones share (light extent, light depth, sample patterns; SOFT_RESOLVE in soft.glsl). Importing
this package does not import moderngl (the passes do, when they run).
"""

from __future__ import annotations

from shadowcheck.errors import InputError
from shadowcheck.raster.techniques.base import ShadowMapTechnique, Technique
from shadowcheck.shadowmaps.methods import METHODS
from shadowcheck.raster.techniques.hard import HARD
from shadowcheck.raster.techniques.evsm import EVSM_FILTER
from shadowcheck.raster.techniques.msm import MSM_FILTER
from shadowcheck.raster.techniques.pcf import PCF_FILTER
from shadowcheck.raster.techniques.pcf_light import PCF_LIGHT
from shadowcheck.raster.techniques.pcss import PCSS_FILTER
from shadowcheck.raster.techniques.vsm import VSM_FILTER
from shadowcheck.raster.techniques.volumes import SHADOW_VOLUMES

#: Every technique by name, in the order the CLI lists them.
TECHNIQUES: dict[str, Technique] = {
    t.name: t for t in (HARD, PCF_FILTER, PCF_LIGHT, PCSS_FILTER, VSM_FILTER, EVSM_FILTER, MSM_FILTER, SHADOW_VOLUMES)
}
#: The techniques --filter names (the others are drawn for the map method that names them).
FILTERS: tuple[str, ...] = tuple(n for n, t in TECHNIQUES.items() if t.selected_by == "filter")


def technique(name: str) -> Technique:
    """The registered technique `name`; InputError when there is none."""
    try:
        return TECHNIQUES[name]
    except KeyError:
        filters = (n for n, t in TECHNIQUES.items() if t.selected_by == "filter")
        raise InputError(f"--filter {name}: unknown filter (choose from {', '.join(filters)})") from None


def technique_for(config) -> Technique:
    """The technique a config draws: the one its map method names (`MapMethod.technique`:
    `--method shadow-volume`), else its --filter. InputError for a filter other than the
    default beside a method that draws its own technique (nothing to filter)."""
    method = METHODS.get(getattr(config, "method", ""))
    own = method.technique if method is not None else None
    if own is None:
        return technique(config.filter)
    if config.filter != FILTERS[0]:
        raise InputError(f"--filter {config.filter}: --method {method.name} draws its own hard shadows (no shadow "
                         f"map to filter); leave --filter at {FILTERS[0]}")
    return technique(own)


__all__ = ["FILTERS", "ShadowMapTechnique", "TECHNIQUES", "Technique", "technique", "technique_for"]
