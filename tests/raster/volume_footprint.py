"""Where a hard shadow's boundary lies in the image, computed independently of
shadowcheck.volumes: the silhouette edges of a light (welded by exact position; an edge
between a triangle that faces the light and one that does not, or an edge that is not
shared by exactly two triangles) and the pixels whose receivers straddle the surface
those edges sweep away from the light (their "footprint"), dilated by one pixel.

A shadow-volume pixel that disagrees with the ray-traced truth must lie on this footprint:
rasterization rules decide pixels the boundary passes through, nothing else may differ."""

from __future__ import annotations

import numpy as np


def silhouette_edges(scene, light) -> np.ndarray:
    """(E, 2, 3) float64 silhouette edges of `light` (a point, spot or directional light)."""
    tris, _ = scene.triangles()
    t = tris.astype(np.float64)
    n = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
    if light.kind == "directional":
        facing = np.sign(n @ -np.asarray(light.direction, np.float64))
    else:
        facing = np.sign(np.einsum("ij,ij->i", n, np.asarray(light.position, np.float64) - t[:, 0]))
    a = t.reshape(-1, 3)
    b = np.roll(t, -1, axis=1).reshape(-1, 3)
    # order each edge's endpoints lexicographically so that both triangles give the same key
    key_a, key_b = a.copy(), b.copy()
    less = (a[:, 0] < b[:, 0]) | ((a[:, 0] == b[:, 0]) & ((a[:, 1] < b[:, 1]) | ((a[:, 1] == b[:, 1]) & (a[:, 2] < b[:, 2]))))
    key_a[~less], key_b[~less] = b[~less], a[~less]
    keys = np.concatenate([key_a, key_b], axis=1)
    unique, inverse, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
    f = np.repeat(facing, 3)
    front = np.bincount(inverse.reshape(-1), weights=(f > 0).astype(float), minlength=len(unique))
    back = np.bincount(inverse.reshape(-1), weights=(f <= 0).astype(float), minlength=len(unique))
    sil = (counts != 2) | ((front > 0) & (back > 0))
    return unique[sil].reshape(-1, 2, 3)


def _wedge_distance(x: np.ndarray, edges: np.ndarray, light) -> np.ndarray:
    """(E,) rough distance from the point x (3,) to each edge's swept surface beyond it
    (0 inside), for points on the surface's plane."""
    p0, p1 = edges[:, 0], edges[:, 1]
    if light.kind == "directional":
        d = np.broadcast_to(np.asarray(light.direction, np.float64), p0.shape)
        u, v, origin = p1 - p0, d, p0
    else:
        lp = np.asarray(light.position, np.float64)
        u, v, origin = p0 - lp, p1 - lp, np.broadcast_to(lp, p0.shape)
    r = x[None, :] - origin
    uu, uv, vv = (np.einsum("ij,ij->i", *pair) for pair in ((u, u), (u, v), (v, v)))
    ru, rv = np.einsum("ij,ij->i", r, u), np.einsum("ij,ij->i", r, v)
    det = uu * vv - uv * uv
    with np.errstate(divide="ignore", invalid="ignore"):
        s = (ru * vv - rv * uv) / det
        t = (rv * uu - ru * uv) / det
    lu, lv = np.sqrt(uu), np.sqrt(vv)
    if light.kind == "directional":  # x = p0 + s (p1 - p0) + t d, 0 <= s <= 1, t >= 0
        return np.maximum(0, np.maximum(-s, s - 1)) * lu + np.maximum(0, -t) * lv
    # x = L + s (p0 - L) + t (p1 - L), s, t >= 0, s + t >= 1 (beyond the edge)
    return np.maximum(0, -s) * lu + np.maximum(0, -t) * lv + np.maximum(0, 1 - s - t) * np.minimum(lu, lv)


def _swept_planes(edges: np.ndarray, light):
    """(E, 3) normals and (E,) offsets of the planes that hold each edge's swept surface
    (normal . x = offset): spanned by the edge and the light's direction (directional) or
    the line from the light to the edge (point, spot)."""
    p0, p1 = edges[:, 0], edges[:, 1]
    if light.kind == "directional":
        normal = np.cross(p1 - p0, np.asarray(light.direction, np.float64))
    else:
        normal = np.cross(p1 - p0, p0 - np.asarray(light.position, np.float64))
    return normal, np.einsum("ij,ij->i", normal, p0)


def on_footprint(gbuffer, edges: np.ndarray, light, pixels) -> np.ndarray:
    """(K,) bool for (K, 2) (row, column) pixels: does a silhouette edge's swept surface pass
    between the receivers of two 4-neighbouring pixels on the same shape, one of which lies
    within one pixel (3 x 3) of it? gbuffer: the receivers (positions, row 0 = top)."""
    h, w = gbuffer.shape
    pos = gbuffer.position.astype(np.float64)
    covered = gbuffer.shape_id >= 0
    shape = gbuffer.shape_id
    normal, offset = _swept_planes(edges, light)
    out = np.zeros(len(pixels), bool)
    for k, (r, c) in enumerate(pixels):
        for ar in range(max(r - 1, 0), min(r + 2, h)):
            for ac in range(max(c - 1, 0), min(c + 2, w)):
                for br, bc in ((ar + 1, ac), (ar, ac + 1), (ar - 1, ac), (ar, ac - 1)):
                    if out[k] or not (0 <= br < h and 0 <= bc < w) or not (covered[ar, ac] and covered[br, bc]) \
                            or shape[ar, ac] != shape[br, bc]:  # a boundary on a surface separates its own points
                        continue
                    qa, qb = pos[ar, ac], pos[br, bc]
                    sa = normal @ qa - offset
                    sb = normal @ qb - offset
                    cross = np.nonzero(sa * sb <= 0)[0]
                    if not len(cross):
                        continue
                    with np.errstate(divide="ignore", invalid="ignore"):
                        lam = np.where(sa[cross] != sb[cross], sa[cross] / (sa[cross] - sb[cross]), 0.0)
                    step = float(np.linalg.norm(qb - qa))
                    for e, lm in zip(cross, lam):
                        x = qa + lm * (qb - qa)
                        if _wedge_distance(x, edges[e:e + 1], light)[0] <= 2.0 * step:
                            out[k] = True
                            break
    return out


def boundary_offsets(gbuffer, edges: np.ndarray, light, pixels) -> np.ndarray:
    """(K,) for (K, 2) pixels: how far (in pixels, along the line to a 4-neighbour) the
    nearest swept silhouette surface passes from the pixel's receiver; inf when none passes
    between it and a 4-neighbour."""
    h, w = gbuffer.shape
    pos = gbuffer.position.astype(np.float64)
    covered = gbuffer.shape_id >= 0
    shape = gbuffer.shape_id
    normal, offset = _swept_planes(edges, light)
    out = np.full(len(pixels), np.inf)
    for k, (r, c) in enumerate(pixels):
        if not covered[r, c]:
            continue
        qa = pos[r, c]
        sa = normal @ qa - offset
        for br, bc in ((r + 1, c), (r, c + 1), (r - 1, c), (r, c - 1)):
            if not (0 <= br < h and 0 <= bc < w) or not covered[br, bc] or shape[br, bc] != shape[r, c]:
                continue
            qb = pos[br, bc]
            sb = normal @ qb - offset
            step = float(np.linalg.norm(qb - qa))
            for e in np.nonzero(sa * sb <= 0)[0]:
                lam = sa[e] / (sa[e] - sb[e]) if sa[e] != sb[e] else 0.0
                if _wedge_distance(qa + lam * (qb - qa), edges[e:e + 1], light)[0] <= 2.0 * step:
                    out[k] = min(out[k], lam)
    return out
