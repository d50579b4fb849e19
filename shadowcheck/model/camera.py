"""One camera model for both renderers (numpy only, float64).

Pixel convention (design invariant 2): pixel (row j, column i) of a W x H
image is sampled at its centre, film coordinates s = ((i + 0.5) / W,
(j + 0.5) / H); row 0 is the top of the image everywhere in the project.

Mitsuba's camera frame has local +z forward, +y up and +x pointing to the
*left* of the image; its perspective sensor maps film sample s to the local
direction of s + principal_point_offset. OpenGL's eye frame has +x right and
looks along -z. `gl_view_matrix` turns one into the other with a 180-degree
rotation about y, so the two agree on every pixel centre.
"""

from __future__ import annotations

import numpy as np

from shadowcheck.model.scene import View

# Mitsuba local camera frame -> OpenGL eye frame (x left -> x right, z forward -> -z).
_MITSUBA_TO_GL = np.diag([-1.0, 1.0, -1.0, 1.0])


def film_samples(width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    """Film coordinates of the pixel centres: (H, W) arrays sx, sy in (0, 1)."""
    sx = (np.arange(width, dtype=np.float64) + 0.5) / width
    sy = (np.arange(height, dtype=np.float64) + 0.5) / height
    return np.meshgrid(sx, sy)


def tan_half_fov(view: View) -> tuple[float, float]:
    tx = float(np.tan(np.radians(view.fov_x_deg) / 2.0))
    return tx, tx / view.aspect


def primary_rays(view: View, rows=None) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Rays through every pixel centre, in the scene frame.

    Returns origins (H, W, 3), unit directions (H, W, 3), and the ray-parameter
    range (t_min, t_max), each (H, W), that corresponds to the near and far
    clip planes (which clip on the distance along the view axis, like GL).
    rows: only these image rows (an index array; (len(rows), W, ...) outputs,
    the same values as those rows of the whole image).
    """
    if rows is None:
        sx, sy = film_samples(view.width, view.height)
    else:  # only those rows' samples (the same values; no (H, W) grid for a few rows)
        sx = (np.arange(view.width, dtype=np.float64) + 0.5) / view.width
        sy = (np.asarray(rows, dtype=np.float64) + 0.5) / view.height
        sx, sy = np.meshgrid(sx, sy)
    m = view.to_world
    m3 = m[:3, :3]
    if view.kind == "perspective":
        tx, ty = tan_half_fov(view)
        ox, oy = view.principal_point
        local = np.stack(
            [(1.0 - 2.0 * (sx + ox)) * tx, (1.0 - 2.0 * (sy + oy)) * ty, np.ones_like(sx)], axis=-1
        )
        origins = np.broadcast_to(m[:3, 3], local.shape).copy()
    else:
        local_o = np.stack([1.0 - 2.0 * sx, (1.0 - 2.0 * sy) / view.aspect, np.zeros_like(sx)], axis=-1)
        origins = local_o @ m3.T + m[:3, 3]
        local = np.broadcast_to(np.array([0.0, 0.0, 1.0]), local_o.shape)
    world = local @ m3.T
    per_unit_z = np.linalg.norm(world, axis=-1)  # world length of one local z unit along the ray
    directions = world / per_unit_z[..., None]
    return origins, directions, view.near * per_unit_z, view.far * per_unit_z


def gl_view_matrix(view: View) -> np.ndarray:
    """Scene frame -> OpenGL eye frame (4x4 float64)."""
    return _MITSUBA_TO_GL @ np.linalg.inv(view.to_world)


def gl_projection_matrix(view: View) -> np.ndarray:
    """OpenGL clip matrix that puts pixel centres where `primary_rays` shoots."""
    n, f = view.near, view.far
    p = np.zeros((4, 4))
    if view.kind == "perspective":
        tx, ty = tan_half_fov(view)
        ox, oy = view.principal_point
        p[0, 0], p[0, 2] = 1.0 / tx, 2.0 * ox
        p[1, 1], p[1, 2] = 1.0 / ty, -2.0 * oy
        p[2, 2], p[2, 3] = -(f + n) / (f - n), -2.0 * f * n / (f - n)
        p[3, 2] = -1.0
    else:
        p[0, 0] = 1.0
        p[1, 1] = view.aspect
        p[2, 2], p[2, 3] = -2.0 / (f - n), -(f + n) / (f - n)
        p[3, 3] = 1.0
    return p


def eye_depth(view: View, positions: np.ndarray) -> np.ndarray:
    """Depth as the project reports it: distance from the eye (perspective) or from
    the image plane (orthographic), in scene units. positions: (..., 3)."""
    rel = positions.astype(np.float64) - view.eye
    if view.kind == "perspective":
        return np.linalg.norm(rel, axis=-1)
    return rel @ view.forward


def mitsuba_look_at(eye, target, up) -> np.ndarray:
    """Mitsuba's look_at camera-to-world matrix (columns: left, up, forward, eye),
    float64: the `View.to_world` a scene's <lookat> gives."""
    eye, target, up = (np.asarray(v, np.float64) for v in (eye, target, up))
    f = target - eye
    f /= np.linalg.norm(f)
    left = np.cross(up, f)
    left /= np.linalg.norm(left)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = left, np.cross(f, left), f, eye
    return m


def look_at(eye, target, up) -> np.ndarray:
    """OpenGL-style view matrix (world -> eye frame looking along -z), float64."""
    eye, target, up = (np.asarray(v, np.float64) for v in (eye, target, up))
    f = target - eye
    f /= np.linalg.norm(f)
    s = np.cross(f, up)
    if np.linalg.norm(s) < 1e-12:  # up parallel to the view direction: pick any other up
        s = np.cross(f, [1.0, 0.0, 0.0] if abs(f[0]) < 0.9 else [0.0, 1.0, 0.0])
    s /= np.linalg.norm(s)
    u = np.cross(s, f)
    m = np.eye(4)
    m[0, :3], m[1, :3], m[2, :3] = s, u, -f
    m[:3, 3] = -m[:3, :3] @ eye
    return m


def perspective(fov_y_deg: float, aspect: float, near: float, far: float) -> np.ndarray:
    """OpenGL perspective clip matrix (gluPerspective), float64."""
    t = 1.0 / np.tan(np.radians(fov_y_deg) / 2.0)
    p = np.zeros((4, 4))
    p[0, 0], p[1, 1] = t / aspect, t
    p[2, 2], p[2, 3] = -(far + near) / (far - near), -2.0 * far * near / (far - near)
    p[3, 2] = -1.0
    return p


def orthographic(left, right, bottom, top, near, far) -> np.ndarray:
    """OpenGL orthographic clip matrix (glOrtho), float64."""
    p = np.eye(4)
    p[0, 0], p[0, 3] = 2.0 / (right - left), -(right + left) / (right - left)
    p[1, 1], p[1, 3] = 2.0 / (top - bottom), -(top + bottom) / (top - bottom)
    p[2, 2], p[2, 3] = -2.0 / (far - near), -(far + near) / (far - near)
    return p
