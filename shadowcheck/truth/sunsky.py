"""Mitsuba's `sunsky` emitter for a shadow validator: its sky is an environment (ignored,
like `envmap` / `constant`), its sun a directional light.

Mitsuba computes the sun's direction itself (from `latitude` / `longitude` / `timezone`
and the date and time, or an explicit `sun_direction`) and exposes it through
`mi.traverse` as `sun_direction`: the world-space unit vector *towards* the sun, the
emitter's `to_world` already applied (checked against the emitter's own radiance, which
peaks there). The sun's disc (Mitsuba's aperture 0.5358 deg, a 0.27 deg radius) is
treated as a point: the shadow is hard where the true one has a narrow penumbra.
"""

from __future__ import annotations

import numpy as np

from shadowcheck.model.scene import Light, frame_about

PLUGINS = ("sunsky",)
CLASS_NAMES = {"SunskyEmitter": "sunsky"}
SUN_RADIUS_DEG = 0.5358 / 2  # Mitsuba's sunsky: SUN_APERTURE (the disc's diameter) 0.5358 deg


def sun_light(mi, emitter, index: int, name: str, where: str) -> tuple[Light | None, str]:
    """The sun of a sunsky emitter as the directional Light `index` (None when it casts no
    shadow: `sun_scale` 0, or the sun below the horizon), and the warning line to print."""
    params = mi.traverse(emitter)
    scale = float(np.asarray(params["sun_scale"]).ravel()[0])
    towards = np.asarray(params["sun_direction"], np.float64).ravel()[:3]
    norm = float(np.linalg.norm(towards))
    if scale <= 0.0:
        return None, f"{where}: sunsky '{name}' has sun_scale 0: only its sky, ignored like an environment map"
    if not np.isfinite(towards).all() or norm == 0.0:
        return None, f"{where}: sunsky '{name}' has no sun direction: ignored like an environment map"
    towards = towards / norm
    if not _lit(mi, emitter, towards):
        return None, (f"{where}: sunsky '{name}': the sun is below the horizon (it lights nothing): "
                      "ignored like an environment map")
    travel = -towards
    to_world = np.eye(4)
    to_world[:3, :3] = frame_about(travel)
    light = Light(index=index, name=name, kind="directional", direction=travel, to_world=to_world)
    note = (f"{where}: sunsky '{name}': its sky is ignored like an environment map; its sun is directional light "
            f"{index} travelling along ({travel[0]:.4f}, {travel[1]:.4f}, {travel[2]:.4f}), its angular size "
            f"({SUN_RADIUS_DEG:.2f} deg radius) treated as a point (hard shadow)")
    return light, note


def _lit(mi, emitter, towards: np.ndarray) -> bool:
    """Whether the emitter sends any radiance along -towards (Mitsuba's emitter eval sees the
    direction -si.wi): zero when the sun is below the emitter's horizon."""
    import drjit as dr

    si = dr.zeros(mi.SurfaceInteraction3f)
    si.wi = mi.Vector3f(*(float(-x) for x in towards))
    value = np.asarray(emitter.eval(si), np.float64).ravel()
    return bool(np.isfinite(value).all() and value.max() > 0.0)
