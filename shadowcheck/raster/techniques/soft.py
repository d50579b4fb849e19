"""What the soft-shadow techniques share (pcf-light, pcss, vsm, evsm, msm; each is its own
module): the light's extent, the light depth they filter, the sample patterns, and
`SoftMapTechnique`, their common `ShadowMapTechnique` base. Not a technique itself.

- **Light extent.** `emitter_size(light, config)`: config.light_size (scene units),
  else the extent of the light's emitter (`Light.emitter.extent`: an area light's hard
  proxy keeps its emitter), else the light kind's own `emitter_size(light)` when it has
  one, else 0. `emitter_angle(light, config)`: config.light_angle (degrees) for a
  directional light, else the kind's `emitter_angle(light)`, else 0. The resolve pass
  receives `LightFrame.size`: the diameter W for a light at a position, 2 tan(angle / 2)
  for a directional light (the penumbra per scene unit of blocker-receiver distance).
- **Light depth.** `light_metric` (shaders/soft.glsl): the distance from the light
  (point, spot) or the depth along the light direction dot(p, l) (directional), in scene
  units, independent of the map's parameterisation (a LiSPSM warp changes where a point
  lands in the map, not its light depth). Moment techniques filter the *normalised*
  light depth z = (metric - lo) / (hi - lo) in [0, 1], lo / hi the metric's range over
  the scene bounds (`LightFrame`, one range per light: every caster and receiver lies in
  the bounds); PCSS averages blocker metrics and needs lo (the nearest caster there can
  be) for its search region.
- **Sample patterns** (`sample_pattern`): 'vogel' (Vogel's golden-angle spiral, exact
  for any count) or 'poisson' (Mitchell's best-candidate Poisson disk, fixed seed), both
  in the unit disk, uploaded as uniforms; the shader rotates them per pixel by a hash of
  the pixel (deterministic) unless config.fixed_pattern.

The pass hooks of `ShadowMapTechnique` do not receive the light; `SoftMapTechnique.render`
hands them the call's renderer with `.light` added (`LitRenderer`), and `shadow_pass`
leaves the `LightFrame` and the maps in `atlas.extra` for the later hooks.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from shadowcheck.lights import light_kind
from shadowcheck.model.scene import Light
from shadowcheck.raster.techniques.base import ShadowMapTechnique
from shadowcheck.raster.uniforms import gl_matrix, set_array, set_uniform
from shadowcheck.shadowmaps.frames import box_corners

#: The normalised light depth range is widened by this fraction of itself on each side,
#: so that receivers and casters on the scene bounds stay inside (0, 1) after float32
#: rounding.
DEPTH_RANGE_MARGIN = 1e-3
#: ... and is at least this fraction of the bounds' diagonal (a lone plane facing a
#: directional light has no depth range at all).
MIN_DEPTH_RANGE = 1e-3
#: Vogel's golden angle (radians).
GOLDEN_ANGLE = math.pi * (3.0 - math.sqrt(5.0))
#: Candidates per point of the best-candidate Poisson disk, and its seed.
POISSON_CANDIDATES = 64
POISSON_SEED = 20050101
#: Largest sample count of a pattern (uniform arrays in the resolve shader).
MAX_SAMPLES = 64


def emitter_size(light: Light, config) -> float:
    """The light's diameter in scene units for a soft-shadow technique (see the module
    docstring): config.light_size, else the extent of the light's emitter (an area
    light and its hard proxy carry `Light.emitter`, whose `extent` is its size along its
    widest direction), else the light kind's `emitter_size(light)` if it has one, else 0."""
    if getattr(config, "light_size", None) is not None:
        return float(config.light_size)
    emitter = getattr(light, "emitter", None)
    if emitter is not None and hasattr(emitter, "extent"):
        return float(emitter.extent)
    own = getattr(light_kind(light), "emitter_size", None)
    return float(own(light)) if callable(own) else 0.0


def emitter_angle(light: Light, config) -> float:
    """A directional light's angular diameter in degrees: config.light_angle, else the
    light kind's `emitter_angle`, else 0."""
    if getattr(config, "light_angle", None) is not None:
        return float(config.light_angle)
    own = getattr(light_kind(light), "emitter_angle", None)
    return float(own(light)) if callable(own) else 0.0


@dataclass(frozen=True)
class LightFrame:
    """The light as the soft techniques see it (float64). position (3,) and direction
    (3,): what the resolve pass receives (`LightKind.resolve_frame`); directional: the
    metric is dot(p, direction), else |p - position|. lo / hi: the metric's range over
    the scene bounds, widened (`DEPTH_RANGE_MARGIN`, `MIN_DEPTH_RANGE`); nearest: the
    unwidened lo (the nearest possible caster). size: W (scene units) or, directional,
    2 tan(angle / 2)."""

    position: np.ndarray
    direction: np.ndarray
    directional: bool
    lo: float
    hi: float
    nearest: float
    size: float

    def metric(self, points: np.ndarray) -> np.ndarray:
        """The light metric of (..., 3) points (float64 twin of soft.glsl `light_metric`)."""
        p = np.asarray(points, np.float64)
        if self.directional:
            return p @ self.direction
        return np.linalg.norm(p - self.position, axis=-1)

    def depth(self, points: np.ndarray) -> np.ndarray:
        """Normalised light depth of (..., 3) points: (metric - lo) / (hi - lo)."""
        return (self.metric(points) - self.lo) / (self.hi - self.lo)

    @property
    def depth_range(self) -> tuple[float, float]:
        """(lo, 1 / (hi - lo)): the shaders' u_depth_range."""
        return float(self.lo), float(1.0 / (self.hi - self.lo))


def light_frame(light: Light, maps, bounds, config) -> LightFrame:
    """The `LightFrame` of a light, its maps and the scene bounds (lo, hi) = its corners."""
    position, direction, _ = light_kind(light).resolve_frame(light, maps)
    position = np.asarray(position, np.float64)
    direction = np.asarray(direction, np.float64)
    lo_b, hi_b = (np.asarray(b, np.float64) for b in bounds)
    corners = box_corners(lo_b, hi_b)
    # a light at infinity (the light kind says so: no finite distance to it)
    directional = bool(np.isinf(light_kind(light).to_light(light, np.zeros((1, 3)))[1][0]))
    if directional:
        values = corners @ direction
        lo, hi = float(values.min()), float(values.max())
        angle = math.radians(emitter_angle(light, config))
        size = 2.0 * math.tan(0.5 * angle)
    else:
        lo = float(np.linalg.norm(np.clip(position, lo_b, hi_b) - position))  # 0 inside the bounds
        hi = float(np.linalg.norm(corners - position, axis=-1).max())
        size = emitter_size(light, config)
    nearest = lo
    span = max(hi - lo, MIN_DEPTH_RANGE * float(np.linalg.norm(hi_b - lo_b)), 1e-12)
    margin = DEPTH_RANGE_MARGIN * span
    lo_w = lo - margin if directional else max(lo - margin, 0.0)
    return LightFrame(position, direction, directional, lo_w, lo + span + margin, nearest, size)


def vogel_disk(count: int) -> np.ndarray:
    """(count, 2) float64 points of Vogel's spiral in the unit disk: radius
    sqrt((i + 0.5) / count), angle i x the golden angle (equal area per point)."""
    i = np.arange(count, dtype=np.float64)
    r = np.sqrt((i + 0.5) / count)
    a = i * GOLDEN_ANGLE
    return np.stack([r * np.cos(a), r * np.sin(a)], axis=1)


def poisson_disk(count: int, *, candidates: int = POISSON_CANDIDATES, seed: int = POISSON_SEED) -> np.ndarray:
    """(count, 2) float64 points of a Poisson disk in the unit disk by Mitchell's best
    candidate (each new point the farthest of `candidates` uniform candidates from the
    points so far), deterministic for a seed; recentred on its mean (a pattern whose
    centroid is off the pixel would shift the shadow) and kept inside the disk."""
    rng = np.random.default_rng(seed + count)

    def uniform(n):
        r = np.sqrt(rng.random(n))
        a = 2.0 * np.pi * rng.random(n)
        return np.stack([r * np.cos(a), r * np.sin(a)], axis=1)

    points = uniform(1)
    while len(points) < count:
        cand = uniform(candidates)
        dist = np.min(np.linalg.norm(cand[:, None, :] - points[None, :, :], axis=-1), axis=1)
        points = np.concatenate([points, cand[np.argmax(dist)][None]])
    points = points - points.mean(axis=0)
    return points / max(1.0, float(np.linalg.norm(points, axis=1).max()))


PATTERNS = {"vogel": vogel_disk, "poisson": poisson_disk}


def sample_pattern(name: str, count: int) -> np.ndarray:
    """(count, 2) float32 unit-disk pattern `name` ('vogel' or 'poisson')."""
    return PATTERNS[name](count).astype(np.float32)


class LitRenderer:
    """One `render` call's renderer with the light it shadows: the soft techniques' pass
    hooks read `renderer.light`; everything else is the `ShadowRenderer`'s own."""

    __slots__ = ("_renderer", "light")

    def __init__(self, renderer, light: Light):
        self._renderer = renderer
        self.light = light

    def __getattr__(self, name):
        return getattr(self._renderer, name)


class SoftMapTechnique(ShadowMapTechnique):
    """Base of the soft techniques: the shared shadow pass, then `atlas.extra['frame']`
    (the `LightFrame`) and `atlas.extra['maps']`; the resolve variant gets SOFT_RESOLVE
    (soft.glsl's resolve helpers) and the frame's uniforms."""

    def render(self, renderer, view, light, config, gbuffer=None, **kw):
        return super().render(LitRenderer(renderer, light), view, light, config, gbuffer, **kw)

    def defines(self, config) -> dict:
        return {"SOFT_RESOLVE": None}

    def shadow_pass(self, renderer, own, maps, tiles, size, config, timings):
        atlas = super().shadow_pass(renderer, own, maps, tiles, size, config, timings)
        atlas.extra["frame"] = light_frame(renderer.light, maps, renderer.rs.scene.bounds(), config)
        atlas.extra["maps"] = maps
        return atlas

    def resolve_inputs(self, program, atlas, config, first_unit: int) -> int:
        frame: LightFrame = atlas.extra["frame"]
        set_uniform(program, "u_depth_range", frame.depth_range)
        set_uniform(program, "u_light_size", float(frame.size))
        set_uniform(program, "u_search_near", float(frame.nearest))
        return first_unit


def inverse_texture_matrices(maps) -> bytes:
    """u_Tinv: the inverse of every map's texture matrix (float64 inverse, float32 bytes)."""
    return b"".join(gl_matrix(np.linalg.inv(s.texture_matrix)) for s in maps.spaces)


def set_pattern(program, name: str, pattern: np.ndarray) -> None:
    """Upload a (N, 2) pattern to the vec2 uniform array `name`."""
    set_array(program, name, np.ascontiguousarray(pattern, np.float32))
