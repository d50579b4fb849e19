"""Closest-hit records and the leak-repair constants shared by the numpy truth
(`trace.py`) and its Dr.Jit fast paths (`fast.py`).

`RayHits` is what every tracer returns; the constants say when a primary ray is a
leak suspect and how far its twins are moved (see `trace.TruthScene._repair_leaks`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from shadowcheck.lights.base import norm3

# Leak repair: distance between a suspect ray and its re-traced twin, relative to
# the scene scale (16 ulps of float32 coordinates of the scene's size; far below
# a pixel footprint, far above Embree's non-watertight band at edges).
LEAK_NUDGE_REL = 1e-6
# A pixel is a primary-ray suspect when its depth exceeds a neighbour's by this ratio.
LEAK_DEPTH_JUMP = 1e-3


@dataclass(frozen=True, eq=False)
class RayHits:
    """Closest hits of a batch of N rays.

    t: (N,) float32 ray parameter of the hit (inf where none), in units of the
    direction's length. prim: (N,) int64 triangle index into `Scene.triangles()`
    (-1 where none). uv: (N, 2) float32 barycentrics (b1, b2) of the hit:
    point = (1 - b1 - b2) * v0 + b1 * v1 + b2 * v2.
    """

    t: np.ndarray
    prim: np.ndarray
    uv: np.ndarray

    @property
    def hit(self) -> np.ndarray:
        return self.prim >= 0


def occluder_distances(pt, o, d, hits: RayHits) -> np.ndarray:
    """(M,) float64 distance from each receiver pt to its shadow ray's (o + t d) occluder
    (inf: none); the numpy light pass and its Dr.Jit fast path share it."""
    blocked = hits.hit
    dist = np.full(len(o), np.inf)
    dist[blocked] = norm3(o[blocked] + hits.t[blocked, None].astype(np.float64) * d[blocked] - pt[blocked])
    return dist
