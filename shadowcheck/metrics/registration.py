"""Is an engine's image registered with the truth's pixels? (numpy only; `shadowcheck score`).

Misregistration is detected, not scored: a shadow mask drawn from another camera would
be charged with errors that are the camera's, not the shadow algorithm's.

- With the engine's depth: `depth_agreement` compares it, as view-axis depth, with the
  truth's on every pixel either side covers (both background agree; otherwise within
  DEPTH_AGREEMENT_REL plus what the file's depth encoding can resolve). Below
  MIN_DEPTH_AGREEMENT `explain` tries the usual causes on the truth's depth (rows or
  columns flipped, pixel centres half a pixel off, another field of view, another depth
  kind or convention) and names the one that agrees best.
- Without depth: `edge_shift` cross-correlates the shadow edges: the integer shift (and
  row flip) of the engine's mask that best matches the truth's near its shadow edges.
  A best match away from (0, 0) is a warning, not a verdict (a wrong shadow can look
  shifted too).

Sampling the truth at sub-pixel offsets interpolates *inverse* view-axis depth, which
is affine in screen space on every plane (exact on flat triangles, away from
silhouettes).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: The engine's depth matches the truth's at a pixel within this relative difference ...
DEPTH_AGREEMENT_REL = 1e-3
#: ... plus this many steps of the depth file's encoding (PNG integers, half floats).
DEPTH_ENCODING_STEPS = 1.5
#: Below this fraction of agreeing pixels the image is not scored (issue 17: 99 %).
MIN_DEPTH_AGREEMENT = 0.99
#: A hypothesis is named as the likely cause when it agrees on at least this fraction ...
MIN_EXPLAINED = 0.5
#: ... and on this much more than the image as it is.
MIN_GAIN = 0.05
#: Field-of-view errors tried (degrees, both signs) and orthographic extent errors (relative).
FOV_ERRORS_DEG = (0.1, 0.25, 0.5, 1.0, 2.0, 3.0, 5.0, 10.0)
EXTENT_ERRORS_REL = (0.005, 0.01, 0.02, 0.05, 0.1)
#: Engine depth within this fraction of the far plane (or at the cleared value) is background.
BACKGROUND_FRACTION = 1e-6
#: The edge test: shifts tried (pixels, each axis), the band around the truth's shadow edges
#: it looks at (pixels), and when a shifted match warrants a warning.
EDGE_SHIFTS = 2
EDGE_BAND = 2
EDGE_MIN_PIXELS = 10
EDGE_GAIN = 0.5

DEPTH_KINDS = ("linear", "distance", "window")
DEPTH_CONVENTIONS = ("gl", "d3d", "reversed")


@dataclass(frozen=True)
class Camera:
    """What the depth conversions need of a view: perspective or not, world near/far,
    the film size, the principal point (pixels from the top-left corner), the fields of
    view (perspective, degrees) and per pixel the cosine between its ray and the view
    axis ((H, W), for 'distance' depth)."""

    perspective: bool
    near: float
    far: float
    width: int
    height: int
    principal_px: tuple[float, float]
    fov_x_deg: float
    ray_cos: np.ndarray


def to_axis_depth(values: np.ndarray, kind: str, convention: str, cam: Camera, step=None) -> tuple[np.ndarray, np.ndarray]:
    """(view-axis depth (H, W) float64, nan on background; its encoding resolution in
    depth units (H, W)) of an engine's depth image.

    kind 'linear': view-axis depth in world units (Unity's LinearEyeDepth, Godot's linear
    depth); 'distance': distance from the eye (shadowcheck's own depth images); 'window':
    depth-buffer values in [0, 1] for the view's near/far: convention 'gl' (window depth
    of glDepthRange(0, 1)) and 'd3d' (NDC depth 0..1) are the same numbers, 'reversed'
    is reversed Z (1 near, 0 far). step: (H, W) or scalar resolution of the stored values
    (None: exact)."""
    v = np.asarray(values, np.float64)
    n, f = cam.near, cam.far
    step = np.zeros_like(v) if step is None else np.broadcast_to(np.asarray(step, np.float64), v.shape)
    with np.errstate(divide="ignore", invalid="ignore"):
        if kind in ("linear", "distance"):
            z = v * (cam.ray_cos if kind == "distance" else 1.0)
            res = step * (cam.ray_cos if kind == "distance" else 1.0)
            background = ~np.isfinite(v) | (v <= 0) | (z >= f * (1.0 - BACKGROUND_FRACTION))
        elif kind == "window":
            d = 1.0 - v if convention == "reversed" else v
            background = d >= 1.0 - BACKGROUND_FRACTION
            if cam.perspective:
                z = f * n / (f - d * (f - n))  # d = f (z - n) / (z (f - n))
                res = step * z * z * (f - n) / (f * n)
            else:
                z = n + d * (f - n)
                res = step * (f - n)
        else:
            raise ValueError(f"depth kind {kind!r}: choose from {', '.join(DEPTH_KINDS)}")
    z = np.where(background | ~np.isfinite(z), np.nan, z)
    return z, np.where(np.isfinite(z), res, 0.0)


def depth_agreement(engine_z: np.ndarray, truth_z: np.ndarray, resolution=0.0) -> tuple[float, np.ndarray, int]:
    """(fraction of the pixels either side covers on which both agree, the (H, W) bool
    disagreement image, pixels compared). Depths: view-axis, nan on background."""
    e_cov, t_cov = np.isfinite(engine_z), np.isfinite(truth_z)
    either = e_cov | t_cov
    with np.errstate(invalid="ignore"):
        close = np.abs(engine_z - truth_z) <= DEPTH_AGREEMENT_REL * np.abs(truth_z) + DEPTH_ENCODING_STEPS * resolution
    agree = (e_cov & t_cov & close) | (~either)
    compared = int(either.sum())
    fraction = float((agree & either).sum() / compared) if compared else float("nan")
    return fraction, either & ~agree, compared


def sample(truth_z: np.ndarray, shape_id: np.ndarray, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
    """The truth's view-axis depth at continuous pixel coordinates (xs, ys) (pixel (i, j)
    has its centre at (i + 0.5, j + 0.5)): bilinear in inverse depth where the four
    neighbours show one shape, else the nearest pixel; nan outside the image and on background."""
    h, w = truth_z.shape
    inv = np.where(np.isfinite(truth_z), 1.0 / truth_z, np.nan)
    x, y = xs - 0.5, ys - 0.5
    x0, y0 = np.floor(x).astype(np.int64), np.floor(y).astype(np.int64)
    fx, fy = x - x0, y - y0
    inside = (x >= -0.5) & (x <= w - 0.5) & (y >= -0.5) & (y <= h - 0.5)
    xa, xb = np.clip(x0, 0, w - 1), np.clip(x0 + 1, 0, w - 1)
    ya, yb = np.clip(y0, 0, h - 1), np.clip(y0 + 1, 0, h - 1)
    ids = [shape_id[ya, xa], shape_id[ya, xb], shape_id[yb, xa], shape_id[yb, xb]]
    same = (ids[0] == ids[1]) & (ids[0] == ids[2]) & (ids[0] == ids[3]) & (ids[0] >= 0)
    bilinear = ((1 - fy) * ((1 - fx) * inv[ya, xa] + fx * inv[ya, xb]) + fy * ((1 - fx) * inv[yb, xa] + fx * inv[yb, xb]))
    nx, ny = np.clip(np.floor(xs).astype(np.int64), 0, w - 1), np.clip(np.floor(ys).astype(np.int64), 0, h - 1)
    value = np.where(same, bilinear, inv[ny, nx])
    with np.errstate(divide="ignore"):
        return np.where(inside & np.isfinite(value) & (value > 0), 1.0 / value, np.nan)


def _pixel_grid(h: int, w: int) -> tuple[np.ndarray, np.ndarray]:
    return np.meshgrid(np.arange(w) + 0.5, np.arange(h) + 0.5)


def hypotheses(truth_z: np.ndarray, shape_id: np.ndarray, cam: Camera):
    """(cause, hint, the truth's depth as that cause would make the engine's) for every
    misregistration `explain` tries."""
    h, w = truth_z.shape
    xs, ys = _pixel_grid(h, w)
    yield "flipped rows", "row 0 must be the top row: pass --flip-y (or flip the image before writing it)", truth_z[::-1]
    yield "flipped columns", "the image is mirrored left-right: check the camera's handedness", truth_z[:, ::-1]
    for dx in (-0.5, 0.0, 0.5):
        for dy in (-0.5, 0.0, 0.5):
            if dx or dy:
                yield (f"off by half a pixel ({dx:+g}, {dy:+g}) px",
                       "sample at the pixel centres: NDC (-1 + (2 i + 1) / W, 1 - (2 j + 1) / H), no half-pixel "
                       "offset (D3D9-style) and no jitter (TAA)", sample(truth_z, shape_id, xs + dx, ys + dy))
    cx, cy = cam.principal_px
    if cam.perspective:
        t = np.tan(np.radians(cam.fov_x_deg) / 2.0)
        for err in FOV_ERRORS_DEG:
            for sign in (1.0, -1.0):
                fov = cam.fov_x_deg + sign * err
                if not 0.0 < fov < 180.0:
                    continue
                s = np.tan(np.radians(fov) / 2.0) / t
                yield (f"other fov: the engine's horizontal fov looks {sign * err:+g} deg off ({fov:.6g} instead of "
                       f"{cam.fov_x_deg:.6g} deg)", "use projection_gl / fov_x_deg and fov_y_deg of `shadowcheck views` "
                       "(mind which axis the engine's fov is on)", sample(truth_z, shape_id, cx + (xs - cx) * s, cy + (ys - cy) * s))
    else:
        for err in EXTENT_ERRORS_REL:
            for sign in (1.0, -1.0):
                s = 1.0 + sign * err
                yield (f"other orthographic size: the engine's view looks {sign * err * 100:+g} % wider",
                       "use ortho_half_width / ortho_half_height of `shadowcheck views`",
                       sample(truth_z, shape_id, cx + (xs - cx) * s, cy + (ys - cy) * s))


def explain(engine_raw: np.ndarray, kind: str, convention: str, truth_z: np.ndarray, shape_id: np.ndarray,
            cam: Camera, step=None) -> dict:
    """The registration of an engine's depth image: its agreement with the truth's depth
    and, below MIN_DEPTH_AGREEMENT, the likely cause (None when no hypothesis explains it)
    with the agreement each hypothesis reached."""
    engine_z, res = to_axis_depth(engine_raw, kind, convention, cam, step)
    agreement, wrong, compared = depth_agreement(engine_z, truth_z, res)
    out = {"depth_agreement": agreement, "disagreeing_pixels": int(wrong.sum()), "compared_pixels": compared,
           "min_agreement": MIN_DEPTH_AGREEMENT, "registered": bool(agreement >= MIN_DEPTH_AGREEMENT),
           "cause": None, "hint": None, "tried": {}}
    out["disagreement"] = wrong
    if out["registered"] or not compared:
        out["registered"] = bool(compared) and out["registered"]
        return out
    tried = {}
    for cause, hint, z in hypotheses(truth_z, shape_id, cam):
        tried[cause] = (depth_agreement(engine_z, z, res)[0], hint)
    for other_kind in DEPTH_KINDS:
        for other_conv in (DEPTH_CONVENTIONS if other_kind == "window" else ("gl",)):
            if other_kind == kind and (other_conv == convention or kind != "window"):
                continue
            z, r = to_axis_depth(engine_raw, other_kind, other_conv, cam, step)
            label = f"other depth encoding: the file looks like {other_kind} depth" + (
                f" ({other_conv})" if other_kind == "window" else "")
            flags = f"--depth-kind {other_kind}" + (f" --depth-convention {other_conv}" if other_kind == "window" else "")
            tried[label] = (depth_agreement(z, truth_z, r)[0], f"pass {flags}")
    out["tried"] = {k: v[0] for k, v in tried.items()}
    best = max(tried, key=lambda k: (np.nan_to_num(tried[k][0], nan=-1.0)))
    best_agreement = tried[best][0]
    if best_agreement >= MIN_EXPLAINED and best_agreement >= agreement + MIN_GAIN:
        out["cause"], out["hint"], out["cause_agreement"] = best, tried[best][1], best_agreement
    return out


def _shifted(image: np.ndarray, dx: int, dy: int) -> np.ndarray:
    """image moved by (dx, dy) pixels (out[j, i] = image[j - dy, i - dx]), nan where it has no value."""
    h, w = image.shape
    out = np.full(image.shape, np.nan)
    out[max(dy, 0):h + min(dy, 0), max(dx, 0):w + min(dx, 0)] = \
        image[max(-dy, 0):h + min(-dy, 0), max(-dx, 0):w + min(-dx, 0)]
    return out


def edge_shift(truth_visibility: np.ndarray, engine_lit: np.ndarray) -> dict:
    """The shadow-edge test without depth. truth_visibility: (H, W) 1 lit, 0 shadowed, nan
    where not evaluated; engine_lit: (H, W) 0/1. Returns the mismatch rate near the truth's
    shadow edges for the image as it is and for the best of the integer shifts up to
    EDGE_SHIFTS px and the row flip, and `shifted`: whether the best match is elsewhere
    (and clearly better: at most EDGE_GAIN of the unshifted mismatches, EDGE_MIN_PIXELS fewer)."""
    tv = np.asarray(truth_visibility, np.float64)
    known = np.isfinite(tv)
    edge = np.zeros(tv.shape, bool)
    for axis in (0, 1):
        a = np.swapaxes(tv, 0, axis)
        e = np.swapaxes(edge, 0, axis)
        step = np.isfinite(a[1:]) & np.isfinite(a[:-1]) & (a[1:] != a[:-1])
        e[1:] |= step
        e[:-1] |= step
    band = edge.copy()
    for _ in range(EDGE_BAND):
        grown = band.copy()
        grown[1:] |= band[:-1]
        grown[:-1] |= band[1:]
        grown[:, 1:] |= band[:, :-1]
        grown[:, :-1] |= band[:, 1:]
        band = grown
    band &= known
    ev = np.asarray(engine_lit, np.float64)

    def mismatches(candidate):
        ok = band & np.isfinite(candidate)
        return int((ok & (candidate != tv)).sum()), int(ok.sum())

    results = {}
    for dx in range(-EDGE_SHIFTS, EDGE_SHIFTS + 1):
        for dy in range(-EDGE_SHIFTS, EDGE_SHIFTS + 1):
            results[(dx, dy, False)] = mismatches(_shifted(ev, dx, dy))
    results[(0, 0, True)] = mismatches(ev[::-1].astype(np.float64))
    base_wrong, base_n = results[(0, 0, False)]

    def rate(key):
        wrong, n = results[key]
        return wrong / n if n else float("nan")

    best = min(results, key=lambda k: (np.nan_to_num(rate(k), nan=2.0), abs(k[0]) + abs(k[1]) + k[2]))
    best_wrong = results[best][0]
    shifted = (best != (0, 0, False) and base_n > 0 and best_wrong <= EDGE_GAIN * base_wrong
               and base_wrong - best_wrong >= EDGE_MIN_PIXELS)
    return {"edge_pixels": base_n, "edge_mismatch": rate((0, 0, False)), "best_shift_px": [best[0], best[1]],
            "best_flipped_rows": bool(best[2]), "best_edge_mismatch": rate(best), "shifted": bool(shifted)}
