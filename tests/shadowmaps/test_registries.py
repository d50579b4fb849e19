"""The registries answer what the stages ask in one place: which map methods apply to
which light kind (`shadowmaps.methods`), what each light kind answers
(`shadowcheck.lights`), and which techniques exist (`raster.techniques`; their shader
variants compile in tests/raster/test_technique_variants.py). No GL here.

The light kinds' answers are pinned to the float64 expressions the stages used
before they asked a light kind, bit for bit (the truth must not change).
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from shadowcheck.errors import InputError
from shadowcheck.lights import LIGHT_KINDS, light_kind
from shadowcheck.model.camera import mitsuba_look_at
from shadowcheck.catalogue import ShadowConfig
from shadowcheck.model.scene import Light, View
from shadowcheck.raster.techniques import FILTERS, TECHNIQUES, technique, technique_for
from shadowcheck.shadowmaps.cube import cube_light_spaces
from shadowcheck.shadowmaps.methods import METHODS, applies, map_method, map_set, methods_for
from shadowcheck.shadowmaps.ortho import directional_light_space
from shadowcheck.shadowmaps.spot import spot_light_space

BOUNDS = (np.array([-4.0, 0.0, -4.0]), np.array([4.0, 1.5, 4.0]))
VIEW = View("cam", "perspective", mitsuba_look_at([0.0, 6.0, 8.0], [0.0, 0.0, 0.0], [0.0, 1.0, 0.0]), 64, 48, 0.1, 100.0,
            fov_x_deg=50.0)
SPOT_POS = np.array([2.5, 3.0, 1.0])
SPOT = Light(0, "spot", "spot", position=SPOT_POS, direction=-SPOT_POS / np.linalg.norm(SPOT_POS), cutoff_deg=40.0)
SUN = Light(1, "sun", "directional", direction=np.array([-0.6, -1.0, 0.5]) / np.linalg.norm([-0.6, -1.0, 0.5]))
POINT = Light(2, "bulb", "point", position=np.array([1.2, 2.0, 0.8]))
PROJECTOR_POS = np.array([1.5, 4.0, 1.0])
PROJECTOR = Light(3, "slide", "projector", position=PROJECTOR_POS, direction=-PROJECTOR_POS / np.linalg.norm(PROJECTOR_POS),
                  to_world=mitsuba_look_at(PROJECTOR_POS, [0.0, 0.0, 0.0], [0.0, 0.0, -1.0]), frustum_tan=(0.6, 0.3375))
SELECTABLE = ("uniform", "lispsm", "pssm", "lispsm-pssm")
#: which methods apply to which light kind (design.md: a point light always uses a cube)
APPLICABLE = {
    "point": ("cube",),
    "spot": ("uniform", "lispsm"),
    "directional": ("uniform", "lispsm", "pssm", "lispsm-pssm", "sdsm", "lispsm-sdsm"),
    "area": (),  # drawn as its hard proxy (lights/area.py): no maps of its own
    "projector": ("uniform",),
}
LIGHTS = {"point": POINT, "spot": SPOT, "directional": SUN, "projector": PROJECTOR}
#: methods drawn by a technique of their own (no maps; not among a kind's map methods) and their light kinds
OWN_TECHNIQUE = {"shadow-volume": ("point", "spot", "directional", "projector")}


# --- map methods -------------------------------------------------------------------------


def receivers_on_the_view_axis(view, depths=(1.0, 2.0, 4.0)):
    """(1, N, 3) G-buffer positions for the methods that fit to the receivers (SDSM)."""
    return (view.eye + np.asarray(depths, np.float64)[:, None] * view.forward)[None]


def test_methods_that_apply_to_each_light_kind():
    assert set(LIGHT_KINDS) == set(APPLICABLE)
    for kind, names in APPLICABLE.items():
        assert methods_for(kind) == names
        assert LIGHT_KINDS[kind].map_methods == names
        for method in METHODS:
            expected = method in names or kind in OWN_TECHNIQUE.get(method, ())
            assert applies(method, kind) == expected, (method, kind)
            assert map_method(method).applies_to(kind) == expected
    # a method its own technique draws: no maps, whatever the light
    for method, kinds in OWN_TECHNIQUE.items():
        assert METHODS[method].technique == method
        for kind in kinds:
            assert len(map_set(LIGHTS[kind], VIEW, BOUNDS, ShadowConfig(method=method))) == 0
    assert not applies("no-such-method", "spot") and methods_for("area") == ()


def test_every_method_that_applies_builds_its_maps_and_reads_declared_options():
    for kind, light in LIGHTS.items():
        for name in methods_for(kind):
            method = METHODS[name]
            assert set(method.options) <= set(ShadowConfig().as_dict()), name
            cfg = ShadowConfig(method="uniform" if name == "cube" else name, cascades=3)
            ms = method.maps(light, VIEW, BOUNDS, cfg, receivers_on_the_view_axis(VIEW) if method.receivers else None)
            assert len(ms) == {"cube": 6, "pssm": 3, "lispsm-pssm": 3, "sdsm": 3, "lispsm-sdsm": 3}.get(name, 1), (kind, name)
            assert all(np.isfinite(s.texture_matrix).all() for s in ms.spaces)


def test_map_set_keeps_its_rules_and_messages():
    # a point light gets its cube whatever the method (even one nobody registered)
    for method in (*SELECTABLE, "no-such-method"):
        ms = map_set(POINT, VIEW, BOUNDS, SimpleNamespace(method=method))
        assert ms.select == "cube" and len(ms) == 6
    with pytest.raises(InputError, match=r"^--method pssm: cascades need a directional light \(light 0 is a spot light\)$"):
        map_set(SPOT, VIEW, BOUNDS, ShadowConfig(method="pssm"))
    with pytest.raises(InputError, match=r"^--method nope: unknown method$"):
        map_set(SUN, VIEW, BOUNDS, SimpleNamespace(method="nope"))
    area = Light(7, "panel", "area", position=np.zeros(3))
    with pytest.raises(InputError, match=r"^light 7 \(panel\): unsupported light kind 'area'$"):
        map_set(area, VIEW, BOUNDS, ShadowConfig())


def test_default_maps_of_each_light_kind():
    cfg = ShadowConfig()
    spot = LIGHT_KINDS["spot"].default_maps(SPOT, VIEW, BOUNDS, cfg)
    np.testing.assert_array_equal(spot.spaces[0].texture_matrix, spot_light_space(SPOT, BOUNDS).texture_matrix)
    point = LIGHT_KINDS["point"].default_maps(POINT, VIEW, BOUNDS, cfg)
    assert point.select == "cube"
    for a, b in zip(point.spaces, cube_light_spaces(POINT, BOUNDS), strict=True):
        np.testing.assert_array_equal(a.texture_matrix, b.texture_matrix)
    sun = LIGHT_KINDS["directional"].default_maps(SUN, VIEW, BOUNDS, cfg)
    assert len(sun) == 1 and sun.spaces[0].kind == "orthographic"
    np.testing.assert_array_equal(sun.spaces[0].texture_matrix, directional_light_space(SUN, VIEW, BOUNDS).texture_matrix)


# --- light kinds ---------------------------------------------------------------------------


def receivers(count=5000, seed=0):
    rng = np.random.default_rng(seed)
    p = rng.uniform(BOUNDS[0], BOUNDS[1], (count, 3))
    p[0] = SPOT.position  # a receiver on the light: nan direction in the truth
    return p


def test_light_kind_of_each_light_and_its_shader_variant():
    for kind, light in LIGHTS.items():
        assert light_kind(light) is LIGHT_KINDS[kind] is light_kind(kind)
    assert {k: v.define for k, v in LIGHT_KINDS.items()} == {
        "point": "LIGHT_POINT", "spot": "LIGHT_SPOT", "directional": "LIGHT_DIRECTIONAL", "area": "",
        "projector": "LIGHT_PROJECTOR"}
    with pytest.raises(ValueError, match="unknown light kind 'disc'"):
        light_kind("disc")


def test_directions_distances_and_cone_are_the_truths_expressions_bit_for_bit():
    p = receivers()
    with np.errstate(invalid="ignore"):
        for light in (SPOT, POINT):
            v = np.asarray(light.position, np.float64) - p
            dirs, dist = light_kind(light).to_light(light, p)
            np.testing.assert_array_equal(dist, np.linalg.norm(v, axis=-1))
            np.testing.assert_array_equal(dirs, v / np.linalg.norm(v, axis=-1)[:, None])
            floored, _ = light_kind(light).to_light(light, p, floor=1e-300)
            np.testing.assert_array_equal(floored, v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-300))
        dirs, dist = light_kind(SUN).to_light(SUN, p)
        np.testing.assert_array_equal(dirs, np.broadcast_to(-SUN.direction, p.shape))
        assert np.all(np.isinf(dist))
        to_spot, _ = light_kind(SPOT).to_light(SPOT, p)
        outside = ~(-(to_spot @ SPOT.direction) >= np.cos(np.radians(SPOT.cutoff_deg)))
        np.testing.assert_array_equal(light_kind(SPOT).outside(SPOT, to_spot), outside)
    assert outside[0] and 0 < outside.sum() < len(p)  # the receiver on the light, and some of the others
    for light in (POINT, SUN):
        assert not light_kind(light).outside(light, light_kind(light).to_light(light, p)[0]).any()


def test_shadow_rays_end_where_the_truth_ends_them():
    o = receivers()[1:]
    traced = np.ones(len(o), bool)
    for light in (SPOT, POINT):
        d, maxt = light_kind(light).shadow_rays(light, o, None, traced, reach=123.0, end_rel=1e-6)
        v = light.position - o
        length = np.linalg.norm(v, axis=-1)
        np.testing.assert_array_equal(d, v / length[:, None])
        np.testing.assert_array_equal(maxt, length * (1.0 - 1e-6))
    to_sun, _ = light_kind(SUN).to_light(SUN, o)
    d, maxt = light_kind(SUN).shadow_rays(SUN, o, to_sun, traced, reach=123.0, end_rel=1e-6)
    assert d.flags.c_contiguous and np.array_equal(d, np.broadcast_to(-SUN.direction, o.shape))
    assert np.all(maxt == 123.0)


def test_resolve_frame_and_its_numpy_twin():
    p = receivers()[1:]
    for kind, light in LIGHTS.items():
        maps = LIGHT_KINDS[kind].default_maps(light, VIEW, BOUNDS, ShadowConfig())
        pos, axis, cos_cutoff = light_kind(light).resolve_frame(light, maps)
        travel = light_kind(light).travel_directions(light, maps, p)
        if kind == "directional":
            np.testing.assert_array_equal(axis, maps.spaces[0].direction)
            np.testing.assert_array_equal(travel, np.broadcast_to(maps.spaces[0].direction, p.shape))
        else:  # the shader's normalize(p - u_light_pos), in float64
            np.testing.assert_array_equal(pos, light.position)
            v = p - light.position
            np.testing.assert_array_equal(travel, v / np.linalg.norm(v, axis=-1, keepdims=True))
        if kind == "projector":  # the cone that holds its pyramid (the resolve variant tests the pyramid itself)
            assert cos_cutoff == pytest.approx(1.0 / np.linalg.norm([*light.frustum_tan, 1.0]), rel=1e-15)
        else:
            assert cos_cutoff == np.cos(np.radians(light.cutoff_deg))


# --- techniques ----------------------------------------------------------------------------


def test_technique_registry():
    assert tuple(TECHNIQUES) == ("hard", "pcf", "pcf-light", "pcss", "vsm", "evsm", "msm", "shadow-volume")
    # shadow volumes are drawn for their map method, not picked by --filter
    assert FILTERS == tuple(TECHNIQUES)[:-1] and ShadowConfig.schema["filter"].choices == FILTERS
    assert technique_for(ShadowConfig(method="shadow-volume")) is technique("shadow-volume")
    assert technique_for(ShadowConfig(method="uniform", filter="pcf")) is technique("pcf")
    assert technique("hard").sampler_filter == "nearest" and technique("hard").defines(ShadowConfig()) == {}
    pcf = technique("pcf")
    assert pcf.sampler_filter == "linear" and pcf.options == ("pcf_size", "receiver_plane")
    assert pcf.defines(ShadowConfig(filter="pcf", pcf_size=5)) == {"FILTER_PCF": None, "PCF_SIZE": 5}
    assert pcf.defines(ShadowConfig(filter="pcf", receiver_plane=True))["RECEIVER_PLANE"] is None
    for t in TECHNIQUES.values():
        assert set(t.options) <= set(ShadowConfig().as_dict())
    with pytest.raises(InputError, match=r"^--filter csm: unknown filter \(choose from hard, pcf, pcf-light, pcss, vsm, evsm, msm\)$"):
        technique("csm")
