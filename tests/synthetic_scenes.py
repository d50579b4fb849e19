"""Hand-built scenes with analytic answers, shared by the raster and shadow-map tests:
a plane and a box, a perspective view, one light of each kind, and the float64 ray/box
classification of every pixel (independent of both renderers)."""

from __future__ import annotations

import numpy as np

from shadowcheck.model import camera
from shadowcheck.model.buffers import BACKGROUND, FACING_AWAY, LIT, OUTSIDE, SHADOWED, GBuffer
from shadowcheck.model.camera import primary_rays
from shadowcheck.model.scene import Light, Mesh, Scene, View
from shadowcheck.shadowmaps.frames import box_corners

#: analytic shadow classification is trusted only this far (scene units) from the
#: shadow boundary (several texels at the tested resolutions).
BOUNDARY_MARGIN = 0.05
#: ... and this far (radians) from the spot cone and from n.l = 0.
ANGLE_MARGIN = 1e-3

PLANE_HALF = 4.0
BOX_LO = np.array([-0.5, 0.0, -0.5])
BOX_HI = np.array([0.5, 1.0, 0.5])


def mitsuba_to_world(eye, target, up):
    """Mitsuba's look_at camera frame: columns (left, up, forward, eye)."""
    return camera.mitsuba_look_at(eye, target, up)


def plane_mesh(shape_id=0, half=PLANE_HALF):
    v = np.array([[-half, 0, -half], [half, 0, -half], [half, 0, half], [-half, 0, half]], np.float32)
    return Mesh("plane", shape_id, v, np.array([[0, 1, 2], [0, 2, 3]], np.int32), "rectangle")


def box_mesh(shape_id=1, lo=BOX_LO, hi=BOX_HI):
    corners = box_corners(lo, hi).astype(np.float32)  # corner k: bit a of k selects hi on axis a
    faces = []
    for axis in range(3):
        for side in (0, 1):
            ks = [k for k in range(8) if ((k >> axis) & 1) == side]  # the 4 corners of this face
            a, b, c, d = ks  # ordered by the two other bits: (0,0), (1,0), (0,1), (1,1)
            faces += [[a, b, d], [a, d, c]]
    return Mesh("box", shape_id, corners, np.array(faces, np.int32), "cube")


def perspective_view(width=160, height=120, eye=(0.0, 6.0, 8.0), target=(0.0, 0.0, 0.0), fov=50.0):
    return View("cam", "perspective", mitsuba_to_world(eye, target, (0.0, 1.0, 0.0)), width, height, 0.1, 100.0, fov_x_deg=fov)


SPOT_POS = np.array([2.5, 3.0, 1.0])
SPOT = Light(0, "spot", "spot", position=SPOT_POS, direction=-SPOT_POS / np.linalg.norm(SPOT_POS), cutoff_deg=40.0)
SUN_DIR = np.array([-0.6, -1.0, 0.5]) / np.linalg.norm([-0.6, -1.0, 0.5])
SUN = Light(1, "sun", "directional", direction=SUN_DIR)
POINT = Light(2, "bulb", "point", position=np.array([1.2, 2.0, 0.8]))
#: a projector above the box, 16:9, its frustum's edges on the plane (lights/projector.py)
PROJECTOR_POS = np.array([1.5, 4.0, 1.0])
PROJECTOR = Light(3, "slide", "projector", position=PROJECTOR_POS, direction=-PROJECTOR_POS / np.linalg.norm(PROJECTOR_POS),
                  to_world=camera.mitsuba_look_at(PROJECTOR_POS, [0.0, 0.0, 0.0], [0.0, 0.0, -1.0]),
                  frustum_tan=(0.6, 0.3375))


def box_scene(view):
    return Scene("box-on-plane", (plane_mesh(), box_mesh()), (view,), (SPOT, SUN, POINT))


# --- independent float64 geometry ----------------------------------------------------------


def slab(o, d, lo, hi):
    """Entry/exit ray parameters of rays o + t d against the box [lo, hi]."""
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / d
        t0, t1 = (lo - o) * inv, (hi - o) * inv
    tn = np.max(np.nan_to_num(np.minimum(t0, t1), nan=-np.inf), axis=-1)
    tf = np.min(np.nan_to_num(np.maximum(t0, t1), nan=np.inf), axis=-1)
    return tn, tf


def analytic_gbuffer(view):
    """Nearest hit of every primary ray with the plane y = 0 (|x|, |z| <= 4) and the box."""
    o, d, tmin, tmax = primary_rays(view)
    with np.errstate(divide="ignore", invalid="ignore"):
        tp = -o[..., 1] / d[..., 1]
    hp = o + tp[..., None] * d
    plane_ok = (tp > tmin) & (tp < tmax) & (np.abs(hp[..., 0]) <= PLANE_HALF) & (np.abs(hp[..., 2]) <= PLANE_HALF)
    tn, tf = slab(o, d, BOX_LO, BOX_HI)
    box_ok = (tn <= tf) & (tn > tmin) & (tn < tmax)
    t = np.where(box_ok & (~plane_ok | (tn < tp)), tn, np.where(plane_ok, tp, np.inf))
    shape = np.where(np.isinf(t), -1, np.where(box_ok & (t == tn), 1, 0))
    pos = o + np.where(np.isinf(t), np.nan, t)[..., None] * d
    return shape, pos


def analytic_states(gb: GBuffer, light: Light, margin: float):
    """Light states from segment/box tests on the G-buffer's own receivers, and a mask of
    pixels that are unambiguous (more than `margin` from every decision boundary)."""
    p = gb.position.astype(np.float64)
    n = gb.normal.astype(np.float64)
    cov = gb.shape_id >= 0
    if light.kind == "directional":
        to_light = np.broadcast_to(-light.direction, p.shape)
        dist = np.full(gb.shape, 1e3)
    else:
        v = light.position - p
        dist = np.linalg.norm(v, axis=-1)
        to_light = v / dist[..., None]
    cos_nl = np.einsum("...i,...i->...", n, to_light)
    state = np.full(gb.shape, BACKGROUND, np.uint8)
    sure = ~cov.copy()
    state[cov & (cos_nl <= 0)] = FACING_AWAY
    sure |= cov & (np.abs(cos_nl) > ANGLE_MARGIN)
    lightable = cov & (cos_nl > 0)
    if light.kind == "spot":
        cos_axis = np.einsum("...i,i->...", -to_light, light.direction)
        inside = cos_axis >= np.cos(np.radians(light.cutoff_deg))
        state[lightable & ~inside] = OUTSIDE
        sure &= ~lightable | (np.abs(np.arccos(np.clip(cos_axis, -1, 1)) - np.radians(light.cutoff_deg)) > ANGLE_MARGIN)
        lightable &= inside
    on_plane = gb.shape_id == 0  # the convex box never shadows itself
    tn, tf = slab(p, to_light, BOX_LO + margin, BOX_HI - margin)
    hit_inner = on_plane & (tn <= tf) & (tf > 0) & (tn < dist)
    tn, tf = slab(p, to_light, BOX_LO - margin, BOX_HI + margin)
    hit_outer = on_plane & (tn <= tf) & (tf > 0) & (tn < dist)
    state[lightable] = LIT
    state[lightable & hit_inner] = SHADOWED
    if margin > 0:
        sure &= ~(lightable & hit_outer & ~hit_inner)
    else:
        state[lightable & hit_outer] = SHADOWED
    return state, sure
