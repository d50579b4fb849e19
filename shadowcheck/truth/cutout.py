"""Rays through cut-out surfaces (alpha-tested: `model.scene.Cutout`) for the truth.

A `TruthScene` whose scene has cut-out meshes holds a `TruthCutouts` (`truth_cutouts`
returns None for a scene without any, and the tracing then runs exactly as before).
Its `intersect` is the closest hit that is not a hole, on both sides of the surface:

    loop over successive hits: intersect (every surface opaque), evaluate the opacity
    at the hit's texture coordinate (the hit triangle's barycentrics applied to the
    same `Mesh.uvs` the rasterizer interpolates, looked up by `Cutout.opacity_at`),
    and where it is below the cutoff go on along the same ray from just past the hit.

Every query of the truth goes through it: primary rays (the camera sees through
holes), shadow rays (light passes through them; `TruthScene._shadow_hits` adds its
receiver-plane skips around it), the any-hit `occluded` of AO and of the area-light
truth (answered by this closest-hit loop), and the leak repair's twin rays. The Dr.Jit
G-buffer, hard-light and AO passes (`fast.py`, `fast_light.py`, `ao.py`) trace every
ray's first layer (opaque) themselves and hand the rays whose first hit lies on a
cut-out triangle to this loop (`intersect(..., first=...)` for primary and AO rays, in
the reference's own batches; the reference's own code for shadow rays); the area-light
kernel traces opaque triangles only, so that pass takes its numpy reference in a scene
with cut-outs.

Stepping past a hole: the next query starts HOLE_STEP_ULPS float32 half-ulps of the
hit's largest coordinate beyond it (far below any geometry detail; a re-hit of the
same hole within float32 error is a hole again and steps on), at most MAX_LAYERS holes
per ray (a ray that meets more counts as blocked, `TruthCutouts.exhausted` says how
many did).
"""

from __future__ import annotations

import numpy as np

from shadowcheck.model.scene import Scene
from shadowcheck.truth.hits import RayHits

#: Step past a hole, in float32 half-ulps of the hit point's largest |coordinate|.
HOLE_STEP_ULPS = 16.0
#: Holes one ray may pass before it counts as blocked.
MAX_LAYERS = 256
_HALF_ULP = 2.0**-24


class TruthCutouts:
    """Which triangles of `Scene.triangles()` are cut-outs, their corner uvs and their
    `Cutout`s.

    tri_cutout: (N,) int32, per triangle the index into `cutouts` (-1: opaque).
    corner_uv: (T, 3, 2) float64 corner uvs of the cut-out triangles, in
    `np.flatnonzero(tri_cutout >= 0)` order (`row`: triangle -> its row)."""

    def __init__(self, scene: Scene):
        counts = [len(m.faces) for m in scene.meshes]
        self.tri_cutout = np.full(int(sum(counts)), -1, np.int32)
        self.cutouts = []
        uvs = []
        first = 0
        for mesh, count in zip(scene.meshes, counts):
            if mesh.cutout is not None and count:
                self.tri_cutout[first:first + count] = len(self.cutouts)
                self.cutouts.append(mesh.cutout)
                if mesh.uvs is not None:
                    uvs.append(mesh.uvs.astype(np.float64)[mesh.faces])
                else:  # a constant opacity reads no uv
                    uvs.append(np.zeros((count, 3, 2)))
            first += count
        cut = np.flatnonzero(self.tri_cutout >= 0)
        self.row = np.full(len(self.tri_cutout), -1, np.int64)
        self.row[cut] = np.arange(len(cut))
        self.corner_uv = np.concatenate(uvs) if uvs else np.zeros((0, 3, 2))
        self.exhausted = 0  # rays that met more than MAX_LAYERS holes

    def holes(self, prim: np.ndarray, bary: np.ndarray) -> np.ndarray:
        """(N,) bool: hits (triangle prim, barycentrics (b1, b2); prim -1: no hit) on a
        point of a cut-out surface whose opacity is below its cutoff."""
        out = np.zeros(len(prim), bool)
        hit = prim >= 0
        which = np.full(len(prim), -1, np.int32)
        which[hit] = self.tri_cutout[prim[hit]]
        for k in np.unique(which[which >= 0]):
            sel = np.flatnonzero(which == k)
            cut = self.cutouts[k]
            if not cut.textured:
                out[sel] = cut.constant_hole
                continue
            uv = self.corner_uv[self.row[prim[sel]]]
            b = bary[sel].astype(np.float64)
            at = (1.0 - b[:, 0:1] - b[:, 1:2]) * uv[:, 0] + b[:, 0:1] * uv[:, 1] + b[:, 1:2] * uv[:, 2]
            out[sel] = cut.cut_at(at)
        return out

    def uv_at(self, prim: np.ndarray, bary: np.ndarray) -> np.ndarray:
        """(N, 2) float64 texture coordinates of hits on cut-out triangles (nan elsewhere)."""
        out = np.full((len(prim), 2), np.nan)
        ok = self.is_cutout(prim)
        uv = self.corner_uv[self.row[prim[ok]]]
        b = bary[ok].astype(np.float64)
        out[ok] = (1.0 - b[:, 0:1] - b[:, 1:2]) * uv[:, 0] + b[:, 0:1] * uv[:, 1] + b[:, 1:2] * uv[:, 2]
        return out

    def is_cutout(self, prim: np.ndarray) -> np.ndarray:
        """(N,) bool: hits (prim -1: none) on a triangle of a cut-out surface."""
        prim = np.asarray(prim)
        return (prim >= 0) & (self.tri_cutout[np.maximum(prim, 0)] >= 0)

    def intersect(self, ts, origins, directions, maxt, *, coherent: bool = False,
                  first: RayHits | None = None) -> RayHits:
        """`TruthScene.intersect` through holes: the closest hit that is not a hole, t
        measured from `origins` (module docstring). first: the first layer's opaque hits
        of these very rays when they are known already (the Dr.Jit fast paths trace every
        pixel's first layer and hand on the rays that met a hole): the same answer."""
        o = np.asarray(origins, np.float64).reshape(-1, 3)
        d = np.asarray(directions, np.float64).reshape(-1, 3)
        n = len(o)
        m = np.broadcast_to(np.asarray(maxt, np.float64), (n,)).copy()
        t_out = np.full(n, np.inf, np.float32)
        prim_out = np.full(n, -1, np.int64)
        uv_out = np.zeros((n, 2), np.float32)
        start = np.zeros(n)
        active = np.arange(n)
        length = np.linalg.norm(d, axis=1) if n else np.zeros(0)
        for layer in range(MAX_LAYERS + 1):
            if active.size == 0:
                break
            oa = o[active] + start[active, None] * d[active]
            if layer == 0 and first is not None:  # every ray is active at layer 0
                hits = first
            else:
                hits = ts.intersect(oa, d[active], np.maximum(m[active] - start[active], 0.0), coherent=coherent,
                                    opaque=True)
            h = hits.hit & (m[active] > start[active])
            hole = h & self.holes(hits.prim, hits.uv)
            if layer == MAX_LAYERS:  # out of layers: the ray counts as blocked where it stands
                self.exhausted += int(hole.sum())
                hole[:] = False
            real = h & ~hole
            idx = active[real]
            t_out[idx] = start[idx] + hits.t[real]
            prim_out[idx] = hits.prim[real]
            uv_out[idx] = hits.uv[real]
            if not hole.any():
                break
            th = hits.t[hole].astype(np.float64)
            p = oa[hole] + th[:, None] * d[active[hole]]
            step = HOLE_STEP_ULPS * _HALF_ULP * np.max(np.abs(p), axis=1) / np.maximum(length[active[hole]], 1e-300)
            active = active[hole]
            start[active] += th + np.maximum(step, 1e-30)
        return RayHits(t_out, prim_out, uv_out)


def truth_cutouts(scene: Scene) -> TruthCutouts | None:
    """The scene's cut-outs, or None when no mesh is a cut-out (the opaque tracing path)."""
    if not any(m.cutout is not None and (m.cutout.textured or m.cutout.constant_hole) and len(m.faces) for m in scene.meshes):
        return None
    return TruthCutouts(scene)
