"""Light kinds as strategies: one module per kind, one registry (numpy only; may use
shadowcheck.model and shadowcheck.shadowmaps).

`light_kind(light)` is the `LightKind` that answers every question a stage asks of
a light (base.py: directions and distances, which receivers are outside it, the
truth's shadow rays, the resolve shader variant, the light frame of the resolve
pass, its default shadow maps, the map methods that apply to it). `LIGHT_KINDS`
maps each kind's name (`Light.kind`, the Mitsuba emitter plugin) to it, in the
order the loader lists supported emitters.

| module           | kind          | maps by default                |
| ---------------- | ------------- | ------------------------------ |
| `point.py`       | point         | six cube faces (`cube`)        |
| `spot.py`        | spot          | one perspective map (`uniform`)|
| `directional.py` | directional   | one orthographic fit (`uniform`)|
| `area.py`        | area          | none itself: its hard proxy's (`AreaLight.proxy`) |
| `projector.py`   | projector     | one rectangular perspective map (`uniform`) |

A new kind: one module with a `LightKind` subclass, one line below.
"""

from __future__ import annotations

from shadowcheck.lights.area import AREA
from shadowcheck.lights.base import LightKind
from shadowcheck.lights.directional import DIRECTIONAL
from shadowcheck.lights.point import POINT
from shadowcheck.lights.projector import PROJECTOR
from shadowcheck.lights.spot import SPOT
from shadowcheck.model.scene import Light

#: Every light kind by name.
LIGHT_KINDS: dict[str, LightKind] = {k.name: k for k in (POINT, SPOT, DIRECTIONAL, AREA, PROJECTOR)}


def light_kind(light: Light | str) -> LightKind:
    """The kind of a light (or of a kind name). ValueError for a kind nobody registered
    (the loader only makes lights of registered kinds)."""
    name = light if isinstance(light, str) else light.kind
    try:
        return LIGHT_KINDS[name]
    except KeyError:
        raise ValueError(f"unknown light kind {name!r} (known: {', '.join(LIGHT_KINDS)})") from None


__all__ = ["LIGHT_KINDS", "LightKind", "light_kind"]
