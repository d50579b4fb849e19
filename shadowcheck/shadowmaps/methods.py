"""Shadow-map methods as registered objects: which maps a (light, view, config) gets
(numpy only).

A method is one `MapMethod` in `METHODS`: its name (the value of `--method`), the
light kinds it applies to (one builder per kind), the option names it reads, and
`maps(light, view, bounds, config) -> MapSet`. `config` is anything with those
options as attributes (a `ShadowConfig`).

| method        | light kinds        | options read                                 | maps                                   |
| ------------- | ------------------ | -------------------------------------------- | -------------------------------------- |
| `uniform`     | spot, directional, projector | snap_texels, resolution, cascade_fit, light_rotation | `spot.spot_light_space` / `ortho.directional_light_space` / `projector.projector_light_space` |
| `lispsm`      | spot, directional  | lispsm_n                                     | `lispsm.lispsm_light_space`            |
| `pssm`        | directional        | cascades, split_lambda, snap_texels, resolution, cascade_fit, light_rotation, blend_width, blend_mode | `cascades.cascade_light_spaces`     |
| `lispsm-pssm` | directional        | cascades, split_lambda, lispsm_n, blend_width, blend_mode | `lispsm.lispsm_cascade_light_spaces`   |
| `sdsm`        | directional        | as pssm, and sdsm_tight_xy                   | `sdsm.sdsm_light_spaces` (the receivers' depth range) |
| `lispsm-sdsm` | directional        | as lispsm-pssm                               | `sdsm.sdsm_light_spaces(warp=True)`    |
| `cube`        | point              | -                                            | `cube.cube_light_spaces`               |
| `shadow-volume` | point, spot, directional, projector | -                         | none: drawn by the technique `shadow-volume` (`raster/techniques/volumes.py`) |

`cube` is a *sole* method: the only one of its light kind, used whatever method a
config names (design.md: a point light always uses a cube). `applies(method, kind)`
and `methods_for(kind)` answer which methods apply to a light kind; `map_set` is the
one entry point the renderer uses. A light kind's own default maps are the maps of
its `default_method` (`shadowcheck.lights`).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

from shadowcheck.errors import InputError
from shadowcheck.model.scene import Light, View
from shadowcheck.model.options import Option
from shadowcheck.shadowmaps.cascades import (BLEND_MODES, blend_weight, cascade_light_spaces, cascade_of,
                                             dither_threshold)
from shadowcheck.shadowmaps.cube import cube_face_of, cube_light_spaces
from shadowcheck.shadowmaps.lispsm import LISPSM_BY_KIND, lispsm_cascade_light_spaces, lispsm_light_space
from shadowcheck.shadowmaps.sdsm import sdsm_light_spaces
from shadowcheck.shadowmaps.ortho import CASCADE_FITS, LIGHT_ROTATIONS, directional_light_space
from shadowcheck.shadowmaps.projector import projector_light_space
from shadowcheck.shadowmaps.spot import spot_light_space

Bounds = tuple[np.ndarray, np.ndarray]


@dataclass(frozen=True, eq=False)
class MapSet:
    """The maps of one (light, view, method) and how a receiver picks its map.

    select: 'single' (map 0), 'cube' (the major axis of receiver - light: GL face order),
    or 'cascade' (the receiver's view-axis depth dot(p - eye, forward) against
    `splits`: map i serves depths in [splits[i], splits[i + 1]), clamped to the first
    and last map). splits: (count + 1,) for 'cascade', else None."""

    spaces: list
    select: str = "single"
    splits: np.ndarray | None = None
    #: cascade blend bands (`cascades.blend_bands`): fraction of each cascade's depth range
    #: before its far split where the next one blends in (0: none), and how ('dither', 'linear').
    blend: float = 0.0
    blend_mode: str = "dither"

    def __len__(self) -> int:
        return len(self.spaces)

    @property
    def blends(self) -> bool:
        return self.select == "cascade" and self.blend > 0 and len(self.spaces) > 1

    def index_of(self, points: np.ndarray, view: View, *, gl_pixels: tuple | None = None,
                 threshold: float | None = None) -> np.ndarray:
        """Index of the map that serves each of (N, 3) float64 scene-frame points,
        (N,) int64 (twin of the GLSL `map_of` in resolve_fs.glsl). A cube's faces share
        their origin, the light's position. In a cascade blend band the next cascade
        serves a point when its weight exceeds `threshold` (the linear mode's two
        passes: 2.0 never, 0.0 always), else the dither threshold of its GL pixel
        (gl_pixels = (x, y) arrays)."""
        if self.select == "cube":
            return cube_face_of(points - self.spaces[0].origin)
        if self.select == "cascade":
            depths = (points - view.eye) @ view.forward
            if not self.blends:
                return cascade_of(self.splits, depths)
            k, t = blend_weight(self.splits, self.blend, depths)
            th = threshold if threshold is not None else dither_threshold(*gl_pixels)
            return k + (t > th)
        return np.zeros(len(points), np.int64)


#: builder(light, view, bounds, config) -> MapSet for one light kind
Builder = Callable[[Light, View, Bounds, object], MapSet]


@dataclass(frozen=True, eq=False)
class MapMethod:
    """One shadow-map method.

    name: the `--method` value. builders: light kind name -> its builder (the light
    kinds the method applies to, in this order). options: the config attributes the
    builders read. needs: what the method needs, for the InputError of a light it does
    not apply to. sole: the only method of its light kinds, used whatever method a
    config names. technique: the technique that draws the method itself instead of
    looking maps up (`raster.techniques.technique_for`); such a method has no maps
    (shadow-volume), is taken whenever a config names it, and is not among a light
    kind's map methods (`methods_for`)."""

    name: str
    builders: Mapping[str, Builder]
    options: tuple[str, ...] = ()
    needs: str = ""
    sole: bool = False
    #: `model.options.Option`s this method declares itself (joined into the schema by
    #: `shadowcheck.catalogue`); the shared ones (cascades, lispsm_n, ...) are the core's.
    own_options: tuple = ()
    technique: str | None = None
    #: the builders also take the receivers' (H, W, 3) positions (SDSM: the G-buffer's depth range)
    receivers: bool = False

    @property
    def light_kinds(self) -> tuple[str, ...]:
        return tuple(self.builders)

    def applies_to(self, kind: str) -> bool:
        return kind in self.builders

    def maps(self, light: Light, view: View, bounds: Bounds, config, receivers=None) -> MapSet:
        build = self.builders.get(light.kind)
        if build is None:
            raise InputError(f"--method {self.name}: {self.needs} (light {light.index} is a {light.kind} light)")
        if self.receivers:
            if receivers is None:
                raise InputError(f"--method {self.name}: fits its maps to a view's receivers (its G-buffer), "
                                 "which this command does not have")
            return build(light, view, bounds, config, receivers)
        return build(light, view, bounds, config)


def _snap_resolution(config) -> int | None:
    """Texels to align an orthographic fit to (`ortho.snap_to_texels`), or None."""
    return config.resolution if config.snap_texels else None


def _uniform_spot(light, view, bounds, config) -> MapSet:
    return MapSet([spot_light_space(light, bounds)])


def _uniform_projector(light, view, bounds, config) -> MapSet:
    return MapSet([projector_light_space(light, bounds)])


def _uniform_directional(light, view, bounds, config) -> MapSet:
    return MapSet([directional_light_space(light, view, bounds, snap_resolution=_snap_resolution(config),
                                           fit=config.cascade_fit, rotation=config.light_rotation)])


def _lispsm(light, view, bounds, config) -> MapSet:
    return MapSet([lispsm_light_space(light, view, bounds, n=config.lispsm_n)])


def _pssm(light, view, bounds, config) -> MapSet:
    spaces, splits = cascade_light_spaces(
        light, view, bounds, config.cascades, config.split_lambda, snap_resolution=_snap_resolution(config),
        fit=config.cascade_fit, rotation=config.light_rotation, blend=config.blend_width,
    )
    return MapSet(spaces, "cascade", splits, config.blend_width, config.blend_mode)


def _lispsm_pssm(light, view, bounds, config) -> MapSet:
    spaces, splits = lispsm_cascade_light_spaces(light, view, bounds, config.cascades, config.split_lambda,
                                                 n=config.lispsm_n, blend=config.blend_width)
    return MapSet(spaces, "cascade", splits, config.blend_width, config.blend_mode)


#: How directional maps and cascades are fitted and blended (issue 19: cascades as engines
#: ship them). Declared here, once, as the pssm method's own options; every method that fits
#: an orthographic map or cascades reads them (uniform on a directional light, pssm,
#: lispsm-pssm, sdsm).
CASCADE_OPTIONS = (
    Option("cascade_fit", str, "tight", "Fit of a directional map or cascade: tight (the view slice clipped to the "
           "scene) or sphere (the slice's bounding sphere, Valient 2008: a size that does not change as the camera "
           "turns; with --snap-texels the texel grid stays put).", choices=CASCADE_FITS),
    Option("light_rotation", str, "fixed", "Roll of a directional light's map about the light direction: fixed "
           "(independent of the camera) or view (map +y along the view direction: tighter, turns with the camera).",
           choices=LIGHT_ROTATIONS),
    Option("blend_width", float, 0.0, "Cascade blend band: fraction of each cascade's depth range before its far "
           "split where the next cascade blends in (0: hard seams).", unit="fraction of a cascade's depth range",
           low=0.0, high=0.5),
    Option("blend_mode", str, "dither", "How a blend band mixes two cascades: dither (4x4 ordered dither picks one "
           "per pixel) or linear (both looked up, weighted by depth).", choices=BLEND_MODES),
)


def _cube(light, view, bounds, config) -> MapSet:
    return MapSet(cube_light_spaces(light, bounds), "cube")


#: Every map method by name, in the order `methods_for` lists them.
METHODS: dict[str, MapMethod] = {}


def register(method: MapMethod) -> MapMethod:
    METHODS[method.name] = method
    return method


register(MapMethod("uniform", {"spot": _uniform_spot, "directional": _uniform_directional, "projector": _uniform_projector},
                   ("snap_texels", "resolution", "cascade_fit", "light_rotation"),
                   needs="one uniform map needs a spot, directional or projector light"))
register(MapMethod("lispsm", {kind: _lispsm for kind in LISPSM_BY_KIND}, ("lispsm_n",),
                   needs="LiSPSM needs a directional or spot light"))
register(MapMethod("pssm", {"directional": _pssm}, ("cascades", "split_lambda", "snap_texels", "resolution",
                                                      "cascade_fit", "light_rotation", "blend_width", "blend_mode"),
                   needs="cascades need a directional light", own_options=CASCADE_OPTIONS))
register(MapMethod("lispsm-pssm", {"directional": _lispsm_pssm}, ("cascades", "split_lambda", "lispsm_n",
                                                                  "blend_width", "blend_mode"),
                   needs="cascades need a directional light"))
register(MapMethod("cube", {"point": _cube}, needs="a cube map is for point lights", sole=True))


def _sdsm(light, view, bounds, config, receivers) -> MapSet:
    spaces, splits = sdsm_light_spaces(light, view, bounds, config, receivers, snap_resolution=_snap_resolution(config))
    return MapSet(spaces, "cascade", splits, config.blend_width, config.blend_mode)


def _lispsm_sdsm(light, view, bounds, config, receivers) -> MapSet:
    spaces, splits = sdsm_light_spaces(light, view, bounds, config, receivers, warp=True)
    return MapSet(spaces, "cascade", splits, config.blend_width, config.blend_mode)


#: SDSM (Lauritzen et al. 2011, shadowmaps/sdsm.py): cascades over the G-buffer's depth range.
SDSM_OPTIONS = (
    Option("sdsm_tight_xy", bool, False, "SDSM: fit each cascade to the light-space x/y bounds of the receivers in "
           "its slice (else to the slice's view frustum)."),
)
register(MapMethod("sdsm", {"directional": _sdsm}, ("cascades", "split_lambda", "snap_texels", "resolution",
                                                    "cascade_fit", "light_rotation", "blend_width", "blend_mode",
                                                    "sdsm_tight_xy"),
                   needs="cascades need a directional light", own_options=SDSM_OPTIONS, receivers=True))
register(MapMethod("lispsm-sdsm", {"directional": _lispsm_sdsm}, ("cascades", "split_lambda", "lispsm_n",
                                                                  "blend_width", "blend_mode"),
                   needs="cascades need a directional light", receivers=True))


def _no_maps(light, view, bounds, config) -> MapSet:
    return MapSet([])


#: Shadow volumes (raster/techniques/volumes.py): no maps; the technique of the same name draws them.
register(MapMethod("shadow-volume", {kind: _no_maps for kind in ("point", "spot", "directional", "projector")},
                   needs="shadow volumes need a point, spot, directional or projector light", technique="shadow-volume"))


def map_method(name: str) -> MapMethod:
    """The registered method `name`; InputError when there is none."""
    method = METHODS.get(name)
    if method is None:
        raise InputError(f"--method {name}: unknown method")
    return method


def applies(method: str, kind: str) -> bool:
    """Does the map method named `method` apply to lights of kind `kind`?"""
    m = METHODS.get(method)
    return m is not None and m.applies_to(kind)


def methods_for(kind: str) -> tuple[str, ...]:
    """Names of the map methods that apply to lights of kind `kind` (registry order): the
    methods that draw maps (not shadow-volume, whose technique draws it; `applies` says
    where that one applies)."""
    return tuple(name for name, m in METHODS.items() if m.applies_to(kind) and m.technique is None)


def needs_receivers(config) -> bool:
    """Whether `config.method` fits its maps to the receivers (map_set then needs receivers=)."""
    m = METHODS.get(config.method)
    return m is not None and m.receivers


def map_set(light: Light, view: View, bounds: Bounds, config, receivers=None) -> MapSet:
    """The maps of `config.method` for the light (`METHODS`); a light kind with a sole
    method (a point light: its cube) gets that one whatever the method. InputError for
    a light kind no method applies to, an unknown method, or a method that does not
    apply to the light (a spot light has no cascades: its map already ends at the
    scene bounds). receivers: the view's own receivers' (H, W, 3) positions, for the
    methods that fit to them (`needs_receivers`: sdsm, lispsm-sdsm)."""
    named = METHODS.get(config.method)
    if named is not None and named.technique is not None and named.applies_to(light.kind):
        return named.maps(light, view, bounds, config)  # drawn by its own technique: no maps, before any sole method
    usable = [m for m in METHODS.values() if m.applies_to(light.kind)]
    if not usable:
        raise InputError(f"light {light.index} ({light.name}): unsupported light kind {light.kind!r}")
    for m in usable:
        if m.sole:
            return m.maps(light, view, bounds, config)
    return map_method(config.method).maps(light, view, bounds, config, receivers)
