"""Triangle meshes for Mitsuba's analytic shapes (numpy only, float64).

Design invariant 1: both renderers see the identical triangles, so analytic
shapes are tessellated once, at load. The unit shapes match Mitsuba's own
object-space definitions; the shape's ``to_world`` (which for sphere, disk and
cylinder already carries centre/radius/p0/p1) is applied afterwards, in
float64, with `transform_mesh`.

- unit sphere: radius 1 at the origin;
- unit disk: radius 1 in the z = 0 plane, normal +z;
- unit cylinder: radius 1 around the z axis, z in [0, 1], open ends (Mitsuba's
  cylinder has no caps).

Every face is wound counter-clockwise seen from outside (right-hand normal
points outward; +z for the disk). Vertices lie *on* the analytic surface, so
a tessellated silhouette lies inside the true one by at most the chord error
(sagitta) `chord_error(segments)` of a unit circle.

Bump `TESSELLATION_VERSION` whenever any of this changes: it is part of the
scene content hash, so cached truth made with other triangles is not reused.
"""

from __future__ import annotations

import numpy as np

TESSELLATION_VERSION = "1"

# Segment counts. The sagitta of a chord spanning 2*pi/N on a unit circle is
# 1 - cos(pi/N): for N = 256 it is 7.5e-5 radius, so a sphere filling a
# 2048-px-wide image (radius 1024 px) deviates from its true silhouette by
# <= 0.08 px. SPHERE_RINGS = 128 bands from pole to pole give a latitude step
# of pi/128, i.e. the same chord error along the meridians.
SPHERE_SEGMENTS = 256
SPHERE_RINGS = 128
DISK_SEGMENTS = 256
CYLINDER_SEGMENTS = 256

ANALYTIC_SHAPES = ("sphere", "disk", "cylinder")


def chord_error(segments: int) -> float:
    """Largest distance between a unit circle and its inscribed regular N-gon."""
    return float(1.0 - np.cos(np.pi / segments))


def _circle(segments: int) -> tuple[np.ndarray, np.ndarray]:
    phi = 2.0 * np.pi * np.arange(segments, dtype=np.float64) / segments
    return np.cos(phi), np.sin(phi)


def unit_sphere(segments: int = SPHERE_SEGMENTS, rings: int = SPHERE_RINGS) -> tuple[np.ndarray, np.ndarray]:
    """UV sphere of radius 1: (vertices (V, 3) float64, faces (F, 3) int32), outward winding.

    Vertex 0 is the north pole (+z), vertex 1 the south pole, then rings-1
    latitude circles of `segments` vertices each. F = 2 * segments * (rings - 1).
    """
    if segments < 3 or rings < 2:
        raise ValueError("unit_sphere needs segments >= 3 and rings >= 2")
    theta = np.pi * np.arange(1, rings, dtype=np.float64) / rings  # polar angle of the inner circles
    c, s = _circle(segments)
    st, ct = np.sin(theta)[:, None], np.cos(theta)[:, None]
    ring_v = np.stack([st * c, st * s, np.broadcast_to(ct, (rings - 1, segments))], axis=-1).reshape(-1, 3)
    vertices = np.concatenate([[[0.0, 0.0, 1.0], [0.0, 0.0, -1.0]], ring_v])

    def vid(r, k):  # vertex index of ring r (0 = nearest the north pole), segment k
        return 2 + r * segments + (k % segments)

    k = np.arange(segments)
    north = np.stack([np.zeros(segments, np.int64), vid(0, k), vid(0, k + 1)], axis=-1)
    last = rings - 2
    south = np.stack([np.ones(segments, np.int64), vid(last, k + 1), vid(last, k)], axis=-1)
    r, kk = np.meshgrid(np.arange(rings - 2), k, indexing="ij")
    r, kk = r.ravel(), kk.ravel()
    a, b, c2, d = vid(r, kk), vid(r, kk + 1), vid(r + 1, kk), vid(r + 1, kk + 1)
    quads = np.concatenate([np.stack([a, c2, d], -1), np.stack([a, d, b], -1)])
    faces = np.concatenate([north, quads, south]).astype(np.int32)
    return vertices, faces


def unit_disk(segments: int = DISK_SEGMENTS) -> tuple[np.ndarray, np.ndarray]:
    """Fan-triangulated unit disk in z = 0 with normal +z: vertex 0 is the centre."""
    if segments < 3:
        raise ValueError("unit_disk needs segments >= 3")
    c, s = _circle(segments)
    vertices = np.concatenate([[[0.0, 0.0, 0.0]], np.stack([c, s, np.zeros(segments)], -1)])
    k = np.arange(segments)
    faces = np.stack([np.zeros(segments, np.int64), 1 + k, 1 + (k + 1) % segments], -1).astype(np.int32)
    return vertices, faces


def unit_cylinder(segments: int = CYLINDER_SEGMENTS) -> tuple[np.ndarray, np.ndarray]:
    """Open unit cylinder: radius 1 around z, z in [0, 1], outward (radial) winding.

    Vertices 0..N-1 are the bottom circle (z = 0), N..2N-1 the top one.
    """
    if segments < 3:
        raise ValueError("unit_cylinder needs segments >= 3")
    c, s = _circle(segments)
    vertices = np.concatenate([np.stack([c, s, np.zeros(segments)], -1), np.stack([c, s, np.ones(segments)], -1)])
    k = np.arange(segments)
    k1 = (k + 1) % segments
    b0, b1, t0, t1 = k, k1, segments + k, segments + k1
    faces = np.concatenate([np.stack([b0, b1, t1], -1), np.stack([b0, t1, t0], -1)]).astype(np.int32)
    return vertices, faces


def unit_shape(kind: str) -> tuple[np.ndarray, np.ndarray]:
    """The unit tessellation of an analytic Mitsuba shape ('sphere', 'disk', 'cylinder')."""
    if kind == "sphere":
        return unit_sphere()
    if kind == "disk":
        return unit_disk()
    if kind == "cylinder":
        return unit_cylinder()
    raise ValueError(f"no tessellation for shape type {kind!r} (have: {', '.join(ANALYTIC_SHAPES)})")


def transform_mesh(vertices: np.ndarray, faces: np.ndarray, matrix: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Apply a 4x4 affine matrix in float64.

    Returns (vertices (V, 3) float64, faces (F, 3) int32). A mirroring matrix
    (negative determinant) would turn the winding inside out, so the faces are
    reversed then to stay outward.
    """
    m = np.asarray(matrix, np.float64)
    v = np.asarray(vertices, np.float64) @ m[:3, :3].T + m[:3, 3]
    f = np.asarray(faces, np.int32)
    if np.linalg.det(m[:3, :3]) < 0:
        f = f[:, ::-1].copy()
    return v, f


def face_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Unnormalised right-hand face normals (F, 3) float64 (length = twice the area)."""
    v = np.asarray(vertices, np.float64)
    p0, p1, p2 = v[faces[:, 0]], v[faces[:, 1]], v[faces[:, 2]]
    return np.cross(p1 - p0, p2 - p0)


def triangle_areas(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area of each face (F,) float64."""
    return 0.5 * np.linalg.norm(face_normals(vertices, faces), axis=-1)


# ----------------------------------------------------------------------------- curves
# Mitsuba's curves (bsplinecurve, linearcurve) are Embree/OptiX "round" curves: the surface
# swept by a sphere whose centre c(u) and radius r(u) follow the curve (uniform cubic
# B-spline of the control points and radii, or their polyline), so segments join smoothly and
# a linear curve's joints and ends are spheres. Tubes here follow that sweep: each ring is
# the sweep's characteristic circle at u (where the sphere of radius r(u) touches the
# envelope: centre c - r r' c'/|c'|^2, radius r sqrt(1 - r'^2/|c'|^2)), with vertices on it.

#: Vertices around a curve's tube: the silhouette lies inside the true one by at most
#: chord_error(16) = 1.9 % of the radius (0.02 px for a hair 2 px wide).
CURVE_SIDES = 16
#: Rings per B-spline segment (the centreline between them is a chord of the cubic).
BSPLINE_SAMPLES = 8
#: Latitude rings of a linear curve's joint spheres (pole to pole) and of the caps.
CURVE_SPHERE_RINGS = 8
CURVE_SHAPES = ("bsplinecurve", "linearcurve")


def _bspline(points: np.ndarray, radii: np.ndarray, u: np.ndarray):
    """Position, radius and their derivatives of the uniform cubic B-spline segment with
    control points points[0..3] (4, 3) and radii (4,) at parameters u (K,)."""
    u = u[:, None]
    b = np.concatenate([(1 - u) ** 3, 3 * u**3 - 6 * u**2 + 4, -3 * u**3 + 3 * u**2 + 3 * u + 1, u**3], 1) / 6.0
    db = np.concatenate([-3 * (1 - u) ** 2, 9 * u**2 - 12 * u, -9 * u**2 + 6 * u + 3, 3 * u**2], 1) / 6.0
    return b @ points, b @ radii, db @ points, db @ radii


def _perpendicular(t: np.ndarray) -> np.ndarray:
    a = np.array([0.0, 0.0, 1.0]) if abs(t[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    n = np.cross(t, a)
    return n / np.linalg.norm(n)


def _rings(centres, radii, tangents, sides: int) -> np.ndarray:
    """(K, sides, 3) ring vertices: circles of `radii` around `centres` perpendicular to
    `tangents` (unit), with a frame carried along the curve by projection (no twist)."""
    n1 = _perpendicular(tangents[0])
    phi = 2.0 * np.pi * np.arange(sides) / sides
    out = np.empty((len(centres), sides, 3))
    for k in range(len(centres)):
        t = tangents[k]
        m = n1 - np.dot(n1, t) * t
        n1 = m / np.linalg.norm(m) if np.linalg.norm(m) > 1e-12 else _perpendicular(t)
        n2 = np.cross(t, n1)
        out[k] = centres[k] + radii[k] * (np.cos(phi)[:, None] * n1 + np.sin(phi)[:, None] * n2)
    return out


def _tube_faces(rings: int, sides: int, first: int = 0) -> np.ndarray:
    """Quads (two triangles each) between consecutive rings of `sides` vertices."""
    r, k = np.meshgrid(np.arange(rings - 1), np.arange(sides), indexing="ij")
    r, k = r.ravel(), k.ravel()
    a, b = first + r * sides + k, first + r * sides + (k + 1) % sides
    c, d = a + sides, b + sides
    return np.concatenate([np.stack([a, b, d], -1), np.stack([a, d, c], -1)])


def _characteristic(c, r, dc, dr):
    """Centre, radius and unit axis of the sweep's characteristic circle (see above); where
    the sphere swallows its neighbours (|r'| >= |c'|) the circle shrinks to the centre."""
    speed2 = np.einsum("ij,ij->i", dc, dc)
    ok = speed2 > 0.0
    t = np.where(ok[:, None], dc / np.sqrt(np.where(ok, speed2, 1.0))[:, None], 0.0)
    ratio = np.where(ok, dr * dr / np.where(ok, speed2, 1.0), 1.0)
    radius = r * np.sqrt(np.clip(1.0 - ratio, 0.0, 1.0))
    centre = c - np.where(ok, r * dr / np.where(ok, speed2, 1.0), 0.0)[:, None] * dc
    return centre, radius, t, ok


def _sphere(centre, radius, sides, rings):
    v, f = unit_sphere(sides, rings)
    return centre + radius * v, f


def _cap(centre, radius, axis, sides, rings, ring_vertices):
    """A hemisphere closing a tube: from its last ring (`ring_vertices`, on the sphere of
    `radius` around `centre`) to the pole centre + radius * axis (unit, outward)."""
    rel = ring_vertices - centre
    along = rel @ axis
    radial = rel - along[:, None] * axis
    start = np.arcsin(np.clip(along / radius, -1.0, 1.0)).mean() if radius > 0 else 0.0
    alphas = start + (np.pi / 2 - start) * np.arange(1, rings) / rings
    rn = np.linalg.norm(radial, axis=1, keepdims=True)
    unit = np.where(rn > 0, radial / np.where(rn > 0, rn, 1.0), 0.0)
    rings_v = [centre + radius * (np.cos(a) * unit + np.sin(a) * axis) for a in alphas]
    return np.concatenate(rings_v) if rings_v else np.zeros((0, 3)), centre + radius * axis


def _tube_with_flat_ends(rings: np.ndarray, ends: np.ndarray):
    """Vertices and faces of a tube through `rings` (K, sides, 3) closed by flat fans around
    ends[0] and ends[1] (the first and last rings' centres), wound outward."""
    k_rings, sides = rings.shape[:2]
    verts = np.concatenate([rings.reshape(-1, 3), ends])
    first, last = len(verts) - 2, len(verts) - 1
    k = np.arange(sides)
    start = np.stack([np.full(sides, first), (k + 1) % sides, k], -1)
    base = (k_rings - 1) * sides
    end = np.stack([np.full(sides, last), base + k, base + (k + 1) % sides], -1)
    return verts, np.concatenate([_tube_faces(k_rings, sides), start, end])


def _tube_with_caps(rings: np.ndarray, centres, radii, tangents, sides: int, caps: int):
    """Vertices and faces of a tube through `rings` (K, sides, 3), closed at both ends by
    hemispheres of the end spheres (centres[0/-1], radii[0/-1]), wound outward."""
    verts = [rings.reshape(-1, 3)]
    faces = [_tube_faces(len(rings), sides)]
    count = len(verts[0])
    for end, axis_sign in ((0, -1.0), (len(rings) - 1, 1.0)):
        ring = rings[end]
        cap_v, pole = _cap(centres[end], radii[end], axis_sign * tangents[end], sides, caps, ring)
        layers = len(cap_v) // sides
        base = end * sides
        ring_ids = [np.arange(base, base + sides)] + [count + j * sides + np.arange(sides) for j in range(layers)]
        verts += [cap_v, pole[None]]
        pole_id = count + len(cap_v)
        count = pole_id + 1
        k = np.arange(sides)
        first_face = len(faces)
        for a_ids, b_ids in zip(ring_ids[:-1], ring_ids[1:]):
            faces.append(np.stack([a_ids[k], a_ids[(k + 1) % sides], b_ids[(k + 1) % sides]], -1))
            faces.append(np.stack([a_ids[k], b_ids[(k + 1) % sides], b_ids[k]], -1))
        last = ring_ids[-1]
        faces.append(np.stack([last[k], last[(k + 1) % sides], np.full(sides, pole_id)], -1))
        if axis_sign < 0:  # the start cap runs against the tube's direction: turn its faces outward
            for j in range(first_face, len(faces)):
                faces[j] = faces[j][:, ::-1]
    return np.concatenate(verts), np.concatenate(faces)


def curve_tubes(kind: str, control_points: np.ndarray, segment_starts: np.ndarray, *, sides: int = CURVE_SIDES,
                samples: int = BSPLINE_SAMPLES, sphere_rings: int = CURVE_SPHERE_RINGS) -> tuple[np.ndarray, np.ndarray]:
    """Triangles of Mitsuba curves: (vertices (V, 3) float64, faces (F, 3) int64).

    kind: 'bsplinecurve' (segment i uses control points i..i+3) or 'linearcurve' (i, i+1);
    control_points (N, 4): x, y, z, radius (as Mitsuba's `control_points` parameter, already
    in world space); segment_starts: Mitsuba's `segment_indices`. Consecutive starts form one
    curve. A B-spline curve is one tube of `samples` rings per segment closed by flat ends
    (as Mitsuba's ends: cut perpendicular to the curve); a linear curve is a cone per segment (tangent to the spheres at its ends) and a
    sphere at every control point (joints and ends). Triangles per segment: B-spline
    2 * sides * samples (+ sides per curve end); linear
    2 * sides + a sphere of 2 * sides * (sphere_rings - 1) per control point.
    """
    cp = np.asarray(control_points, np.float64).reshape(-1, 4)
    starts = np.asarray(segment_starts, np.int64).ravel()
    if kind not in CURVE_SHAPES:
        raise ValueError(f"no tessellation for curve type {kind!r}")
    width = 3 if kind == "bsplinecurve" else 1
    if len(starts) and (starts.min() < 0 or starts.max() + width >= len(cp)):
        raise ValueError("segment index out of range of the control points")
    breaks = np.flatnonzero(np.diff(starts) != 1) + 1
    verts, faces, count = [], [], 0

    def add(v, f):
        nonlocal count
        verts.append(v)
        faces.append(f + count)
        count += len(v)

    for run in np.split(starts, breaks) if len(starts) else []:
        if kind == "bsplinecurve":
            cs, rs, dcs, drs = [], [], [], []
            for j, s in enumerate(run):
                u = np.arange(samples + (j == len(run) - 1)) / samples
                c, r, dc, dr = _bspline(cp[s:s + 4, :3], cp[s:s + 4, 3], u)
                cs.append(c), rs.append(r), dcs.append(dc), drs.append(dr)
            c, r, dc, dr = (np.concatenate(x) for x in (cs, rs, dcs, drs))
            centre, radius, t, ok = _characteristic(c, r, dc, dr)
            t = _fill_tangents(t, ok)
            # Mitsuba's (Embree's) B-spline curve ends flat, at u = 0 and 1 of the curve, where the plane
            # perpendicular to the tangent cuts the end sphere: the end rings are its great circles.
            centre[[0, -1]], radius[[0, -1]] = c[[0, -1]], r[[0, -1]]
            rings = _rings(centre, radius, t, sides)
            add(*_tube_with_flat_ends(rings, c[[0, -1]]))
        else:
            points = np.concatenate([run, run[-1:] + 1])
            for i in points:
                add(*_sphere(cp[i, :3], cp[i, 3], sides, sphere_rings))
            for s in run:
                p0, p1 = cp[s, :3], cp[s + 1, :3]
                c = np.stack([p0, p1])
                r = cp[[s, s + 1], 3]
                dc = np.stack([p1 - p0, p1 - p0])
                dr = np.full(2, cp[s + 1, 3] - cp[s, 3])
                centre, radius, t, ok = _characteristic(c, r, dc, dr)
                if not ok.all() or np.abs(dr[0]) >= np.linalg.norm(p1 - p0):
                    continue  # one sphere holds the other: the spheres are the segment
                add(_rings(centre, radius, t, sides).reshape(-1, 3), _tube_faces(2, sides))
    if not verts:
        return np.zeros((0, 3)), np.zeros((0, 3), np.int64)
    return np.concatenate(verts), np.concatenate(faces).astype(np.int64)


def _fill_tangents(t: np.ndarray, ok: np.ndarray) -> np.ndarray:
    """Where the curve stops (c' = 0, coincident control points), the nearest valid tangent."""
    if ok.all():
        return t
    if not ok.any():
        return np.tile([0.0, 0.0, 1.0], (len(t), 1))
    idx = np.where(ok, np.arange(len(t)), -1)
    idx = np.maximum.accumulate(idx)
    first = np.flatnonzero(ok)[0]
    idx[idx < 0] = first
    return t[idx]
