"""Pure-data results of the two renderers (numpy only).

The truth side (`shadowcheck.truth`) and the raster side (`shadowcheck.raster`)
both fill a `GBuffer` for the same view; the metrics compare them pixel by pixel.
All images are (H, W[, C]) with row 0 at the top.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

# Per-pixel light states (design invariant 3); the values are part of the .npz interface.
# Hard lights use 0-4. Area lights (`SoftLightTruth.state`) use 0 background (or the
# emitter itself is the visible surface), 1 facing away (no part of the emitter in front
# of the receiver's tangent plane, or the receiver behind the one-sided emitter), 3 lit
# (every sample visible), 4 = UMBRA (no sample visible: code 4 means "umbra" for an
# area light) and 5 PENUMBRA (some visible); never 2 (an area light has no cone).
BACKGROUND, FACING_AWAY, OUTSIDE, LIT, SHADOWED, PENUMBRA = 0, 1, 2, 3, 4, 5
UMBRA = SHADOWED
STATE_NAMES = {BACKGROUND: "background", FACING_AWAY: "facing away", OUTSIDE: "outside", LIT: "lit", SHADOWED: "shadowed",
               PENUMBRA: "penumbra"}


@dataclass(frozen=True, eq=False)
class GBuffer:
    """depth: (H, W) float32 distance from the eye (`camera.eye_depth`), inf on background.
    position: (H, W, 3) float32 scene-frame hit point (nan on background).
    normal: (H, W, 3) float32 unit geometric normal turned towards the viewer (0 on background).
    shape_id: (H, W) int32 index into `Scene.meshes`, -1 on background."""

    depth: np.ndarray
    position: np.ndarray
    normal: np.ndarray
    shape_id: np.ndarray

    @property
    def shape(self) -> tuple[int, int]:
        return self.shape_id.shape

    @property
    def covered(self) -> np.ndarray:
        return self.shape_id >= 0


@dataclass(frozen=True, eq=False)
class LightTruth:
    """state: (H, W) uint8 light state. occluder_distance: (H, W) float32 distance
    from the receiver to the first occluder along the shadow ray, inf where none."""

    state: np.ndarray
    occluder_distance: np.ndarray


@dataclass(frozen=True, eq=False)
class AOTruth:
    """ao: (H, W) float32 in [0, 1] (1 = unoccluded), nan on background.
    stderr: (H, W) float32 standard error of the estimate."""

    ao: np.ndarray
    stderr: np.ndarray
    radius: float
    samples: int
    seed: int


def rms_stderr(truth: AOTruth) -> float:
    """Root mean square of the finite standard errors of an AO truth (nan when there are
    none): what the adaptive sample count aims at (truth/ao_target.py) and records report."""
    se = np.asarray(truth.stderr, np.float64)
    se = se[np.isfinite(se)]
    return float(np.sqrt(np.mean(se * se))) if se.size else float("nan")


@dataclass(frozen=True, eq=False)
class SoftLightTruth:
    """The soft-shadow truth of one area light (`shadowcheck.truth.area`), a stratified
    Monte-Carlo estimate from points on the emitter, deterministic per seed.

    state: (H, W) uint8: BACKGROUND (also where the emitter itself is the visible
    surface), FACING_AWAY (no sample of the emitter emits towards the point and lies
    in front of its tangent plane), LIT (every such sample visible), UMBRA (= SHADOWED,
    code 4: none visible), PENUMBRA (some visible).
    visibility: (H, W) float32 in [0, 1], the fraction of the emitter's potentially
    visible emitting area (the part that emits towards the point and lies in front of
    its tangent plane) that is unoccluded. irradiance_ratio: (H, W) float32 in [0, 1],
    shadowed / unshadowed irradiance from the emitter (cos at both ends and 1/r^2; the
    factor that multiplies unshadowed lighting). *_stderr: (H, W) float32 their
    standard errors (from independent replicates). All four are nan where the pixel is
    not evaluated (background, the emitter's own pixels, facing away).
    samples: points drawn on the emitter per evaluated pixel: an int (fixed count) or,
    in the adaptive mode (`target_stderr`), an (H, W) int32 image (0 where not
    evaluated). seed: the sequence seed. target_stderr: the adaptive mode's target
    (None: fixed count).
    """

    state: np.ndarray
    visibility: np.ndarray
    visibility_stderr: np.ndarray
    irradiance_ratio: np.ndarray
    irradiance_ratio_stderr: np.ndarray
    samples: int | np.ndarray
    seed: int
    target_stderr: float | None = None

    @property
    def evaluated(self) -> np.ndarray:
        """(H, W) bool: lit, umbra or penumbra (the pixels with an estimate)."""
        return (self.state == LIT) | (self.state == UMBRA) | (self.state == PENUMBRA)


@dataclass(frozen=True, eq=False)
class Truth:
    gbuffer: GBuffer
    lights: dict[int, LightTruth]
    ao: AOTruth | None = None
    seconds: float = 0.0


@dataclass(frozen=True, eq=False)
class ShadowRaster:
    """What the shadow-mapping renderer decided for one light.

    visibility: (H, W) float32 in [0, 1], 1 = lit (fractional with PCF); nan where
    the raster did not evaluate (background, facing away, outside the light).
    state: (H, W) uint8, the raster's own light states (LIT / SHADOWED where it
    evaluated visibility, with the threshold 0.5).
    receiver_depth / occluder_depth: (H, W) float32 the pixel's own depth in the
    shadow map's depth units and the stored depth it was compared with (nearest
    texel), both before bias. occluder_shape: (H, W) int32 shape id stored in that
    texel (-1: empty). texel: (H, W, 2) float32 shadow-map texel coordinates of the
    pixel (in texels of its map), map_index: (H, W) int16 which map (cascade or cube
    face) served the pixel, -1 where none.
    bias: (H, W) float32 the depth bias that was applied, in shadow-map depth units
    (all bias kinds together, normal offset converted to depth).
    depth_per_world: (H, W) float32 shadow-map depth units per scene unit of distance
    along the light ray at the pixel (local slope of the stored depth).
    bias_world: (H, W) float32 the applied bias (constant, slope and normal offset
    together) expressed as a distance in scene units along the light ray.
    texel_world: (H, W) float32 the width of one shadow-map texel at the pixel,
    in scene units, measured perpendicular to the light ray.
    timings: seconds per pass; timer says how they were measured.
    cost: what a technique counts of its own work beyond timings (shadow volumes:
    silhouette edges, extruded triangles, fill), by name; the record's "cost" (empty:
    no such key).
    frame_times: timings over several frames (`pipeline.frames.FrameTimes`: median,
    min, max per pass and of the frame total; then `timings` are the per-pass
    medians); None: one frame, `timings` as measured.
    """

    gbuffer: GBuffer
    visibility: np.ndarray
    state: np.ndarray
    receiver_depth: np.ndarray
    occluder_depth: np.ndarray
    occluder_shape: np.ndarray
    texel: np.ndarray
    map_index: np.ndarray
    bias: np.ndarray
    depth_per_world: np.ndarray
    bias_world: np.ndarray
    texel_world: np.ndarray
    timings: dict[str, float] = field(default_factory=dict)
    timer: str = "wall clock after glFinish"
    device: str = ""
    cost: dict = field(default_factory=dict)
    frame_times: object = None
