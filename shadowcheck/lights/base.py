"""The light-kind interface: everything the stages ask of a light, answered in one place
(numpy only).

A `LightKind` is a stateless strategy object; the `Light` data (position, direction,
cutoff, ...) is passed to each call. The truth (`truth/trace.py`) asks for the
directions towards the light, which receivers are outside it and its shadow rays;
the metrics (`metrics/shadow.py`) for the directions; the raster
(`raster/shadowmap.py`) for its resolve shader variant (`define`), the light frame
the resolve pass receives and the numpy twin of the shader's `light_dir_at`; the
shadow-map stage (`shadowmaps/methods.py`) for its default maps and the map methods
that apply to it. Positions are (..., 3) float64 in the scene frame.

Every expression here is the one the stages used before they asked a light kind
(the truth stays bit for bit what it was: tests/truth/ and
tests/shadowmaps/test_registries.py).
"""

from __future__ import annotations

import numpy as np

from shadowcheck.model.scene import Light, View
from shadowcheck.shadowmaps.methods import MapSet, map_method, methods_for


def norm3(x: np.ndarray) -> np.ndarray:
    """np.linalg.norm(x, axis=-1) of (..., 3) arrays, bit for bit (numpy sums the squares
    in order, tests/truth/test_truth_fastpaths.py checks it), ~4x faster."""
    return np.sqrt((x[..., 0] * x[..., 0] + x[..., 1] * x[..., 1]) + x[..., 2] * x[..., 2])


class LightKind:
    """A light kind. Subclasses set `name`, `define` and `default_method` and override
    what differs from a light at a position (`point.PointLight`)."""

    #: the `Light.kind` value (and the emitter plugin the loader accepts)
    name: str = ""
    #: the #define that selects this kind's variant of raster/shaders/resolve_fs.glsl
    define: str = ""
    #: the map method whose maps the light gets by default (`shadowmaps.methods`)
    default_method: str = "uniform"

    def to_light(self, light: Light, positions: np.ndarray, *, floor: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """Unit directions from each position towards the light, (..., 3) float64, and the
        distances to it, (...,) (inf for a light at infinity). floor: lower limit of the
        distance the directions are divided by (0: none, so a position on the light gets
        nan; the metrics use 1e-300 and get a zero vector)."""
        raise NotImplementedError

    def outside(self, light: Light, to_light: np.ndarray) -> np.ndarray:
        """(N,) bool: receivers (given by their `to_light` directions) the light does not
        reach at all (a spot's cone). Default: none."""
        return np.zeros(len(to_light), bool)

    def shadow_rays(
        self, light: Light, origins: np.ndarray, to_light: np.ndarray, traced: np.ndarray, *, reach: float, end_rel: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """The truth's shadow rays: unit directions (M, 3) and lengths maxt (M,) from
        `origins` (M, 3), the traced receivers (`to_light[traced]`) moved off their
        surfaces. reach: a length that crosses the whole scene (for a light at
        infinity); end_rel: rays to a light at a position end this fraction of their
        length short of it."""
        raise NotImplementedError

    def resolve_frame(self, light: Light, maps: MapSet) -> tuple[np.ndarray, np.ndarray, float]:
        """What the resolve pass receives about the light: its position (3,) (0 for a
        light at infinity), the direction it travels along its axis (3,: its first map's
        direction, i.e. the spot axis or the directional light's normalised direction; a
        point light's variant does not read it) and the cosine of its cone's half-angle
        (1 when it has none)."""
        position = np.zeros(3) if light.position is None else np.asarray(light.position, np.float64)
        return position, maps.spaces[0].direction, float(np.cos(np.radians(light.cutoff_deg)))

    def resolve_uniforms(self, light: Light, maps: MapSet) -> dict:
        """The kind's own uniforms of its resolve variant, by name: floats, tuples, or
        float64 matrices (sent column-major as GLSL expects). Default: none."""
        return {}

    def travel_directions(self, light: Light, maps: MapSet, points: np.ndarray) -> np.ndarray:
        """Unit directions the light travels at (N, 3) points, as the resolve shader's
        `light_dir_at` computes them from `resolve_frame` (float64 twin)."""
        return -self.to_light(light, points)[0]

    def default_maps(self, light: Light, view: View, bounds: tuple[np.ndarray, np.ndarray], config) -> MapSet:
        """The shadow maps the light needs by default: the maps of `default_method`."""
        return map_method(self.default_method).maps(light, view, bounds, config)

    @property
    def map_methods(self) -> tuple[str, ...]:
        """Names of the map methods that apply to this kind (`shadowmaps.methods`)."""
        return methods_for(self.name)

    def __repr__(self) -> str:
        return f"<light kind {self.name}>"
