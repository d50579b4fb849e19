"""A Mitsuba projector's frustum, read from the emitter itself (the loader's helper).

Mitsuba's projector keeps its field of view (after `fov_axis` / `focal_length`, as
float32) and the aspect of its irradiance texture inside its `camera_to_sample`
matrix and exposes neither; its `sample_direction` returns the uv that matrix gives a
point (uv = 0.5 - 0.5 (x / z) / tan_x, likewise y: src/emitters/projector.cpp, the
perspective camera's mapping). Two probe points on the local x and y axes give the
half-angle tangents, so the frustum is the one Mitsuba lights, whatever way the file
states it.
"""

from __future__ import annotations

import numpy as np


def projector_frustum(mi, emitter, to_world: np.ndarray) -> tuple[float, float]:
    """(tan_x, tan_y): the tangents of the projector's half-angles along its local x
    and y axes (local = `to_world`'s inverse)."""
    import drjit as dr  # only under truth/: Dr.Jit

    probes = np.array([[1.0, 0.0, 1.0], [0.0, 1.0, 1.0]]) @ to_world[:3, :3].T + to_world[:3, 3]
    it = dr.zeros(mi.Interaction3f, 2)
    it.p = mi.Point3f(*(probes[:, k].astype(np.float64) for k in range(3)))
    ds, _ = emitter.sample_direction(it, mi.Point2f(0.5, 0.5))
    uv = np.array(ds.uv, np.float64).reshape(2, 2)  # rows u, v; columns: the two probes
    with np.errstate(divide="ignore"):
        return float(0.5 / (0.5 - uv[0, 0])), float(0.5 / (0.5 - uv[1, 1]))
