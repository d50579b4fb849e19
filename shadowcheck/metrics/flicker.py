"""Flicker over a camera path that depends only on the technique (numpy only).

For a static scene and light the true visibility of a world point does not change as
the camera moves. So the technique is evaluated at fixed world points (the visible
surface points of a reference frame, `pipeline.path`), once per frame with that
frame's maps, and every change of its answer there is the technique's own flicker:

- toggle rate: lit <-> shadowed changes (visibility >= 0.5 or not) per point per pair
  of consecutive frames in which the point is visible and evaluated;
- mean |delta V|: the mean absolute change of the visibility over the same pairs (what
  a filtered method's shimmer is);
- temporal std: per point, the standard deviation (population) of its visibility over
  the frames where it is visible, averaged over the points seen at least twice.

The truth's value of all three is 0 by construction. A point hidden in a frame (behind
another surface in that frame's depth, or outside its film or clip planes:
`visible_in`) is skipped there and counted. Pair the flicker with the per-frame error:
a blur can buy stability, but not without the error showing it.
"""

from __future__ import annotations

import numpy as np

from shadowcheck.model.camera import eye_depth, gl_projection_matrix, gl_view_matrix
from shadowcheck.model.scene import View

#: A point counts as visible when its eye depth is at most the largest truth depth of the
#: 3 x 3 pixels around its projection times (1 + this): a depth-buffer test that stays
#: right on grazing planes (where one pixel spans a long depth range).
OCCLUSION_REL = 1e-3


def project_to_pixels(view: View, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(row, column, in_view) of (P, 3) scene-frame points in the view's film (row 0 =
    top; the project's one camera model); in_view: in front of the eye, inside the
    film and between the clip planes."""
    p = np.asarray(points, np.float64)
    clip = np.concatenate([p, np.ones((len(p), 1))], axis=1) @ (gl_projection_matrix(view) @ gl_view_matrix(view)).T
    w = clip[:, 3]
    with np.errstate(divide="ignore", invalid="ignore"):
        ndc = clip[:, :3] / w[:, None]
    col = np.floor((ndc[:, 0] + 1.0) * 0.5 * view.width)
    row = np.floor((1.0 - ndc[:, 1]) * 0.5 * view.height)
    inside = (w > 0) & np.all(np.abs(ndc) <= 1.0, axis=1) & np.isfinite(col) & np.isfinite(row)
    col = np.clip(np.nan_to_num(col), 0, view.width - 1).astype(np.int64)
    row = np.clip(np.nan_to_num(row), 0, view.height - 1).astype(np.int64)
    return row, col, inside


def visible_in(view: View, depth: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(P,) bool: which points the view sees, against its (H, W) depth image (distance
    from the eye, inf on background): projected into the film, and not farther than the
    farthest depth of the 3 x 3 pixels around their pixel (OCCLUSION_REL)."""
    row, col, inside = project_to_pixels(view, points)
    h, w = depth.shape
    pad = np.pad(np.asarray(depth, np.float64), 1, constant_values=-np.inf)  # outside the film hides nothing
    far = np.full(len(row), -np.inf)
    for dr in (0, 1, 2):
        for dc in (0, 1, 2):
            far = np.maximum(far, pad[row + dr, col + dc])
    d = eye_depth(view, np.asarray(points, np.float64))
    return inside & (d <= far * (1.0 + OCCLUSION_REL))


def flicker_metrics(values: np.ndarray) -> tuple[dict, dict]:
    """The three flicker numbers of (F, P) visibilities (nan where a point is hidden or
    not evaluated in a frame) and per-point images for the report: toggles (P,) and
    temporal std (P,) (nan for points seen fewer than twice). None where there is no
    pair of consecutive frames to compare."""
    v = np.asarray(values, np.float64)
    seen = np.isfinite(v)
    pair = seen[1:] & seen[:-1]
    lit = v >= 0.5
    toggles = (lit[1:] != lit[:-1]) & pair
    delta = np.where(pair, np.abs(np.nan_to_num(v[1:]) - np.nan_to_num(v[:-1])), 0.0)
    pairs = int(pair.sum())
    count = seen.sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.nansum(v, axis=0) / count
        std = np.sqrt(np.nansum((v - mean) ** 2, axis=0) / count)
    std = np.where(count >= 2, std, np.nan)
    some = np.isfinite(std)
    metrics = {
        "flicker_toggle_rate": float(toggles.sum()) / pairs if pairs else None,
        "flicker_mean_abs_delta": float(delta.sum()) / pairs if pairs else None,
        "flicker_temporal_std": float(std[some].mean()) if some.any() else None,
        "flicker_pairs": pairs,
    }
    return metrics, {"toggles": toggles.sum(axis=0), "temporal_std": std}
