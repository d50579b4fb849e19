"""What a shadow map must cover: the camera's view volume, clipped to the scene, as
a convex body (numpy only, float64).

- `view_frustum_corners`, `depth_range_of_points`, `visible_depth_range`,
  `turn_invariant_depth_range` (the sphere fit's: eye distances to the bounds): the
  camera's view volume, optionally between two eye depths (one cascade's slice),
  built with the project's one camera model;
- `clip_planes`, `box_planes`, `polytope_vertices`: convex polytopes as
  intersections of half-spaces (a clip matrix's volume, the scene box);
- `view_body`: the view volume (or a slice of it) intersected with the scene
  bounds (and e.g. a spot's frustum): the receivers a map must serve. Casters are
  added by each fit (its depth range reaches the light), not here.
"""

from __future__ import annotations

from dataclasses import replace
from itertools import combinations

import numpy as np

from shadowcheck.model.camera import gl_projection_matrix, gl_view_matrix
from shadowcheck.model.scene import View
from shadowcheck.shadowmaps.frames import box_corners, distance_to_box, project

# --- the camera's view volume ---------------------------------------------------------------


def view_frustum_corners(view: View, near: float | None = None, far: float | None = None) -> np.ndarray:
    """The 8 corners (scene frame, (8, 3)) of the camera's view volume between the
    eye depths `near` and `far` (default: the view's clip planes). Built by
    unprojecting the clip-space corners with the project's one camera model, so
    principal point and orthographic scale are honoured. Corners 0..3 lie on the
    near plane, 4..7 on the far plane."""
    n0, f0 = view.near, view.far
    near = n0 if near is None else near
    far = f0 if far is None else far
    inv = np.linalg.inv(gl_projection_matrix(view) @ gl_view_matrix(view))
    xy = np.array([[-1.0, -1.0], [1.0, -1.0], [-1.0, 1.0], [1.0, 1.0]])
    ndc_n = np.concatenate([xy, -np.ones((4, 1))], axis=1)
    ndc_f = np.concatenate([xy, np.ones((4, 1))], axis=1)
    pn, pf = project(inv, ndc_n), project(inv, ndc_f)
    # Eye depth is linear along every frustum edge (perspective and orthographic alike).
    s_near = (near - n0) / (f0 - n0)
    s_far = (far - n0) / (f0 - n0)
    return np.concatenate([pn + (pf - pn) * s_near, pn + (pf - pn) * s_far])


def depth_range_of_points(view: View, points: np.ndarray) -> tuple[float, float]:
    """Range of the view-axis depth (distance along the camera's forward axis) of points."""
    z = (np.asarray(points, np.float64) - view.eye) @ view.forward
    return float(z.min()), float(z.max())


def visible_depth_range(view: View, bounds: tuple[np.ndarray, np.ndarray]) -> tuple[float, float] | None:
    """The view's [near, far] clipped to the depth range of the scene bounds; None when
    the scene lies entirely outside the view's depth range."""
    zmin, zmax = depth_range_of_points(view, box_corners(*bounds))
    n, f = max(view.near, zmin), min(view.far, zmax)
    return (n, f) if f > n else None


def turn_invariant_depth_range(view: View, bounds) -> tuple[float, float] | None:
    """The view's [near, far] clipped to the eye's distances to the scene bounds (the
    nearest point and the farthest corner), which do not change as the camera turns
    (unlike the view-axis depth range of `visible_depth_range`): the splits of a
    sphere fit, so that its cascades keep their sizes when the camera looks around."""
    lo, hi = (np.asarray(b, np.float64) for b in bounds)
    far_corner = float(np.max(np.linalg.norm(box_corners(lo, hi) - view.eye, axis=1)))
    n, f = max(view.near, distance_to_box(view.eye, lo, hi)), min(view.far, far_corner)
    return (n, f) if f > n else None



# --- convex bodies: what a map must cover ---------------------------------------------------

#: Relative tolerance (of the scene size) for a point to count as inside a half-space
#: when the vertices of an intersection of half-spaces are enumerated.
BODY_TOLERANCE = 1e-9


def clip_planes(m: np.ndarray) -> np.ndarray:
    """The six half-spaces of a clip matrix's view volume, (6, 4): row r = (a, b, c, e)
    with a x + b y + c z + e >= 0 inside (-w <= x, y, z <= w, i.e. rows w +- x, w +- y,
    w +- z of m). Works for perspective and orthographic matrices alike."""
    m = np.asarray(m, np.float64)
    return np.array([m[3] + s * m[i] for i in range(3) for s in (1.0, -1.0)])


def box_planes(lo, hi) -> np.ndarray:
    """The six half-spaces of the box [lo, hi], (6, 4), in the `clip_planes` convention."""
    lo, hi = np.asarray(lo, np.float64), np.asarray(hi, np.float64)
    rows = []
    for a in range(3):
        e = np.zeros(3)
        e[a] = 1.0
        rows += [[*e, -lo[a]], [*(-e), hi[a]]]
    return np.array(rows)


def polytope_vertices(planes: np.ndarray, scale: float = 1.0) -> np.ndarray:
    """Vertices of the bounded convex polytope {p : a.p + e >= 0 for every row}, (k, 3)
    float64 (k = 0 when it is empty). Every triple of planes with a unique intersection
    point is solved; points inside all half-spaces (to BODY_TOLERANCE * scale) are kept
    and duplicates merged. Degenerate polytopes (a flat box, a single point) come out
    right: their vertices satisfy both of two opposite planes."""
    pl = np.asarray(planes, np.float64)
    norm = np.linalg.norm(pl[:, :3], axis=1)
    pl = pl[norm > 0] / norm[norm > 0, None]
    idx = np.array(list(combinations(range(len(pl)), 3)))
    if len(idx) == 0:
        return np.zeros((0, 3))
    a = pl[idx, :3]  # (T, 3, 3)
    e = -pl[idx, 3]
    det = np.linalg.det(a)
    ok = np.abs(det) > 1e-12
    pts = np.linalg.solve(a[ok], e[ok][..., None])[..., 0]
    tol = BODY_TOLERANCE * max(scale, 1.0)
    inside = np.all(pts @ pl[:, :3].T + pl[:, 3] >= -tol, axis=1)
    pts = pts[inside]
    if len(pts) == 0:
        return pts
    key = np.round(pts / (tol * 10.0)).astype(np.int64)
    _, first = np.unique(key, axis=0, return_index=True)
    return pts[np.sort(first)]


def _view_at(view: View, near: float, far: float) -> View:
    return replace(view, near=float(near), far=float(far))


def view_body(
    view: View, bounds: tuple[np.ndarray, np.ndarray], near: float | None = None, far: float | None = None,
    extra_planes: np.ndarray | None = None,
) -> np.ndarray:
    """Vertices (k, 3) of the body a shadow map must cover for the view between eye depths
    `near` and `far` (default: the visible depth range): the view volume of that slice
    intersected with the scene bounds (and with `extra_planes`, e.g. a spot light's
    frustum). Empty (0, 3) when they do not meet. Casters are added by each fit (its
    depth range reaches the light), not here."""
    rng = visible_depth_range(view, bounds) or (view.near, view.far)
    near = rng[0] if near is None else near
    far = rng[1] if far is None else far
    v = _view_at(view, near, far)
    planes = [clip_planes(gl_projection_matrix(v) @ gl_view_matrix(v)), box_planes(*bounds)]
    if extra_planes is not None:
        planes.append(np.asarray(extra_planes, np.float64))
    lo, hi = (np.asarray(b, np.float64) for b in bounds)
    scale = float(max(np.max(np.abs(lo)), np.max(np.abs(hi)), np.linalg.norm(hi - lo), far))
    return polytope_vertices(np.concatenate(planes), scale)
