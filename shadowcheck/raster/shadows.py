"""The shadows of one `RasterScene`: `ShadowRenderer.shadow(view, light, config)` runs
the technique `config.filter` names (`techniques.TECHNIQUES`) on the light's maps, or the
one its map method draws itself (`techniques.technique_for`: `--method shadow-volume`)
(`maps`: `shadowmaps.methods.map_set`)."""

from __future__ import annotations

from shadowcheck.errors import InputError
from shadowcheck.model.buffers import GBuffer, ShadowRaster
from shadowcheck.model.scene import Light, View
from shadowcheck.raster.techniques import technique_for
from shadowcheck.raster.techniques.base import ShadowMapTechnique
from shadowcheck.shadowmaps.methods import MapSet, map_set, needs_receivers


class ShadowRenderer:
    """Shadow passes for one `RasterScene` (owns nothing long-lived: every texture
    of a call is released when the call returns)."""

    def __init__(self, raster_scene):
        self.rs = raster_scene
        self.gl = raster_scene.gl
        self._reduced = None  # (view, G-buffer, its pass seconds): the one SDSM's maps were fitted to

    def maps(self, view: View, light: Light, config) -> MapSet:
        """The maps of (view, light, config) and how receivers pick theirs. A method that
        fits to the receivers (SDSM) gets this scene's own G-buffer of the view (the depth
        pre-pass an engine reduces), whatever receivers the technique then shades."""
        receivers = None
        if needs_receivers(config):
            gb = self.rs.gbuffer(view)
            self._reduced = (view, gb, self.rs.timings["gbuffer"])  # `receivers` reuses it: one pass, not two
            receivers = gb.position
        return map_set(light, view, self.rs.scene.bounds(), config, receivers)

    def receivers(self, view: View, gbuffer: GBuffer | None, timings: dict) -> GBuffer:
        """The receivers of a pass: `gbuffer`, which must be (view.height, view.width),
        or by default the scene's own raster G-buffer (its pass time then goes into
        timings['gbuffer'])."""
        reduced, self._reduced = self._reduced, None
        if gbuffer is None and reduced is not None and reduced[0] is view:
            gbuffer, timings["gbuffer"] = reduced[1], reduced[2]
        elif gbuffer is None:
            gbuffer = self.rs.gbuffer(view)
            timings["gbuffer"] = self.rs.timings["gbuffer"]
        if gbuffer.shape != (view.height, view.width):
            raise InputError(f"gbuffer is {gbuffer.shape}, view is {(view.height, view.width)}")
        return gbuffer

    def shadow(self, view: View, light: Light, config, gbuffer: GBuffer | None = None,
               lookups: list | None = None) -> ShadowRaster:
        """The technique `config.filter` for (view, light, config); every `ShadowRaster`
        field filled. gbuffer: the receivers, (view.height, view.width); default: the
        scene's own raster G-buffer (its pass time then appears as timings['gbuffer']).
        lookups: `techniques.base.Lookup`s, more receivers of the same maps (a shadow-map
        technique resolves them after its own in one shadow pass; any other renders
        each one apart)."""
        tech = technique_for(config)
        if lookups and not isinstance(tech, ShadowMapTechnique):
            for lookup in lookups:
                other = tech.render(self, view, light, config, lookup.gbuffer)
                lookup.state, lookup.visibility = other.state, other.visibility
                lookup.seconds = float(sum(other.timings.values()))
            return tech.render(self, view, light, config, gbuffer)
        if lookups:
            return tech.render(self, view, light, config, gbuffer, lookups=lookups)
        return tech.render(self, view, light, config, gbuffer)
