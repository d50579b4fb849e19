"""Projectors: one perspective shadow map whose frustum is the projector's rectangular
pyramid (numpy only).

`projector_light_space`: the map's eye frame is the projector's own (its local +z the
axis, local y the map's up, so the map's rectangle lines up with the frustum's), its
clip matrix a rectangular perspective with the frustum's half-angle tangents
(`Light.frustum_tan`), near/far fitted to the scene bounds over the cone that holds the
pyramid (`frames.perspective_range`). A square N x N map covers the rectangle, so a
texel spans tx / ty times as much angle across as up.
"""

from __future__ import annotations

import numpy as np

from shadowcheck.errors import InputError
from shadowcheck.model.camera import perspective
from shadowcheck.model.scene import Light
from shadowcheck.shadowmaps.frames import NEAR_FRACTION, LightSpace, perspective_range
from shadowcheck.shadowmaps.spot import MAX_SPOT_CUTOFF_DEG


def projector_frame(light: Light) -> np.ndarray:
    """(3, 3) matrix whose columns are the map's unit right, up and the axis (the
    direction the light travels): Gram-Schmidt of to_world's z, then y; right = axis x up
    (Mitsuba's local x points left), so (right, up, -axis) is a right-handed GL eye frame."""
    m = np.asarray(light.to_world, np.float64)[:3, :3]
    z = m[:, 2] / np.linalg.norm(m[:, 2])
    y = m[:, 1] - (m[:, 1] @ z) * z
    y = y / np.linalg.norm(y)
    return np.stack([np.cross(z, y), y, z], axis=1)


def map_tangents(light: Light) -> tuple[float, float]:
    """Half-angle tangents (across, up) of the map frustum in `projector_frame`: the
    frustum's own for a rigid to_world; for a scaled or sheared one, the smallest
    symmetric frustum that holds the four edge directions."""
    tx, ty = light.frustum_tan
    edges = np.array([[sx * tx, sy * ty, 1.0] for sx in (-1, 1) for sy in (-1, 1)]) @ np.asarray(light.to_world)[:3, :3].T
    local = edges @ projector_frame(light)
    if not np.all(local[:, 2] > 0.0):
        raise InputError(f"light {light.index} ({light.name}): projector frustum does not lie in front of its axis")
    return float(np.max(np.abs(local[:, 0] / local[:, 2]))), float(np.max(np.abs(local[:, 1] / local[:, 2])))


def projector_light_space(light: Light, bounds: tuple[np.ndarray, np.ndarray], *,
                          near_fraction: float = NEAR_FRACTION) -> LightSpace:
    """Perspective map of a projector: its frustum (`map_tangents`), near/far fitted to
    the scene bounds. InputError when a half-angle exceeds MAX_SPOT_CUTOFF_DEG (one
    perspective map cannot cover it)."""
    if light.kind != "projector":
        raise InputError(f"light {light.index} ({light.name}): expected a projector, got {light.kind}")
    tan_x, tan_y = map_tangents(light)
    limit = np.tan(np.radians(MAX_SPOT_CUTOFF_DEG))
    if not (0.0 < tan_x <= limit and 0.0 < tan_y <= limit):
        fov = [float(np.degrees(2.0 * np.arctan(t))) for t in (tan_x, tan_y)]
        raise InputError(f"light {light.index} ({light.name}): projector field of view {fov[0]:.4g} x {fov[1]:.4g} deg; "
                         f"each must be in (0, {2 * MAX_SPOT_CUTOFF_DEG:g}] for one perspective shadow map")
    frame = projector_frame(light)
    origin = np.asarray(light.position, np.float64)
    view = np.eye(4)  # GL eye frame: x = frame x, y = frame y, looking along -z_gl = +axis
    rot = np.stack([frame[:, 0], frame[:, 1], -frame[:, 2]], axis=1)
    view[:3, :3] = rot.T
    view[:3, 3] = -rot.T @ origin
    cos_cone = 1.0 / np.sqrt(1.0 + tan_x * tan_x + tan_y * tan_y)
    near, far = perspective_range(origin, *bounds, cos_cone, near_fraction=near_fraction)
    return LightSpace(
        kind="perspective",
        view=view,
        proj=perspective(float(np.degrees(2.0 * np.arctan(tan_y))), tan_x / tan_y, near, far),
        near=near,
        far=far,
        origin=origin,
        direction=frame[:, 2].copy(),
        params={"frustum_tan": (tan_x, tan_y)},
    )
