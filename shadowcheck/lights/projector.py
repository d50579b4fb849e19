"""Projectors (Mitsuba's `projector` emitter): a point light limited to a rectangular
pyramid, the reciprocal of a perspective camera (`Light.frustum_tan`: its half-angle
tangents along its local x and y; their ratio is the irradiance texture's aspect).

Receivers outside the pyramid are OUTSIDE: the truth's float64 test takes the
direction from the light to the receiver into the light's local frame (`to_world`'s
inverse, as Mitsuba's `sample_direction` does) and keeps z > 0, |x| <= tx z,
|y| <= ty z; the pyramid is closed (Mitsuba's 0 <= uv <= 1). The irradiance texture's
values do not change visibility: texels that project no light still count as reached.
Shadow maps: one perspective map whose frustum is the pyramid
(`shadowmaps/projector.py`, the `uniform` method); no LiSPSM, no cascades. Resolve
variant LIGHT_PROJECTOR: the shader repeats the pyramid test with the uniforms of
`resolve_uniforms`.
"""

from __future__ import annotations

import numpy as np

from shadowcheck.lights.point import PointLight
from shadowcheck.model.scene import Light


def local_directions(light: Light, directions: np.ndarray) -> np.ndarray:
    """(N, 3) directions (from the light outwards) in the projector's local frame."""
    return np.asarray(directions, np.float64) @ np.linalg.inv(np.asarray(light.to_world, np.float64)[:3, :3]).T


def in_frustum(light: Light, local: np.ndarray) -> np.ndarray:
    """(N,) bool: local directions (or points relative to the light) inside the closed pyramid."""
    tx, ty = light.frustum_tan
    x, y, z = local[:, 0], local[:, 1], local[:, 2]
    with np.errstate(invalid="ignore"):  # nan directions (a receiver on the light) are outside
        return (z > 0.0) & (np.abs(x) <= tx * z) & (np.abs(y) <= ty * z)


class ProjectorLight(PointLight):
    name = "projector"
    define = "LIGHT_PROJECTOR"
    default_method = "uniform"

    def outside(self, light: Light, to_light: np.ndarray) -> np.ndarray:
        return ~in_frustum(light, local_directions(light, -to_light))

    def resolve_frame(self, light: Light, maps) -> tuple[np.ndarray, np.ndarray, float]:
        tx, ty = light.frustum_tan
        return (np.asarray(light.position, np.float64), maps.spaces[0].direction,
                float(1.0 / np.sqrt(1.0 + tx * tx + ty * ty)))  # the cone that holds the pyramid

    def resolve_uniforms(self, light: Light, maps) -> dict:
        # u_light_local: scene frame -> the light's local frame (a row-major 3x3, the
        # inverse of to_world's linear part; positions are taken relative to u_light_pos)
        inv = np.linalg.inv(np.asarray(light.to_world, np.float64)[:3, :3])
        return {"u_light_local": inv, "u_frustum_tan": tuple(float(t) for t in light.frustum_tan)}


PROJECTOR = ProjectorLight()
