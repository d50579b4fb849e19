"""Shadow-volume geometry in float64 numpy: per mesh the edge-adjacency structure (once per
mesh), per light the faces the raster's counting pass draws.

The count. Let S be a set of triangles, each oriented so that its normal faces away from
the light, and V(t) the semi-infinite region behind t as seen from the light. A receiver
P lies in V(t) exactly when the segment from P to the light crosses t. The counting pass
(z-fail, Carmack's reverse) adds, for every face of every V(t) that lies *behind* P along
the pixel's ray, +1 when the face turns its outside away from the eye and -1 when it faces
the eye: the sum is the number of t in S with P in V(t). P is shadowed when it is not 0.

Which triangles (S), per mesh:

- a *closed* mesh (every edge shared by exactly two triangles that traverse it in opposite
  directions), with the light and the eye outside it: the triangles whose outward normal
  faces away from the light (the dark side; outward from the sign of the mesh's volume).
  Every segment that passes through the mesh leaves it through one of them, and the
  interior edges' side faces cancel in pairs, so only the silhouette edges (between a lit
  and a dark triangle) are extruded: the classic silhouette volume.
- any other mesh (open edges, non-manifold edges, inconsistent winding, or a closed mesh
  with the light or the eye inside it): every triangle that does not contain the light in
  its plane, each turned to face away from the light: one volume per triangle, the exact
  count of crossings. Side faces of an edge are summed with their directions (two
  triangles that traverse a shared edge in opposite directions cancel; a fold as seen
  from the light adds up), so an open edge is always extruded (a silhouette edge of the
  open surface) and interior edges of a smooth open surface are not.

Faces of V(t): its near cap (t itself; its outside faces the light), its side faces (one
per extruded edge: the edge and its extrusion away from the light, to infinity: vertices
with w = 0) and, for a light at a point, its far cap (t's corners at infinity). A light
at infinity (directional) has no far cap: V(t)'s points at infinity are the single
direction of the light.

"Behind P" is decided per fragment on the receiver itself, not on a depth buffer: the
pixel's ray from the eye meets the face's plane behind P exactly when P lies strictly on
the eye's side of that plane. A receiver within TIE_ULPS float32 half-ulps of the plane
(on its own triangle's near cap, on a coplanar surface) lies on it and counts as in front
of it: the face is counted, so the receiver is outside that triangle's volume (the ray
enters the volume right behind it) - the truth's rule for triangles whose plane passes
through the receiver. Faces at infinity lie behind every receiver.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass

import numpy as np

from shadowcheck.errors import InputError
from shadowcheck.model.scene import Light, Scene

#: A receiver within this many float32 half-ulps (of the larger of its own and the face's
#: largest coordinate) of a face's plane lies on the plane: in front of the face. The
#: truth's SHADOW_RAY_PLANE_ULPS is 16 on exact hit points; the G-buffer's interpolated
#: positions and the shader's float32 arithmetic add a few ulps of their own.
TIE_ULPS = 64.0
HALF_ULP = 2.0**-24

#: Light kinds whose volumes are extruded away from a point (`Light.position`) ...
POINT_KINDS = ("point", "spot", "projector")
#: ... and along a direction (`Light.direction`).
DIRECTION_KINDS = ("directional",)

#: float32 numbers per corner of a face in the counting pass's vertex buffer: the corner
#: (x, y, z, w), the face's unit outward normal, a point of its plane, its reach (the
#: largest |coordinate| of its finite corners; -1 for a face at infinity) and its
#: contribution (the signed count it adds where it lies behind the receiver).
CORNER_FLOATS = 12


@dataclass(frozen=True, eq=False)
class MeshEdges:
    """The edge adjacency of one mesh, built once (`mesh_edges`).

    vertices: (V, 3) float64 corners welded by exact float32 position. triangles: (T, 3)
    int64 into vertices (triangles with a repeated welded corner are left out: they have
    no area). edges: (E, 2) int64 undirected edges (lower, higher vertex index);
    edge_of: (T, 3) int64 the edge of each triangle's side k (corner k -> corner k + 1);
    forward: (T, 3) int8 +1 where that side runs from the lower to the higher index.
    closed: every edge used by exactly two triangles in opposite directions.
    open_edges / nonmanifold_edges: edges used once / used more than twice or twice in
    the same direction. orientation: +1 when the corner-order normals of a closed mesh
    point outward (volume >= 0), -1 when inward; 0 for a mesh that is not closed."""

    shape_id: int
    name: str
    vertices: np.ndarray
    triangles: np.ndarray
    edges: np.ndarray
    edge_of: np.ndarray
    forward: np.ndarray
    closed: bool
    open_edges: int
    nonmanifold_edges: int
    orientation: int


def mesh_edges(mesh) -> MeshEdges:
    """The `MeshEdges` of a `model.scene.Mesh`."""
    verts = np.asarray(mesh.vertices, np.float32).reshape(-1, 3)
    faces = np.asarray(mesh.faces, np.int64).reshape(-1, 3)
    if len(faces) == 0:
        welded, tri = np.zeros((0, 3), np.float32), np.zeros((0, 3), np.int64)
    else:
        welded, inverse = np.unique(verts, axis=0, return_inverse=True)
        tri = inverse.reshape(-1)[faces]
        tri = tri[(tri[:, 0] != tri[:, 1]) & (tri[:, 1] != tri[:, 2]) & (tri[:, 2] != tri[:, 0])]
    count = len(welded)
    start, end = tri, np.roll(tri, -1, axis=1)
    forward = np.where(start < end, 1, -1).astype(np.int8)
    keys = (np.minimum(start, end) * max(count, 1) + np.maximum(start, end)).reshape(-1)
    unique, edge_index, uses = np.unique(keys, return_inverse=True, return_counts=True)
    net = np.bincount(edge_index, weights=forward.reshape(-1), minlength=len(unique))
    open_edges = int((uses == 1).sum())
    nonmanifold = int((uses > 2).sum() + ((uses == 2) & (net != 0)).sum())
    closed = bool(len(tri) and open_edges == 0 and nonmanifold == 0)
    v = welded.astype(np.float64)
    orientation = 0
    if closed:
        a, b, c = v[tri[:, 0]], v[tri[:, 1]], v[tri[:, 2]]
        centre = v.mean(axis=0)  # volume about the centre: no cancellation far from the origin
        volume = np.einsum("ij,ij->", a - centre, np.cross(b - centre, c - centre))
        orientation = 1 if volume >= 0 else -1
    edges = np.stack([unique // max(count, 1), unique % max(count, 1)], axis=1).astype(np.int64)
    return MeshEdges(mesh.shape_id, mesh.name, v, tri, edges, edge_index.reshape(-1, 3).astype(np.int64), forward,
                     closed, open_edges, nonmanifold, orientation)


_CACHE: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


def scene_edges(scene: Scene) -> list[MeshEdges]:
    """Every mesh's `MeshEdges` (cached per Mesh object: built once per mesh). A mesh with
    a cut-out is an InputError: a volume has no holes."""
    out = []
    for mesh in scene.meshes:
        if getattr(mesh, "cutout", None) is not None:
            raise InputError(f"shape '{mesh.name}' has a cut-out (alpha test): shadow volumes cannot draw holes; "
                             "use a shadow-map method")
        edges = _CACHE.get(mesh)
        if edges is None:
            edges = _CACHE[mesh] = mesh_edges(mesh)
        if len(edges.triangles):
            out.append(edges)
    return out


def winding_number(edges: MeshEdges, point: np.ndarray) -> float:
    """Generalised winding number of a closed mesh about `point` (outward normals: 1
    inside, 0 outside), from the triangles' signed solid angles (Van Oosterom and
    Strackee 1983), float64."""
    sign = edges.orientation or 1
    v = edges.vertices - np.asarray(point, np.float64)
    a, b, c = v[edges.triangles[:, 0]], v[edges.triangles[:, 1]], v[edges.triangles[:, 2]]
    la, lb, lc = (np.linalg.norm(x, axis=1) for x in (a, b, c))
    num = np.einsum("ij,ij->i", a, np.cross(b, c))
    den = la * lb * lc + np.einsum("ij,ij->i", a, b) * lc + np.einsum("ij,ij->i", a, c) * lb \
        + np.einsum("ij,ij->i", b, c) * la
    return float(sign * np.sum(2.0 * np.arctan2(num, den)) / (4.0 * np.pi))


def inside(edges: MeshEdges, point) -> bool:
    """Whether `point` (or None: a point at infinity) lies inside a closed mesh (outside its
    bounding box: no winding number needed)."""
    if point is None:
        return False
    p = np.asarray(point, np.float64)
    if np.any(p < edges.vertices.min(axis=0)) or np.any(p > edges.vertices.max(axis=0)):
        return False
    return abs(winding_number(edges, p)) > 0.5


@dataclass(frozen=True, eq=False)
class VolumeFaces:
    """The faces of one light's volumes, ready for the counting pass.

    vertices: (3 K, CORNER_FLOATS) float32, K triangles (see CORNER_FLOATS).
    silhouette_edges: edges extruded (net multiplicity != 0, summed over meshes);
    extruded_triangles: side triangles drawn (two per edge for a light at a point, one
    for a directional light); cap_triangles: near and far caps drawn. per_triangle_meshes:
    shapes whose volumes are per triangle (not closed, or the light or the eye inside
    them), by name."""

    vertices: np.ndarray
    silhouette_edges: int
    extruded_triangles: int
    cap_triangles: int
    per_triangle_meshes: tuple[str, ...]

    @property
    def triangles(self) -> int:
        return len(self.vertices) // 3


def _unit_rows(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    length = np.linalg.norm(x, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(length[:, None] > 0, x / length[:, None], 0.0), length


def _faces(corners: np.ndarray, normal: np.ndarray, point: np.ndarray, reach: np.ndarray,
           contribution: np.ndarray) -> np.ndarray:
    """(3 K, CORNER_FLOATS) float32 rows: corners (K, 3, 4) with each face's plane data
    repeated per corner (written into one array: no float64 copies of the whole set)."""
    k = len(corners)
    rows = np.empty((k, 3, CORNER_FLOATS), np.float32)
    rows[:, :, :4] = corners
    rows[:, :, 4:7] = normal[:, None, :]
    rows[:, :, 7:10] = point[:, None, :]
    rows[:, :, 10] = reach[:, None]
    rows[:, :, 11] = contribution[:, None]
    return rows.reshape(3 * k, CORNER_FLOATS)


def _eye_side(normal: np.ndarray, point: np.ndarray, eye: np.ndarray) -> np.ndarray:
    """sign(dot(n, eye - point)) per face: +1 when the eye sees the face's outside."""
    return np.sign(np.einsum("ij,ij->i", normal, eye[None, :] - point))


def light_volumes(meshes: list[MeshEdges], light: Light, eye: np.ndarray) -> VolumeFaces:
    """The volume faces of `light` (a point, spot, projector or directional light) for a
    perspective eye at `eye` (scene frame, float64). InputError for another light kind."""
    eye = np.asarray(eye, np.float64)
    if light.kind in POINT_KINDS and light.position is not None:
        origin, direction = np.asarray(light.position, np.float64), None
    elif light.kind in DIRECTION_KINDS and light.direction is not None:
        origin = None
        direction = np.asarray(light.direction, np.float64) / np.linalg.norm(light.direction)
    else:
        raise InputError(f"light {light.index} ({light.name}): shadow volumes need a point, spot, projector or "
                         f"directional light, not a {light.kind} light")
    chunks, silhouettes, extruded, caps, per_triangle = [], 0, 0, 0, []
    for m in meshes:
        v, tri = m.vertices, m.triangles
        a, b, c = v[tri[:, 0]], v[tri[:, 1]], v[tri[:, 2]]
        raw = np.cross(b - a, c - a)  # corner-order normal
        away = a - origin if origin is not None else np.broadcast_to(direction, a.shape)
        g = np.einsum("ij,ij->i", raw, away)  # > 0: the corner order faces away from the light
        if m.closed and not inside(m, origin) and not inside(m, eye):
            chosen = np.nonzero(m.orientation * g > 0)[0]  # the dark side (outward normal away from the light)
        else:
            chosen = np.nonzero(g != 0)[0]  # every triangle not edge-on to the light
            per_triangle.append(m.name)
        flip = g[chosen] < 0  # turned to face away from the light: corners b and c swapped
        ta = a[chosen]
        tb = np.where(flip[:, None], c[chosen], b[chosen])
        tc = np.where(flip[:, None], b[chosen], c[chosen])
        # near caps: the triangles themselves, their outside towards the light
        n_out, _ = _unit_rows(-np.where(flip[:, None], -raw[chosen], raw[chosen]))
        reach = np.max(np.abs(np.stack([ta, tb, tc], axis=1)), axis=(1, 2))
        contribution = -_eye_side(n_out, ta, eye)
        keep = contribution != 0
        ones = np.ones((len(ta), 3, 1))
        near = np.concatenate([np.stack([ta, tb, tc], axis=1), ones], axis=2)
        chunks.append(_faces(near[keep], n_out[keep], ta[keep], reach[keep], contribution[keep]))
        caps += int(keep.sum())
        if origin is not None:  # far caps: the corners at infinity, behind every receiver
            far = np.concatenate([np.stack([ta, tb, tc], axis=1) - origin, np.zeros((len(ta), 3, 1))], axis=2)
            zeros = np.zeros((len(ta), 3))
            chunks.append(_faces(far, zeros, zeros, np.full(len(ta), -1.0), np.ones(len(ta))))
            caps += len(ta)
        # side faces: each chosen triangle's sides, summed per edge with their directions
        sides = np.where(flip[:, None], -1, 1) * m.forward[chosen]
        net = np.bincount(m.edge_of[chosen].reshape(-1), weights=sides.reshape(-1).astype(np.float64),
                          minlength=len(m.edges))
        extrude = np.nonzero(net != 0)[0]
        silhouettes += len(extrude)
        lo, hi = m.edges[extrude, 0], m.edges[extrude, 1]
        fwd = net[extrude] > 0
        p0 = v[np.where(fwd, lo, hi)]  # the edge as the summed triangles traverse it
        p1 = v[np.where(fwd, hi, lo)]
        weight = np.abs(net[extrude])
        e0 = p0 - origin if origin is not None else np.broadcast_to(direction, p0.shape)
        n_side, length = _unit_rows(np.cross(p1 - p0, e0))  # outward (module docstring)
        ok = length > 0  # an edge pointing at the light sweeps no area
        n_side, p0, p1, e0, weight = n_side[ok], p0[ok], p1[ok], e0[ok], weight[ok]
        contribution = -_eye_side(n_side, p0, eye) * weight
        reach = np.maximum(np.abs(p0).max(axis=1), np.abs(p1).max(axis=1))
        fin = lambda p: np.concatenate([p, np.ones((len(p), 1))], axis=1)  # noqa: E731
        inf = lambda d: np.concatenate([d, np.zeros((len(d), 1))], axis=1)  # noqa: E731
        if origin is not None:
            e1 = p1 - origin
            quads = [np.stack([fin(p0), fin(p1), inf(e1)], axis=1), np.stack([fin(p0), inf(e1), inf(e0)], axis=1)]
        else:
            quads = [np.stack([fin(p0), fin(p1), inf(e0)], axis=1)]
        for q in quads:
            chunks.append(_faces(q, n_side, p0, reach, contribution))
            extruded += len(q)
    vertices = np.concatenate(chunks) if chunks else np.zeros((0, CORNER_FLOATS), np.float32)
    return VolumeFaces(vertices, silhouettes, extruded, caps, tuple(per_triangle))


def clip_to_view(vertices: np.ndarray, view_proj: np.ndarray, *, margin: float) -> np.ndarray:
    """The faces (rows as `VolumeFaces.vertices`) in the camera's clip space, clipped in
    float64 against |x|, |y| <= (1 + margin) w (which also keeps w > 0 only), fanned back
    into triangles: (3 K', CORNER_FLOATS) float32 whose corners are clip coordinates.

    Why: GL clips in float32, one primitive at a time, and nothing promises that an edge
    two faces share (the side faces meet at the same corners at infinity) comes out of
    two clippings as the same edge: a crack or an overlap would count a pixel wrong. Here
    an edge is cut where it crosses a plane from its inside corner, the same point
    whichever face it belongs to, so shared edges stay shared and GL draws every corner
    inside its clip volume (margin: a pixel or more beyond the film, so no pixel centre
    lies near a cut). The rasterizer still rounds the corners (1/256 pixel on llvmpipe):
    far away, a silhouette's corners project closer than that, and a sliver between them
    can turn over. So every triangle is wound to be front-facing exactly where its
    contribution is negative, and the counting pass takes the sign from gl_FrontFacing
    (as a stencil's two-sided ops do): a sliver that turns over flips its sign with its
    coverage and the counts stay consistent (before, hard/extreme_depth at 96x72 had one
    pixel counted -2 behind the ground, from the 4 km ball's volume)."""
    rows = np.asarray(vertices, np.float64).reshape(-1, 3, CORNER_FLOATS)
    if len(rows) == 0:
        return np.zeros((0, CORNER_FLOATS), np.float32)
    clip = rows[:, :, :4] @ np.asarray(view_proj, np.float64).T  # (K, 3, 4)
    k = 1.0 + margin
    planes = np.array([[-1, 0, 0, k], [1, 0, 0, k], [0, -1, 0, k], [0, 1, 0, k]], np.float64)  # p . (x, y, z, w) >= 0
    d = clip @ planes.T  # (K, 3, 4)
    inside = np.all(d >= 0, axis=(1, 2)) & np.all(clip[:, :, 3] > 0, axis=1)
    outside = np.any(np.all(d < 0, axis=1), axis=1)
    todo = np.nonzero(~inside & ~outside)[0]
    keep = [np.concatenate([clip[inside], rows[inside, :, 4:]], axis=2)]
    if len(todo):
        poly = clip[todo]  # (T, M, 4) polygons with `count` corners each
        count = np.full(len(todo), 3)
        for plane in planes:
            m = poly.shape[1]
            dist = poly @ plane
            nxt = (np.arange(m)[None, :] + 1) % np.maximum(count, 1)[:, None]  # the next corner of each polygon
            valid = np.arange(m)[None, :] < count[:, None]
            a, da = poly, dist
            b = np.take_along_axis(poly, nxt[:, :, None], axis=1)
            db = np.take_along_axis(dist, nxt, axis=1)
            keep_a = valid & (da >= 0)
            cross = valid & ((da >= 0) != (db >= 0))
            # cut from the inside corner: the same point for both faces of a shared edge
            a_in = (da >= 0)[:, :, None]
            p, q = np.where(a_in, a, b), np.where(a_in, b, a)
            dp, dq = np.where(da >= 0, da, db), np.where(da >= 0, db, da)
            with np.errstate(invalid="ignore", divide="ignore"):
                t = np.where(cross, dp / (dp - dq), 0.0)
            cut = p + t[:, :, None] * (q - p)
            # corner slots: a (if inside) then the cut (if crossing), per edge, in order
            slots = np.stack([keep_a, cross], axis=2).reshape(len(poly), 2 * m)
            values = np.stack([a, cut], axis=2).reshape(len(poly), 2 * m, 4)
            order = np.argsort(~slots, axis=1, kind="stable")  # the kept slots first, in order
            poly = np.take_along_axis(values, order[:, :, None], axis=1)
            count = slots.sum(axis=1)
            poly = poly[:, : max(int(count.max()), 3)]
        fans = []
        for j in range(1, poly.shape[1] - 1):
            ok = count > j + 1
            tri = np.stack([poly[ok, 0], poly[ok, j], poly[ok, j + 1]], axis=1)
            fans.append(np.concatenate([tri, rows[todo[ok], :, 4:]], axis=2))
        keep += fans
    out = np.concatenate(keep)  # (K', 3, CORNER_FLOATS) float64, corners in clip space
    # Wind each triangle so that GL sees it front-facing (counter-clockwise) exactly when the eye
    # sees the face's outside (contribution < 0): the counting pass takes the sign from
    # gl_FrontFacing, i.e. from the corners as the rasterizer rounded them, so that a sliver
    # whose corners round across each other flips with them and the counts stay consistent.
    ndc = out[:, :, :2] / out[:, :, 3:4]
    u, v = ndc[:, 1] - ndc[:, 0], ndc[:, 2] - ndc[:, 0]
    area = u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]
    flip = (area > 0) != (out[:, 0, 11] < 0)
    out[flip] = out[flip][:, [0, 2, 1]]
    return out.reshape(-1, CORNER_FLOATS).astype(np.float32)
