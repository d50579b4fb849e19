"""What a resolve technique is: `Technique` (any way of shadowing a view that returns a
`ShadowRaster`) and `ShadowMapTechnique` (a shadow map looked up by the shared
resolve shader), whose passes are hooks a new technique overrides one at a time.

`ShadowMapTechnique.render` runs, in this order (the code of each pass is in
`raster/shadowmap.py`):

1. `renderer.maps(...)`: the light's maps (`shadowmaps.methods`), then the receivers
   (the given G-buffer, or the scene's own: timings['gbuffer']);
2. `shadow_pass`: the depth atlas (timings['shadow']); override for another map
   format (moments: a colour attachment written by a technique's own shader);
3. `filter_pass`: nothing by default; override to prefilter the maps (a blur for
   VSM / EVSM / moment maps, a mip chain): return the `DepthAtlas` with your textures
   in `extra`, timings under your pass's name;
4. `resolve_pass`: resolve_fs.glsl with `resolve_defines` (the light kind's #define,
   MAP_COUNT, CASCADES, and this technique's `defines(config)`), its compare sampler
   filtered as `sampler_filter` says; `resolve_inputs` binds a technique's own
   uniforms and textures (timings['resolve']);
5. `report`: the float64 `ShadowRaster` (`shadowmap.shadow_report`).

A technique that is not a shadow map (shadow volumes) subclasses `Technique` and
implements `render` with its own passes (it may reuse `renderer.receivers`).
Technique objects are stateless (one instance serves every scene and context); GL
objects live in the scopes of `render`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from shadowcheck.model.buffers import LIT, SHADOWED, GBuffer, ShadowRaster
from shadowcheck.model.scene import Light, View
from shadowcheck.raster import shadowmap as sm
from shadowcheck.shadowmaps.methods import MapSet


class Technique:
    """One `--filter` value. name: its value; options: the config attributes it reads
    beyond the shared shadow-map options; own_options: the `model.options.Option`s it
    declares itself (they join the shadow-map schema in `shadowcheck.catalogue`, so the
    CLI flags, TOML keys, validation and reproducing commands follow)."""

    name: str = ""
    options: tuple[str, ...] = ()
    own_options: tuple = ()
    #: "filter": a --filter value; "method": drawn for the map method that names it
    #: (`shadowmaps.methods.MapMethod.technique`: shadow volumes), not a --filter choice
    selected_by: str = "filter"

    def defines(self, config) -> dict:
        """This technique's #defines in the shared resolve shader (None: a bare #define)."""
        return {}

    def render(self, renderer, view: View, light: Light, config, gbuffer: GBuffer | None = None) -> ShadowRaster:
        """Shadow the light for the view; every `ShadowRaster` field filled (nan / -1
        where a field means nothing for the technique). renderer: the scene's
        `shadows.ShadowRenderer`."""
        raise NotImplementedError

    def __repr__(self) -> str:
        return f"<technique {self.name}>"


@dataclass(eq=False)
class Lookup:
    """Extra receivers resolved against a render's maps: `gbuffer` in; visibility ((H, W)
    float32, nan where no state was decided), state ((H, W) uint8) and the resolve's
    seconds out."""

    gbuffer: GBuffer
    visibility: np.ndarray | None = None
    state: np.ndarray | None = None
    seconds: float = 0.0

    def fill(self, main: np.ndarray, ids: np.ndarray, seconds: float) -> None:
        self.state = ids[..., 0].astype(np.uint8)
        ev = (self.state == LIT) | (self.state == SHADOWED)
        self.visibility = np.where(ev, main[..., 0], np.nan).astype(np.float32)
        self.seconds = float(seconds)


class ShadowMapTechnique(Technique):
    """A shadow-map lookup: the shared shadow and resolve passes, hooks in between."""

    #: filtering of the resolve pass's compare sampler (u_shadow): 'nearest' or 'linear'
    sampler_filter: str = "nearest"

    def render(self, renderer, view: View, light: Light, config, gbuffer: GBuffer | None = None, *,
               lookups: list | None = None) -> ShadowRaster:
        """lookups: `Lookup`s whose receivers are resolved against the same maps after the
        main resolve (one shadow pass serves them all; a camera path's fixed points)."""
        gl = renderer.gl
        maps = renderer.maps(view, light, config)
        timings: dict[str, float] = {}
        gbuffer = renderer.receivers(view, gbuffer, timings)
        tiles, size = sm.checked_atlas_layout(gl, len(maps.spaces), config.resolution)
        r_unit = sm.polygon_offset_unit(gl)
        with gl.scope() as own:
            atlas = self.shadow_pass(renderer, own, maps, tiles, size, config, timings)
            atlas = self.filter_pass(renderer, own, maps, atlas, config, timings)
            main, ids = self.resolve_pass(renderer, own, view, light, config, maps, atlas, gbuffer, timings)
            for lookup in lookups or ():
                seconds: dict = {}
                lmain, lids = self.resolve_pass(renderer, own, view, light, config, maps, atlas, lookup.gbuffer, seconds)
                lookup.fill(lmain, lids, seconds.get("resolve", 0.0))
        return self.report(renderer, view, light, config, maps, gbuffer, main, ids, r_unit, timings)

    # --- hooks ---------------------------------------------------------------------------

    def shadow_pass(self, renderer, own, maps: MapSet, tiles, size, config, timings: dict) -> sm.DepthAtlas:
        return sm.render_depth_atlas(renderer.rs, own, maps, tiles, size, config, timings)

    def filter_pass(self, renderer, own, maps: MapSet, atlas: sm.DepthAtlas, config, timings: dict) -> sm.DepthAtlas:
        return atlas

    def resolve_defines(self, light: Light, maps: MapSet, config) -> dict:
        return {**sm.resolve_defines(light, maps), **self.defines(config)}

    def resolve_inputs(self, program, atlas: sm.DepthAtlas, config, first_unit: int) -> int:
        """Set this technique's own resolve uniforms and bind its textures from unit
        `first_unit` on; return the next free unit."""
        return first_unit

    def resolve_pass(self, renderer, own, view, light, config, maps, atlas, gbuffer, timings):
        return sm.render_resolve(
            renderer.rs, own, view, light, config, maps, atlas, gbuffer, self.resolve_defines(light, maps, config),
            self.sampler_filter, timings, bind=lambda program, unit: self.resolve_inputs(program, atlas, config, unit),
        )

    def report(self, renderer, view, light, config, maps, gbuffer, main, ids, r_unit, timings) -> ShadowRaster:
        return sm.shadow_report(renderer.gl, view, light, config, maps, gbuffer, main, ids, r_unit, timings)
