"""Every registered technique's shader variant compiles, for every light kind and every
map method that applies to it (resolve_fs.glsl with the #defines the technique, the
light kind and the map set inject), and renders a box scene without GL errors or
leaked objects (GL fixture of tests/conftest.py)."""

from __future__ import annotations

import numpy as np
import pytest

from shadowcheck.lights import LIGHT_KINDS
from shadowcheck.model.buffers import LIT, SHADOWED
from shadowcheck.catalogue import ShadowConfig
from shadowcheck.raster.gbuffer import RasterScene
from shadowcheck.raster.glsl import shader_source
from shadowcheck.raster.techniques import FILTERS, TECHNIQUES
from shadowcheck.shadowmaps.methods import map_set, methods_for
from synthetic_scenes import POINT, PROJECTOR, SPOT, SUN, box_scene, perspective_view

LIGHTS = {"point": POINT, "spot": SPOT, "directional": SUN, "projector": PROJECTOR}


def configs(name):
    """Each option combination of a technique that changes its #defines."""
    yield ShadowConfig(filter=name)
    if name == "pcf":
        yield ShadowConfig(filter=name, pcf_size=5, receiver_plane=True)


@pytest.mark.parametrize("name", list(FILTERS))  # the resolve variants (shadow-volume has its own passes)
def test_every_technique_variant_compiles(gl, name):
    tech = TECHNIQUES[name]
    view = perspective_view(32, 24)
    bounds = box_scene(view).bounds()
    compiled = 0
    # every kind the raster draws itself (an area light is drawn as its hard proxy: no define)
    assert set(LIGHTS) == {k for k, kind in LIGHT_KINDS.items() if kind.define}
    for kind, light in LIGHTS.items():
        for method in methods_for(kind):
            for cfg in configs(name):
                cfg = cfg.replace(method="uniform" if method == "cube" else method, cascades=3,
                                  blend_width=0.2 if method == "pssm" else 0.0)  # pssm: the CASCADE_BLEND variant
                receivers = (view.eye + np.array([1.0, 2.0, 4.0])[:, None] * view.forward)[None]  # for SDSM
                maps = map_set(light, view, bounds, cfg, receivers)
                defines = tech.resolve_defines(light, maps, cfg)
                assert LIGHT_KINDS[kind].define in defines and defines["MAP_COUNT"] == len(maps)
                with gl.scope() as own:
                    own(gl.ctx.program(vertex_shader=shader_source("fullscreen_vs.glsl", defines),
                                       fragment_shader=shader_source("resolve_fs.glsl", defines)))
                compiled += 1
    assert compiled >= 7


@pytest.mark.parametrize("name", list(FILTERS))  # the resolve variants (shadow-volume has its own passes)
def test_every_technique_renders_each_light_kind(gl, name):
    view = perspective_view(48, 36)
    with RasterScene(gl, box_scene(view)) as rs:
        for light in LIGHTS.values():
            sr = rs.shadow(view, light, ShadowConfig(filter=name, resolution=256))
            ev = (sr.state == LIT) | (sr.state == SHADOWED)
            assert ev.any() and np.isfinite(sr.visibility[ev]).all()
            assert set(sr.timings) >= {"gbuffer", "shadow", "resolve"}
