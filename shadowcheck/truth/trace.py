"""Exact per-pixel truth by ray tracing the scene's own float32 triangles.

`TruthScene` owns one Mitsuba scene made of a single merged triangle mesh built
from `Scene.triangles()` (design invariant 1: the very triangles the rasterizer
draws; primitive index i is triangle i, so `shape_ids[i]` is its shape id).
Use it as a context manager: the Mitsuba scene and its acceleration structure
are released on exit.

Self-intersection of shadow rays is handled without Mitsuba's `spawn_ray`
(whose offset grows with |p|) and without a scene-size offset (which hides
small occluders in large scenes): the origin moves a few float32 ulps of |p|
off the surface, and hits on triangles whose plane passes through the receiver
(within float32 error) are discarded exactly, in float64, and the ray goes on
(see `TruthScene._shadow_hits`); point/spot rays end 1e-6 of their length short
of the light. Secondary rays of other tracers (AO) use `offset_origins`, which
moves them by `epsilon = SHADOW_RAY_OFFSET_REL * scale` (`TruthScene.scale`:
the scene's size). What depends on the kind of light (the directions towards it,
the spot's cone, where a shadow ray ends) is asked of its `shadowcheck.lights` kind.
Area lights have a soft truth instead (`area_light`, shadowcheck/truth/area.py): many
shadow rays per pixel to points on the emitter, with these same origins and ends.

Known limitation: Mitsuba 3.9 builds its Embree scene with RTC_SCENE_FLAG_NONE
(not Embree's robust mode) and does not let us change that, so on the CPU a
ray that passes exactly through a shared edge or vertex can slip through a
mesh (seen: ~1 primary ray in 2e4 on a tessellated sphere, which then reports
the far side). OptiX (cuda variants) intersects triangles watertightly. On the
CPU `gbuffer` and `light` repair such leaks (see `_repair_leaks`): pixels that
look like a leak (a depth spike above both neighbours of an opposite pair, a
lit/shadowed answer unlike a neighbour's) get four parallel twin rays
`hits.LEAK_NUDGE_REL * scale` away; if both twins of an opposite pair hit nearer,
the ray ran between two hits and gets its own exact hit on the twin's
triangle. A leak needs the ray to pass within a few ulps of an edge, so the
twins do not leak again; at a true silhouette or shadow edge at most one twin
of a pair crosses it, and the pixel keeps its answer.
"""

from __future__ import annotations

import gc
import time

import numpy as np

from shadowcheck.lights import light_kind
from shadowcheck.model import camera
from shadowcheck.model.buffers import (BACKGROUND, FACING_AWAY, LIT, OUTSIDE, SHADOWED, AOTruth, GBuffer, LightTruth,
                                       SoftLightTruth, Truth)
from shadowcheck.model.scene import Light, Scene, View
from shadowcheck.truth.hits import LEAK_DEPTH_JUMP, LEAK_NUDGE_REL, RayHits, occluder_distances

# Shadow-ray origin offset, relative to the scene scale (`TruthScene.scale`: the
# bounding-box diagonal of a re-centred scene). Positions reach us rounded to
# float32 (up to 2^-24 * |p| off their triangle), the triangles themselves are
# float32 (neighbours of a tessellated plane are not exactly coplanar: tiny
# creases), and Embree's float32 ray/triangle test adds a few ulps. Sweep
# (llvm_ad_rgb, 256x192, planes tilted in 8 random orientations, lit at
# 85/89.9/89.99 deg by directional and point lights, at the origin and 1e4 away):
# a 2-triangle rectangle shows acne up to 3e-8 and none from 1e-7; the 256-slice
# disk fan (slivers at its centre) up to 3e-7 (21 px) and none from 1e-6; a lone
# sphere lit from random directions none from 1e-7. 1e-5 leaves a 30x margin
# over the worst case and still hides only occluders closer than 1e-5 * scale
# (0.3 mm in a 30 m scene; Mitsuba's spawn_ray offset is ~1e-3 at |p| = 10).
SHADOW_RAY_OFFSET_REL = 1e-5

# Shadow rays (`TruthScene.light`) do not use that offset: a scene-size offset
# hides real occluders in scenes whose extent dwarfs their details (a 10 km
# ground with a 30 cm box: 0.14 units, half of the box's contact shadow was
# lost). They start SHADOW_RAY_BASE_ULPS float32 half-ulps of |p| off the
# surface (just enough to stay on the light's side of the receiver's own plane
# after float32 rounding), and a hit on a triangle whose plane passes within
# SHADOW_RAY_PLANE_ULPS half-ulps of the receiver (its own triangle, a coplanar
# neighbour, the face it rests on) is discarded in float64 and the ray goes on
# from just past it (a line leaving a plane cannot meet that plane again: such a
# hit is float32 error, never an occluder). At most SHADOW_RAY_MAX_SKIPS skips.
# Measured (llvm_ad_rgb; the sweep above with 2-triangle rectangles and 256-slice
# fans of size 5 and 5000 at the origin, 1e4 and 1e5, not re-centred): no acne;
# on every scene of scenes/hard/ the same states as a 1e-8 * scale offset (one
# pixel of 29 000 differs), where the old 1e-5 * scale offset lost 81 of the 168
# shadowed pixels of scenes/hard/extreme_depth.xml.
SHADOW_RAY_BASE_ULPS = 8.0
SHADOW_RAY_PLANE_ULPS = 16.0
SHADOW_RAY_MAX_SKIPS = 8
# Rays to point and spot lights end this fraction of their length short of the light.
SHADOW_RAY_END_REL = 1e-6
_HALF_ULP = 2.0**-24  # float32 rounding error bound relative to |x|

# Rays per Dr.Jit wavefront of `intersect` / `occluded` (the numpy reference paths): bounds
# the memory of one kernel launch (about 100 bytes per ray). The G-buffer and light kernels
# (fast.py, fast_light.py) run in chunks of their own, aligned with these batches.
MAX_WAVEFRONT = 1 << 24


def release_memory() -> None:
    """Free Dr.Jit memory of objects that are gone (after `del`): collect Python
    garbage, wait for pending kernels, then return cached allocations."""
    gc.collect()
    try:
        import drjit as dr

        dr.sync_thread()
        dr.flush_malloc_cache()
    except ImportError:  # pragma: no cover - drjit is a dependency
        pass


class TruthScene:
    """Ray-tracing truth for one `Scene` (a context manager that owns Mitsuba state).

    >>> with TruthScene(scene) as ts:
    ...     gb = ts.gbuffer(scene.view(0))
    ...     lt = ts.light(gb, scene.light(0))
    """

    #: The shadow rays' origin offset and end (for tracers in other modules: truth/area.py).
    shadow_ray_base_ulps = SHADOW_RAY_BASE_ULPS
    shadow_ray_end_rel = SHADOW_RAY_END_REL
    #: ... and the receiver-plane tolerance and the float32 rounding bound (for truth/fast_light.py)
    shadow_ray_plane_ulps = SHADOW_RAY_PLANE_ULPS
    half_ulp = _HALF_ULP

    def __init__(self, scene: Scene, *, offset_rel: float = SHADOW_RAY_OFFSET_REL):
        from shadowcheck.truth import variant

        self._mi = variant.mitsuba()
        tris, ids = scene.triangles()
        self.scene = scene
        self.triangles = np.ascontiguousarray(tris, dtype=np.float32)  # (N, 3, 3)
        self.shape_ids = np.ascontiguousarray(ids, dtype=np.int32)  # (N,)
        corners = self.triangles.astype(np.float64)
        n = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
        length = np.linalg.norm(n, axis=-1, keepdims=True)
        self.face_normals = np.divide(n, length, out=np.zeros_like(n), where=length > 0)  # (N, 3) unit
        if len(tris):
            lo, hi = corners.reshape(-1, 3).min(axis=0), corners.reshape(-1, 3).max(axis=0)
            diag = float(np.linalg.norm(hi - lo))
            reach = float(np.abs(corners).max())
        else:
            diag = reach = 0.0
        # The scale that position errors are relative to: the scene's size, or its
        # distance from the frame origin when it was not re-centred.
        self.scale = max(diag, 2.0 * reach, 1e-30)
        self.epsilon = float(offset_rel) * self.scale
        self._mesh = None
        self._mi_scene = self._build()
        from shadowcheck.truth.cutout import truth_cutouts

        #: the cut-out surfaces (truth/cutout.py); None when there are none: every query is then the opaque one
        self.cutouts = truth_cutouts(scene)

    # -- lifetime

    def _build(self):
        mi = self._mi
        count = len(self.triangles)
        if count == 0:
            return mi.load_dict({"type": "scene"})
        mesh = mi.Mesh("shadowcheck_truth", 3 * count, count)
        params = mi.traverse(mesh)
        params["vertex_positions"] = mi.Float(self.triangles.reshape(-1))
        params["faces"] = mi.UInt32(np.arange(3 * count, dtype=np.uint32))
        params.update()
        self._mesh = mesh
        return mi.load_dict({"type": "scene", "truth_mesh": mesh})

    def __enter__(self) -> "TruthScene":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        """Release the Mitsuba scene and its acceleration structure (idempotent)."""
        if self._mi_scene is None:
            return
        self._mi_scene = None
        self._mesh = None
        release_memory()

    @property
    def mi_scene(self):
        """The Mitsuba scene (for truth/ao.py and other tracers): one mesh whose
        primitive i is triangle i of `Scene.triangles()`."""
        if self._mi_scene is None:
            raise RuntimeError("TruthScene is closed")
        return self._mi_scene

    @property
    def mitsuba(self):
        return self._mi

    # -- raw tracing (numpy in, numpy out)

    def _rays(self, origins, directions, maxt):
        mi = self._mi
        o = np.asarray(origins, dtype=np.float32).reshape(-1, 3)
        d = np.asarray(directions, dtype=np.float32).reshape(-1, 3)
        m = np.broadcast_to(np.asarray(maxt, dtype=np.float32), (len(o),))
        ray = mi.Ray3f(
            mi.Point3f(*(mi.Float(np.ascontiguousarray(o[:, k])) for k in range(3))),
            mi.Vector3f(*(mi.Float(np.ascontiguousarray(d[:, k])) for k in range(3))),
        )
        ray.maxt = mi.Float(np.ascontiguousarray(m))
        return ray

    def intersect(self, origins, directions, maxt, *, coherent: bool = False, opaque: bool = False) -> RayHits:
        """Closest hits of rays (origins (N, 3), directions (N, 3), maxt (N,) or scalar).

        Rays start exactly at their origins (no offset is added here) and hits
        with t in (0, maxt) count. Rays pass the holes of cut-out surfaces
        (truth/cutout.py) unless `opaque` (that loop's own queries).
        """
        if self.cutouts is not None and not opaque:
            return self.cutouts.intersect(self, origins, directions, maxt, coherent=coherent)
        import drjit as dr

        mi = self._mi
        o = np.asarray(origins).reshape(-1, 3)
        n = len(o)
        t_out = np.full(n, np.inf, np.float32)
        prim_out = np.full(n, -1, np.int64)
        uv_out = np.zeros((n, 2), np.float32)
        if n == 0 or len(self.triangles) == 0:
            return RayHits(t_out, prim_out, uv_out)
        d = np.asarray(directions).reshape(-1, 3)
        m = np.broadcast_to(np.asarray(maxt, dtype=np.float64), (n,))
        for a in range(0, n, MAX_WAVEFRONT):
            b = min(n, a + MAX_WAVEFRONT)
            ray = self._rays(o[a:b], d[a:b], m[a:b])
            pi = self.mi_scene.ray_intersect_preliminary(ray, coherent=mi.Bool(coherent))
            dr.eval(pi.t, pi.prim_index, pi.prim_uv)
            t = np.array(pi.t, dtype=np.float32)
            hit = np.isfinite(t)
            prim = np.array(pi.prim_index, dtype=np.int64)
            uv = np.stack([np.array(pi.prim_uv.x, np.float32), np.array(pi.prim_uv.y, np.float32)], -1)
            del pi, ray
            t_out[a:b] = np.where(hit, t, np.inf)
            prim_out[a:b] = np.where(hit, prim, -1)
            uv_out[a:b] = np.where(hit[:, None], uv, 0.0)
        return RayHits(t_out, prim_out, uv_out)

    def occluded(self, origins, directions, maxt) -> np.ndarray:
        """(N,) bool: does each ray hit anything with t in (0, maxt)? (any-hit, faster
        than `intersect`; for AO and other visibility queries)."""
        if self.cutouts is not None:  # holes: answered by the closest-hit loop through them
            return self.intersect(origins, directions, maxt).hit
        import drjit as dr

        o = np.asarray(origins).reshape(-1, 3)
        n = len(o)
        out = np.zeros(n, bool)
        if n == 0 or len(self.triangles) == 0:
            return out
        d = np.asarray(directions).reshape(-1, 3)
        m = np.broadcast_to(np.asarray(maxt, dtype=np.float64), (n,))
        for a in range(0, n, MAX_WAVEFRONT):
            b = min(n, a + MAX_WAVEFRONT)
            ray = self._rays(o[a:b], d[a:b], m[a:b])
            hit = self.mi_scene.ray_test(ray)
            dr.eval(hit)
            out[a:b] = np.array(hit, dtype=bool)
            del hit, ray
        return out

    def hit_points(self, hits: RayHits) -> np.ndarray:
        """(N, 3) float64 hit positions from barycentrics on the float32 triangles
        (exactly on the triangle plane, unlike o + t d); nan where no hit."""
        out = np.full((len(hits.prim), 3), np.nan)
        h = hits.hit
        tri = self.triangles[hits.prim[h]].astype(np.float64)
        b1 = hits.uv[h, 0:1].astype(np.float64)
        b2 = hits.uv[h, 1:2].astype(np.float64)
        out[h] = (1.0 - b1 - b2) * tri[:, 0] + b1 * tri[:, 1] + b2 * tri[:, 2]
        return out

    def offset_origins(self, positions: np.ndarray, normals: np.ndarray) -> np.ndarray:
        """Ray origins for secondary rays: positions moved by `epsilon` along normals
        (which must point to the side the rays leave towards). float64 (..., 3)."""
        return np.asarray(positions, np.float64) + self.epsilon * np.asarray(normals, np.float64)

    def _shadow_hits(self, receivers: np.ndarray, o: np.ndarray, d: np.ndarray, maxt: np.ndarray,
                     targets: np.ndarray | None = None) -> RayHits:
        """Closest occluders of shadow rays o + t d, t in (0, maxt), ignoring hits on
        triangles whose plane passes within SHADOW_RAY_PLANE_ULPS of the ray's
        receiver (float32 error on the receiver's own or a coplanar surface): such a
        ray is traced on from just past the hit. t is measured from o.

        targets: (N, 3) the points the rays end at when they end on a surface (the
        samples of an area light's emitter, `truth/area.py`): hits on triangles whose
        plane passes within the same tolerance of the target are ignored too (a
        segment meets its end point's plane only there). None: receivers only."""
        t_out = np.full(len(o), np.inf, np.float32)
        prim_out = np.full(len(o), -1, np.int64)
        uv_out = np.zeros((len(o), 2), np.float32)
        start = np.zeros(len(o))  # distance already travelled along d
        active = np.arange(len(o))
        for k in range(SHADOW_RAY_MAX_SKIPS + 1):
            sel = slice(None) if k == 0 else active  # every ray at first: views, not gathered copies
            oa = o[sel] + start[sel, None] * d[sel]
            hits = self.intersect(oa, d[sel], np.maximum(maxt[sel] - start[sel], 0.0))
            h = hits.hit & (maxt[sel] > start[sel])
            spurious = h.copy()  # the receiver-plane test only where there is a hit
            spurious[h] = self._through_receiver(receivers[active[h]], hits.prim[h])
            if targets is not None and h.any():
                spurious[h] |= self._through_receiver(targets[active[h]], hits.prim[h])
            real = h & ~spurious
            idx = active[real]
            t_out[idx] = start[idx] + hits.t[real]
            prim_out[idx] = hits.prim[real]
            uv_out[idx] = hits.uv[real]
            if not spurious.any() or k == SHADOW_RAY_MAX_SKIPS:
                break
            # Go on from just past the discarded hit (a step that grows, so float32
            # rounding of the new origin cannot stall the ray).
            step = (2.0**k) * _HALF_ULP * _absmax3(oa[spurious])
            active = active[spurious]
            start[active] += np.maximum(hits.t[spurious].astype(np.float64), step)
        return RayHits(t_out, prim_out, uv_out)

    def _through_receiver(self, receivers: np.ndarray, prim: np.ndarray) -> np.ndarray:
        """(N,) bool: does triangle prim[i] (>= 0) lie in a plane through receivers[i],
        within SHADOW_RAY_PLANE_ULPS float32 half-ulps of the larger of their coordinates?"""
        prim = np.maximum(prim, 0)
        v0, tri_reach = self._plane_data()
        off_plane = np.abs(np.einsum("ij,ij->i", self.face_normals[prim], receivers - v0[prim]))
        reach = np.maximum(tri_reach[prim], _absmax3(receivers))
        return off_plane <= SHADOW_RAY_PLANE_ULPS * _HALF_ULP * reach

    def _plane_data(self) -> tuple[np.ndarray, np.ndarray]:
        """Per triangle, cached: the first corner in float64 (N, 3) and the largest
        |coordinate| of its corners (N,) float32, for `_through_receiver`."""
        data = self.__dict__.get("_plane_cache")
        if data is None:
            data = (self.triangles[:, 0].astype(np.float64), np.abs(self.triangles).max(axis=(1, 2)))
            self.__dict__["_plane_cache"] = data
        return data

    def _twin_sides(self, directions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Two unit vectors perpendicular to each ray and to each other, diagonal to
        the coordinate axes (so that neither runs along an axis-aligned edge)."""
        d = np.asarray(directions, np.float64)
        helper = np.where(np.abs(d[:, :1]) < 0.6, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
        side = np.cross(d, helper) + 0.5 * np.cross(d, np.cross(d, helper))
        side /= np.linalg.norm(side, axis=-1, keepdims=True)
        return side, np.cross(d, side)

    def _repair_leaks(self, o, d, maxt, hits: RayHits, suspect: np.ndarray) -> RayHits:
        """Mend rays that slipped through a shared edge.

        Each suspect ray gets four parallel twins, LEAK_NUDGE_REL * scale away on
        either side along two perpendicular directions. When both twins of one
        opposite pair hit something clearly nearer than the ray did, at about the
        same distance as each other, the ray ran between two rays that both hit
        one surface: it leaked. It then gets its own exact
        hit on the nearer twin's triangle plane (float64). At a true silhouette or
        shadow edge at most one twin of each pair crosses it, so nothing changes.
        """
        idx = np.flatnonzero(suspect)
        if idx.size == 0:
            return hits
        maxt = np.broadcast_to(np.asarray(maxt, np.float64), (len(o),))
        oo, dd = np.asarray(o, np.float64)[idx], np.asarray(d, np.float64)[idx]
        step = LEAK_NUDGE_REL * self.scale
        sides = self._twin_sides(dd)
        twins = [self.intersect(oo + sign * step * side, dd, maxt[idx]) for side in sides for sign in (1.0, -1.0)]
        t_now = hits.t[idx]
        nearer = [tw.hit & (tw.t < t_now * (1.0 - LEAK_DEPTH_JUMP)) for tw in twins]

        def agree(a, b):  # both twins of a pair on one surface: about the same distance
            with np.errstate(invalid="ignore"):  # inf - inf where both missed
                close = np.abs(twins[a].t - twins[b].t) <= LEAK_DEPTH_JUMP * np.minimum(twins[a].t, twins[b].t)
            return nearer[a] & nearer[b] & close

        leaked = agree(0, 1) | agree(2, 3)
        if not leaked.any():
            return hits
        # The nearest twin hit among the qualifying ones gives the triangle to re-hit.
        t_twins = np.stack([np.where(n, tw.t, np.inf) for n, tw in zip(nearer, twins)])
        best = np.argmin(t_twins, axis=0)
        prim2 = np.stack([tw.prim for tw in twins])[best, np.arange(len(idx))]
        sel, prim2, oo, dd = idx[leaked], prim2[leaked], oo[leaked], dd[leaked]
        tri = self.triangles[prim2].astype(np.float64)
        e1, e2 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
        nrm = np.cross(e1, e2)
        with np.errstate(divide="ignore", invalid="ignore"):
            t_new = np.einsum("ij,ij->i", nrm, tri[:, 0] - oo) / np.einsum("ij,ij->i", nrm, dd)
            q = oo + t_new[:, None] * dd - tri[:, 0]
            g11, g12, g22 = (np.einsum("ij,ij->i", a, b) for a, b in ((e1, e1), (e1, e2), (e2, e2)))
            r1, r2 = np.einsum("ij,ij->i", q, e1), np.einsum("ij,ij->i", q, e2)
            den = g11 * g22 - g12 * g12
            b1 = np.clip((g22 * r1 - g12 * r2) / den, 0.0, 1.0)
            b2 = np.clip((g11 * r2 - g12 * r1) / den, 0.0, 1.0 - b1)
        ok = np.isfinite(t_new) & (t_new > 0) & (t_new < hits.t[sel])
        if self.cutouts is not None:  # the exact re-hit must not land in a hole of a cut-out (truth/cutout.py)
            ok &= ~self.cutouts.holes(prim2, np.stack([b1, b2], -1))
        sel = sel[ok]
        t, prim, uv = hits.t.copy(), hits.prim.copy(), hits.uv.copy()
        t[sel], prim[sel] = t_new[ok], prim2[ok]
        uv[sel] = np.stack([b1[ok], b2[ok]], -1)
        return RayHits(t, prim, uv)

    # -- truth

    def ao(self, gbuffer: GBuffer, *, radius: float, samples: int, seed: int = 0, **options) -> AOTruth:
        """Ambient-occlusion truth at the G-buffer's hits (`shadowcheck.truth.ao.trace_ao`)."""
        from shadowcheck.truth.ao import trace_ao

        return trace_ao(self, gbuffer, radius=radius, samples=samples, seed=seed, **options)

    def gbuffer(self, view: View) -> GBuffer:
        """Primary hits through every pixel centre of `view` (one wavefront).

        Perspective views run in Dr.Jit kernels (`shadowcheck.truth.fast.gbuffer`,
        the same answer as `_gbuffer_numpy`, the reference, which serves the rest)."""
        # any film size: the kernels run in chunks of 2^20 pixels that start where the reference's
        # MAX_WAVEFRONT batches do, so Embree meets the same packets (an 8K film: 33 M pixels)
        if view.kind == "perspective" and len(self.triangles) and view.width * view.height > 0:
            from shadowcheck.truth import fast

            return fast.gbuffer(self, view)
        return self._gbuffer_numpy(view)

    def _gbuffer_numpy(self, view: View) -> GBuffer:
        """The reference implementation of `gbuffer` (numpy float64 around `intersect`)."""
        h, w = view.height, view.width
        origins, dirs, t_min, t_max = camera.primary_rays(view)
        o = (origins + dirs * t_min[..., None]).reshape(-1, 3)
        d = dirs.reshape(-1, 3)
        maxt = (t_max - t_min).reshape(-1)
        hits = self.intersect(o, d, maxt, coherent=True)
        t_img = hits.t.reshape(h, w).astype(np.float64)
        hits = self._repair_leaks(o, d, maxt, hits, _spikes(t_img, LEAK_DEPTH_JUMP).reshape(-1))
        hit = hits.hit
        pos = self.hit_points(hits)
        normal = np.zeros((len(d), 3))
        nrm = self.face_normals[hits.prim[hit]]
        flip = np.einsum("ij,ij->i", nrm, d[hit]) > 0.0
        nrm[flip] *= -1.0
        normal[hit] = nrm
        depth = np.full(len(d), np.inf)
        depth[hit] = camera.eye_depth(view, pos[hit])
        shape_id = np.full(len(d), -1, np.int32)
        shape_id[hit] = self.shape_ids[hits.prim[hit]]
        return GBuffer(
            depth=depth.astype(np.float32).reshape(h, w),
            position=pos.astype(np.float32).reshape(h, w, 3),
            normal=normal.astype(np.float32).reshape(h, w, 3),
            shape_id=shape_id.reshape(h, w),
        )

    def area_light(self, gbuffer: GBuffer, light: Light, *, samples: int | None = None, seed: int = 0,
                   target_stderr: float | None = None, **options) -> SoftLightTruth:
        """Soft-shadow truth of an area light at the G-buffer's hits: visibility and
        irradiance ratio with their standard errors and the states lit / umbra /
        penumbra (`shadowcheck.truth.area.trace_area_light`; samples None: its
        DEFAULT_SAMPLES)."""
        from shadowcheck.truth.area import DEFAULT_SAMPLES, trace_area_light

        return trace_area_light(self, gbuffer, light, samples=DEFAULT_SAMPLES if samples is None else samples,
                                seed=seed, target_stderr=target_stderr, **options)

    def light(self, gbuffer: GBuffer, light: Light) -> LightTruth:
        """Per-pixel light states and occluder distances for one light (one shadow
        ray per pixel that faces the light and lies inside its cone). Hard lights
        only: an area light's truth is `area_light`.

        Point, spot and directional lights run in Dr.Jit kernels over chunks of pixels
        (`shadowcheck.truth.fast_light.light`: the same answer as `_light_numpy`, the
        reference, which serves the other kinds)."""
        if light.kind == "area":
            raise ValueError(f"light {light.index} ({light.name}) is an area light: use TruthScene.area_light")
        from shadowcheck.truth import fast_light

        if len(self.triangles) and fast_light.applies(light):  # (a first hit on a cut-out: the reference's loop)
            return fast_light.light(self, gbuffer, light)
        return self._light_numpy(gbuffer, light)

    def _light_numpy(self, gbuffer: GBuffer, light: Light) -> LightTruth:
        """The reference implementation of `light` (numpy float64 around `intersect`)."""
        shape = gbuffer.shape
        state = np.full(shape, BACKGROUND, np.uint8)
        occ = np.full(shape, np.inf, np.float32)
        cov = gbuffer.shape_id >= 0
        p = gbuffer.position[cov].astype(np.float64)
        n = gbuffer.normal[cov].astype(np.float64)
        sub, trace, pt, o, d, maxt = self._shadow_rays_of(p, n, light)
        if trace.any():
            hits = self._shadow_hits(pt, o, d, maxt)
            # Leak repair on pixels whose lit/shadowed answer differs from a neighbour's.
            blocked_img = np.zeros(shape, bool)
            traced_img = np.zeros(shape, bool)
            traced_img.reshape(-1)[np.flatnonzero(cov.reshape(-1))[trace]] = True  # a view: traced_img is contiguous
            blocked_img[traced_img] = hits.hit
            suspect_img = traced_img & _differs_from_a_neighbour(blocked_img, traced_img)
            hits = self._mend_shadow_hits(pt, o, d, maxt, hits, suspect_img[traced_img])
            blocked = hits.hit
            tsub = np.where(blocked, SHADOWED, LIT).astype(np.uint8)
            sub[trace] = tsub
            occ_sub = np.full(len(p), np.inf)
            occ_sub[trace] = occluder_distances(pt, o, d, hits)
            occ[cov] = occ_sub.astype(np.float32)
        state[cov] = sub
        return LightTruth(state=state, occluder_distance=occ)

    def _shadow_rays_of(self, p: np.ndarray, n: np.ndarray, light: Light):
        """Per receiver (float64 positions p and normals n, (M, 3)): its state before
        tracing (FACING_AWAY, OUTSIDE or LIT), which ones are traced, and the traced
        ones' receivers pt, shadow-ray origins o, unit directions d and lengths maxt.
        Row by row: a subset of receivers gets the same values as in the whole set."""
        kind = light_kind(light)
        to_light, _ = kind.to_light(light, p)
        with np.errstate(invalid="ignore"):
            facing = ~(np.einsum("ij,ij->i", n, to_light) > 0.0)  # n.l <= 0 (nan: the light sits on p)
            outside = ~facing & kind.outside(light, to_light)
        sub = np.where(facing, FACING_AWAY, np.where(outside, OUTSIDE, LIT)).astype(np.uint8)
        trace = ~facing & ~outside
        pt = p[trace]
        o = pt + (SHADOW_RAY_BASE_ULPS * _HALF_ULP * _absmax3(pt))[:, None] * n[trace]
        if trace.any():
            d, maxt = kind.shadow_rays(light, o, to_light, trace, reach=2.0 * self.scale + 1.0, end_rel=SHADOW_RAY_END_REL)
        else:
            d, maxt = np.zeros((0, 3)), np.zeros(0)
        return sub, trace, pt, o, d, maxt

    def _mend_shadow_hits(self, pt, o, d, maxt, hits: RayHits, suspect: np.ndarray) -> RayHits:
        """Leak repair of the shadow rays flagged `suspect` (`_repair_leaks`); a mended
        hit is kept only when it is an occluder, never the receiver's plane."""
        repaired = self._repair_leaks(o, d, maxt, hits, suspect)
        changed = (repaired.prim != hits.prim) & repaired.hit
        keep = changed.copy()
        keep[changed] = ~self._through_receiver(pt[changed], repaired.prim[changed])
        if changed.any():
            t, prim, uv = hits.t.copy(), hits.prim.copy(), hits.uv.copy()
            t[keep], prim[keep], uv[keep] = repaired.t[keep], repaired.prim[keep], repaired.uv[keep]
            hits = RayHits(t, prim, uv)
        return hits


def _absmax3(x: np.ndarray) -> np.ndarray:
    """np.abs(x).max(axis=-1) of (N, 3) arrays, the same values (max is exact), ~10x
    faster (numpy's reduction over a length-3 axis runs one tiny loop per row)."""
    a = np.abs(x)
    return np.maximum(np.maximum(a[:, 0], a[:, 1]), a[:, 2])


def _neighbours(img: np.ndarray, fill):
    """The 8 neighbours of every pixel, edge pixels padded with `fill`: (8, H, W)."""
    pad = np.pad(img, 1, constant_values=fill)
    h, w = img.shape
    return np.stack([pad[1 + dy:1 + dy + h, 1 + dx:1 + dx + w] for dy in (-1, 0, 1) for dx in (-1, 0, 1) if dy or dx])


# Opposite neighbour offsets (dy, dx): N-S, W-E, NW-SE, NE-SW.
_OPPOSITE = ((-1, 0), (0, -1), (-1, -1), (-1, 1))


def _spikes(t: np.ndarray, ratio: float) -> np.ndarray:
    """Pixels whose ray parameter is larger (or missing) by `ratio` than *both*
    neighbours of some opposite pair: the signature of a ray that slipped through
    a surface its neighbours hit. A receding floor or the far side of a silhouette
    rises on one side only, so it is not flagged (a few hundred suspects, not
    most of the image)."""
    pad = np.pad(t, 1, constant_values=np.inf)
    h, w = t.shape
    out = np.zeros(t.shape, bool)
    for dy, dx in _OPPOSITE:
        a = pad[1 + dy:1 + dy + h, 1 + dx:1 + dx + w]
        b = pad[1 - dy:1 - dy + h, 1 - dx:1 - dx + w]
        out |= t > np.maximum(a, b) * (1.0 + ratio)
    return out


def _differs_from_a_neighbour(flag: np.ndarray, valid: np.ndarray) -> np.ndarray:
    nb = _neighbours(flag, False)
    nb_valid = _neighbours(valid, False)
    return np.any(nb_valid & (nb != flag[None]), axis=0)


def compute_truth(scene: Scene, view: View | int, light_indices=None) -> Truth:
    """G-buffer and per-light truth for one view (all lights when light_indices is None).

    `Truth.seconds` is the wall time of this call (building the BVH included).
    """
    t0 = time.perf_counter()
    if isinstance(view, (int, np.integer)):
        view = scene.view(int(view))
    indices = range(len(scene.lights)) if light_indices is None else [int(j) for j in light_indices]
    lights = [scene.light(j) for j in indices]
    with TruthScene(scene) as ts:
        gb = ts.gbuffer(view)
        out = {li.index: ts.light(gb, li) for li in lights}
    return Truth(gbuffer=gb, lights=out, seconds=time.perf_counter() - t0)
