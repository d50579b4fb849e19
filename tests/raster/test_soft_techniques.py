"""The soft-shadow techniques (pcf-light, pcss, vsm, evsm, msm: shadowcheck/raster/techniques/)
on hand-built scenes (tests/synthetic_scenes.py), against analytic predictions and the hard
ray-traced truth (`TruthScene.light`, which takes any G-buffer):

- every option variant of each compiles for every light kind and map method (resolve,
  moments and blur programs; test_technique_variants.py compiles the defaults);
- each is deterministic and aligned: the same G-buffer as the hard technique, visibility
  finite and in [0, 1] exactly where the hard technique evaluates, states from the 0.5
  threshold, its extra passes timed under their own names;
- the moments pass stores the light depth of exactly what the depth pass stored (float64
  unprojection of the depth atlas), and the blur never reads across a tile (cube faces);
- PCSS with a vanishing light is the hard lookup away from shadow boundaries;
- PCSS penumbrae widen with the blocker-receiver distance as w = W (d_r - d_b) / d_b says
  (two plates at different heights under a spot: 10-90 % widths within 25 % for both
  edges), where pcf-light's fixed kernel gives both edges one width;
- VSM bleeds light where two occluders overlap in depth (a small occluder high above a
  large one near the floor) and EVSM and MSM leak strictly less;
- on a hard light, thresholded at 0.5, each keeps its misclassified pixels within 2x of
  hard PCF 3 x 3 at the same resolution.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from shadowcheck.catalogue import ShadowConfig
from shadowcheck.lights import LIGHT_KINDS
from shadowcheck.metrics.shadow import shadow_metrics
from shadowcheck.model.buffers import LIT, SHADOWED, GBuffer
from shadowcheck.model.scene import Light, Scene
from shadowcheck.raster import shadowmap as sm
from shadowcheck.raster.gbuffer import RasterScene
from shadowcheck.raster.glsl import shader_source
from shadowcheck.raster.readback import read_texture
from shadowcheck.raster.shadows import ShadowRenderer
from shadowcheck.raster.techniques import TECHNIQUES
from shadowcheck.raster.techniques.soft import LitRenderer, light_frame, poisson_disk, vogel_disk
from shadowcheck.shadowmaps.methods import methods_for
from synthetic_scenes import POINT, SPOT, SUN, box_mesh, box_scene, perspective_view, plane_mesh

SOFT = ("pcf-light", "pcss", "vsm", "evsm", "msm")
MOMENT_TECHNIQUES = ("vsm", "evsm", "msm")
LIGHTS = {"point": POINT, "spot": SPOT, "directional": SUN}

#: option combinations that change a technique's shader variants
VARIANTS = {
    "pcf-light": [{}, {"receiver_plane": True, "fixed_pattern": True, "filter_samples": 7, "sample_pattern": "poisson"}],
    "pcss": [{}, {"receiver_plane": True, "fixed_pattern": True, "blocker_samples": 5, "filter_samples": 9}],
    "vsm": [{}, {"moment_filter": "box", "moment_blur": 3}, {"moment_blur": 0}],
    "evsm": [{}, {"evsm_positive_only": True}],
    "msm": [{}, {"msm_storage": "float32"}],
}
#: soft lights for the alignment checks (a hard light makes pcf-light and pcss trivial)
SOFT_LIGHT = {"light_size": 0.3, "light_angle": 3.0}

#: PCSS penumbra widths must match the prediction within this fraction (the issue's 25 %)
PENUMBRA_TOLERANCE = 0.25
#: the light-leak threshold of the issue: truth shadowed, raster visibility above it
LEAK_VISIBILITY = 0.25
#: a filtered method may misclassify this many times as many pixels as hard PCF 3 x 3
PCF_FACTOR = 2.0
#: the moments pass's normalised light depth agrees with a float64 unprojection of the
#: stored depth to this (float32 unprojection of 24-bit window depth; spot near/far 1e-3)
MOMENT_DEPTH_TOLERANCE = 2e-4


def floor_gbuffer(xs: np.ndarray, zs: np.ndarray, shape_id: int = 0) -> GBuffer:
    """Receivers on the floor y = 0 at the grid xs x zs (rows = zs), normals +y: a G-buffer
    that sees the floor through everything above it (both renderers take any G-buffer)."""
    x, z = np.meshgrid(xs, zs)
    pos = np.stack([x, np.zeros_like(x), z], axis=-1).astype(np.float32)
    normal = np.broadcast_to(np.array([0.0, 1.0, 0.0], np.float32), pos.shape).copy()
    return GBuffer(np.ones(x.shape, np.float32), pos, normal, np.full(x.shape, shape_id, np.int32))


def down_spot(height: float, cutoff: float = 35.0) -> Light:
    return Light(0, "spot", "spot", position=np.array([0.0, height, 0.0]), direction=np.array([0.0, -1.0, 0.0]),
                 cutoff_deg=cutoff)


# --- variants, determinism, alignment ----------------------------------------------------------


@pytest.mark.parametrize("name", SOFT)
def test_every_variant_compiles_for_every_light_kind(gl, name):
    tech = TECHNIQUES[name]
    view = perspective_view(32, 24)
    scene = box_scene(view)
    compiled = 0
    with RasterScene(gl, scene) as rs:
        for kind, light in LIGHTS.items():
            for method in methods_for(kind):
                for options in VARIANTS[name]:
                    cfg = ShadowConfig(filter=name, method="uniform" if method == "cube" else method, cascades=3, **options)
                    maps = ShadowRenderer(rs).maps(view, light, cfg)  # receivers for the methods that fit to them (sdsm)
                    defines = tech.resolve_defines(light, maps, cfg)
                    with gl.scope() as own:
                        own(gl.ctx.program(vertex_shader=shader_source("fullscreen_vs.glsl", defines),
                                           fragment_shader=shader_source("resolve_fs.glsl", defines)))
                    if name in MOMENT_TECHNIQUES:  # the moments and blur passes' variants, through the scene's cache
                        rs.program("fullscreen_vs.glsl", "moments_fs.glsl",
                                   {LIGHT_KINDS[kind].define: None, "SOFT_MOMENTS": None, **tech.moment_defines(cfg)})
                        if cfg.moment_blur:
                            rs.program("fullscreen_vs.glsl", "moments_blur_fs.glsl", {"BLUR_HALF_WIDTH": cfg.moment_blur})
                    compiled += 1
    assert compiled >= 7 * len(VARIANTS[name])


@pytest.mark.parametrize("name", SOFT)
def test_deterministic_and_aligned_with_the_hard_technique(gl, name):
    view = perspective_view(96, 72)
    with RasterScene(gl, box_scene(view)) as rs:
        for light in LIGHTS.values():
            hard = rs.shadow(view, light, ShadowConfig(resolution=256))
            for options in VARIANTS[name]:
                cfg = ShadowConfig(filter=name, resolution=256, **SOFT_LIGHT, **options)
                a, b = rs.shadow(view, light, cfg), rs.shadow(view, light, cfg)
                for field in ("depth", "position", "normal", "shape_id"):  # the same G-buffer as the hard technique's
                    np.testing.assert_array_equal(getattr(a.gbuffer, field), getattr(hard.gbuffer, field))
                np.testing.assert_array_equal(a.visibility, b.visibility)  # deterministic (nan where not evaluated)
                np.testing.assert_array_equal(a.state, b.state)
                ev = np.isfinite(hard.visibility)
                assert ev.any()
                np.testing.assert_array_equal(np.isfinite(a.visibility), ev)  # evaluated exactly where hard is
                np.testing.assert_array_equal(a.state[~ev], hard.state[~ev])  # same light states elsewhere
                v = a.visibility[ev]
                assert v.min() >= 0.0 and v.max() <= 1.0
                np.testing.assert_array_equal(a.state[ev], np.where(v >= 0.5, LIT, SHADOWED))
                for field in ("receiver_depth", "occluder_depth", "texel", "map_index", "bias", "texel_world"):
                    np.testing.assert_array_equal(getattr(a, field), getattr(hard, field))  # the report's contract
                passes = {"gbuffer", "shadow", "resolve"}
                if name in MOMENT_TECHNIQUES:
                    passes |= {"moments"} | ({"filter"} if cfg.moment_blur else set())
                assert set(a.timings) == passes


def test_moments_store_the_light_depth_of_the_depth_pass_and_blur_inside_each_tile(gl):
    """VSM's moments atlas against float64 numpy: z = normalised light metric of every
    stored texel (unprojected at the texel centre), z^2; and after the filter pass, each
    cube face's tile is its own separable Gaussian blur with clamp-to-edge at the tile's
    border (a tap never reads the neighbouring face)."""
    view = perspective_view(32, 24)
    scene = box_scene(view)
    tech = TECHNIQUES["vsm"]
    res, half = 64, 3
    for light in (POINT, SPOT):
        cfg = ShadowConfig(filter="vsm", resolution=res, moment_blur=half)
        with RasterScene(gl, scene) as rs, gl.scope() as own:
            renderer = LitRenderer(ShadowRenderer(rs), light)
            maps = renderer.maps(view, light, cfg)
            tiles, size = sm.atlas_layout(len(maps.spaces), res)
            timings: dict = {}
            atlas = tech.shadow_pass(renderer, own, maps, tiles, size, cfg, timings)
            depth = read_texture(atlas.depth)[::-1].astype(np.float64)  # GL rows: tile origins are GL texels
            moments = read_texture(atlas.extra["moments"])[::-1].astype(np.float64)
            atlas = tech.filter_pass(renderer, own, maps, atlas, cfg, timings)
            blurred = read_texture(atlas.extra["moments"])[::-1].astype(np.float64)
        frame = light_frame(light, maps, scene.bounds(), cfg)
        sigma = 0.5 * (half + 1)
        weights = np.exp(-0.5 * np.arange(-half, half + 1) ** 2 / sigma**2)
        weights /= weights.sum()
        j, i = np.mgrid[0:res, 0:res]
        for space, (tx, ty) in zip(maps.spaces, tiles):
            tile = (slice(ty, ty + res), slice(tx, tx + res))
            zw = depth[tile]
            m = np.stack([(i + 0.5) / res, (j + 0.5) / res, zw, np.ones_like(zw)], axis=-1).reshape(-1, 4)
            world = m @ np.linalg.inv(space.texture_matrix).T
            z = np.clip(frame.depth(world[:, :3] / world[:, 3:]), 0.0, 1.0).reshape(res, res)
            z[zw >= 1.0] = 1.0
            assert np.abs(moments[tile][..., 0] - z).max() < MOMENT_DEPTH_TOLERANCE
            np.testing.assert_allclose(moments[tile][..., 1], moments[tile][..., 0] ** 2, rtol=1e-6, atol=1e-7)
            expect = moments[tile]
            for axis in (1, 0):  # horizontal, then vertical, clamped at the tile's own border
                pad = [(0, 0)] * 3
                pad[axis] = (half, half)
                padded = np.pad(expect, pad, mode="edge")
                expect = sum(w * np.take(padded, np.arange(k, k + res), axis=axis) for k, w in enumerate(weights))
            np.testing.assert_allclose(blurred[tile], expect, rtol=1e-5, atol=1e-6)


def test_sample_patterns_fill_the_unit_disk_evenly():
    for count in (1, 7, 16, 32, 64):
        for pattern in (vogel_disk(count), poisson_disk(count)):
            r = np.linalg.norm(pattern, axis=1)
            assert pattern.shape == (count, 2) and r.max() <= 1.0 + 1e-12
            if count >= 16:  # about half the points inside radius 1/sqrt(2): equal area
                assert 0.3 <= np.mean(r < math.sqrt(0.5)) <= 0.7
                assert np.linalg.norm(pattern.mean(axis=0)) < 0.1
    np.testing.assert_array_equal(poisson_disk(32), poisson_disk(32))  # fixed seed


# --- PCSS ---------------------------------------------------------------------------------------


@pytest.mark.parametrize("kind", list(LIGHTS))
def test_pcss_with_a_vanishing_light_is_the_hard_lookup_away_from_boundaries(gl, kind):
    light = LIGHTS[kind]
    view = perspective_view(160, 120)
    with RasterScene(gl, box_scene(view)) as rs:
        gb = rs.gbuffer(view)
        hard = rs.shadow(view, light, ShadowConfig(resolution=512), gb).visibility
        ev = np.isfinite(hard)
        # away from boundaries: every pixel of the 5 x 5 neighbourhood evaluated and decided alike
        padded = np.pad(np.where(ev, hard, np.nan), 2, constant_values=np.nan)
        windows = np.lib.stride_tricks.sliding_window_view(padded, (5, 5))
        calm = ev & np.all(windows == hard[..., None, None], axis=(-1, -2))
        assert calm.sum() > 0.8 * ev.sum() and (hard[calm] == 0).any() and (hard[calm] == 1).any()
        for size in ({}, {"light_size": 1e-4, "light_angle": 1e-3}):
            pcss = rs.shadow(view, light, ShadowConfig(filter="pcss", resolution=512, **size), gb).visibility
            np.testing.assert_array_equal(pcss[calm], hard[calm])
            assert np.mean((pcss[ev] >= 0.5) != (hard[ev] >= 0.5)) < 1e-3


def two_plates(height=4.0, thickness=0.01):
    """Two long plates, their inner edges parallel to z: 'low' over x in [-2.6, -1] at 0.5,
    'high' over x in [1, 2.6] at 1.5 (their tops at + thickness), under a spot looking
    straight down from `height`. Returns (scene, light, plates: name -> (top height, edge x
    on the plate, edge x of its shadow on the floor))."""
    plates = {"low": (0.5, -2.6, -1.0), "high": (1.5, 1.0, 2.6)}
    meshes = [plane_mesh(0)]
    out = {}
    for k, (name, (h, x0, x1)) in enumerate(plates.items()):
        meshes.append(box_mesh(k + 1, lo=np.array([x0, h, -1.5]), hi=np.array([x1, h + thickness, 1.5])))
        top = h + thickness
        edge = x1 if name == "low" else x0
        out[name] = (top, edge, edge * height / (height - top))
    light = down_spot(height)
    return meshes, light, out


def transition_width(x: np.ndarray, v: np.ndarray, lo: float = 0.1, hi: float = 0.9) -> float:
    """Distance between the first crossings of `lo` and `hi` by a profile rising along x
    (linear interpolation between samples)."""
    if v[0] > v[-1]:
        x, v = x[::-1], v[::-1]

    def crossing(t):
        i = int(np.argmax(v >= t))
        return x[i - 1] + (t - v[i - 1]) * (x[i] - x[i - 1]) / (v[i] - v[i - 1])

    return abs(crossing(hi) - crossing(lo))


def disk_light_width(diameter: float, lo: float = 0.1, hi: float = 0.9) -> float:
    """The lo-hi transition width across a straight edge of the visible fraction of a disk
    light whose penumbra is `diameter` wide: the semicircle law's quantiles (the fraction of
    a disk on one side of a chord at signed distance t r is 1/2 + (t sqrt(1 - t^2) + asin t) / pi)."""

    def quantile(p):
        a, b = -1.0, 1.0
        for _ in range(60):
            m = 0.5 * (a + b)
            a, b = (m, b) if 0.5 + (m * math.sqrt(1 - m * m) + math.asin(m)) / math.pi < p else (a, m)
        return 0.5 * (a + b)

    return 0.5 * diameter * (quantile(hi) - quantile(lo))


@pytest.mark.parametrize("pattern", ["vogel", "poisson"])
def test_pcss_penumbra_widens_with_the_blocker_receiver_distance(gl, pattern):
    """Light size W = 0.5 at height H = 4; plate tops at h = 0.51 and 1.51: the penumbra
    w = W (d_r - d_b) / d_b = W h / (H - h) is 0.073 and 0.303 (a 4.2x ratio); PCSS's PCF
    disk makes it a disk light's edge, whose 10-90 % width is 0.687 w. Receivers: a floor
    strip across both edges (averaged along the edges); map 1024 (a floor texel 0.0055)."""
    size = 0.5
    meshes, light, plates = two_plates()
    dx = 0.004
    xs = np.arange(-2.6, 2.6, dx) + 0.5 * dx
    zs = np.arange(-0.2, 0.2, dx) + 0.5 * dx
    gb = floor_gbuffer(xs, zs)
    view = perspective_view(len(xs), len(zs))
    scene = Scene("two-plates", tuple(meshes), (view,), (light,))
    common = dict(resolution=1024, light_size=size, receiver_plane=True, sample_pattern=pattern)
    widths = {}
    with RasterScene(gl, scene) as rs:
        for name in ("pcss", "pcf-light"):
            profile = np.mean(rs.shadow(view, light, ShadowConfig(filter=name, **common), gb).visibility, axis=0)
            for plate, (top, _, shadow_edge) in plates.items():
                near = np.abs(xs - shadow_edge) < 0.4
                widths[name, plate] = transition_width(xs[near], profile[near])
    predicted = {plate: disk_light_width(size * top / (light.position[1] - top)) for plate, (top, _, _) in plates.items()}
    # measured (llvmpipe, vogel): low 0.0492 / 0.0502, high 0.2107 / 0.2083
    for plate in plates:
        assert abs(widths["pcss", plate] / predicted[plate] - 1.0) <= PENUMBRA_TOLERANCE, (plate, widths, predicted)
    ratio = widths["pcss", "high"] / widths["pcss", "low"]
    assert abs(ratio / (predicted["high"] / predicted["low"]) - 1.0) <= PENUMBRA_TOLERANCE, widths
    # a fixed kernel (pcf-light, diameter W) gives both edges one width: right for at most one
    fixed = widths["pcf-light", "high"] / widths["pcf-light", "low"]
    assert abs(fixed - 1.0) < 0.1, widths


# --- light bleeding ----------------------------------------------------------------------------


@pytest.fixture(scope="module")
def overlapping_occluders():
    """A large plate 0.25..0.3 above the floor (x, z in [-1.5, 1.5]) and a small one at
    2..2.05 (x, z in [-0.4, 0.4]) under a spot from (0, 4, 0) and a sun straight down;
    receivers: the floor over [-2, 2]^2, every 0.01; the hard truth of each light."""
    from shadowcheck.truth.trace import TruthScene

    meshes = (plane_mesh(0), box_mesh(1, lo=np.array([-1.5, 0.25, -1.5]), hi=np.array([1.5, 0.3, 1.5])),
              box_mesh(2, lo=np.array([-0.4, 2.0, -0.4]), hi=np.array([0.4, 2.05, 0.4])))
    lights = (down_spot(4.0), Light(1, "sun", "directional", direction=np.array([0.0, -1.0, 0.0])))
    xs = np.arange(-2.0, 2.0, 0.01) + 0.005
    gb = floor_gbuffer(xs, xs)
    view = perspective_view(len(xs), len(xs), eye=(0.0, 8.0, 0.01))
    scene = Scene("overlapping-occluders", meshes, (view,), lights)
    with TruthScene(scene) as ts:
        truths = [ts.light(gb, light) for light in lights]
    return scene, view, gb, lights, truths


@pytest.mark.parametrize("light_index", [0, 1], ids=["spot", "directional"])
def test_vsm_bleeds_where_occluders_overlap_and_evsm_msm_leak_less(gl, overlapping_occluders, light_index):
    from scipy import ndimage

    scene, view, gb, lights, truths = overlapping_occluders
    light, truth = lights[light_index], truths[light_index]
    shadowed = truth.state == SHADOWED
    # the large plate's umbra, away from its own shadow boundary (occluders within 0.5 of the floor)
    umbra = ndimage.binary_erosion(shadowed & (truth.occluder_distance < 0.5), iterations=6)
    assert umbra.sum() > 1000
    leak, vis = {}, {}
    with RasterScene(gl, scene) as rs:
        for label, options in (("vsm", {}), ("evsm", {}), ("evsm2", {"evsm_positive_only": True}), ("msm", {}),
                               ("msm32", {"msm_storage": "float32"})):
            cfg = ShadowConfig(filter=label.rstrip("23"), resolution=512, **options)
            v = rs.shadow(view, light, cfg, gb).visibility
            assert np.isfinite(v[shadowed]).all()
            vis[label] = v
            leak[label] = float(np.mean(v[shadowed] > LEAK_VISIBILITY))
    # measured (llvmpipe): VSM 1328 (spot) / 962 (directional) umbra pixels above 0.25, up to 0.55;
    # leak rates: vsm 0.025 / 0.024, evsm and msm 0.012 / 0.013 (the edges of the large plate's shadow)
    assert (vis["vsm"][umbra] > LEAK_VISIBILITY).sum() > 100, "VSM shows no light bleeding"
    for label in ("evsm", "evsm2", "msm", "msm32"):
        assert leak[label] < leak["vsm"], leak
    for label in ("evsm", "msm", "msm32"):  # and none of it inside the umbra
        assert not (vis[label][umbra] > LEAK_VISIBILITY).any(), label


# --- hard lights: the thresholded result ----------------------------------------------------------


@pytest.fixture(scope="module")
def pillars():
    """25 boxes 0.4 x 0.4, 0.3 to 0.6 high, on the plane, 320 x 240 view; the hard truth of
    the spot, the sun and the point light of synthetic_scenes."""
    from shadowcheck.truth.trace import TruthScene

    view = perspective_view(320, 240)
    meshes = [plane_mesh(0)]
    for i in range(-2, 3):
        for j in range(-2, 3):
            c = np.array([1.2 * i, 0.0, 1.2 * j])
            meshes.append(box_mesh(len(meshes), lo=c + [-0.2, 0.0, -0.2], hi=c + [0.2, 0.3 + 0.15 * ((i + j) % 3), 0.2]))
    scene = Scene("pillars", tuple(meshes), (view,), (SPOT, SUN, POINT))
    with TruthScene(scene) as ts:
        tgb = ts.gbuffer(view)
        truths = {light.kind: ts.light(tgb, light) for light in scene.lights}
    return scene, view, tgb, truths


@pytest.mark.parametrize("resolution", [512, 1024])
@pytest.mark.parametrize("kind", list(LIGHTS))
def test_filtered_methods_misclassify_within_twice_hard_pcf(gl, pillars, kind, resolution):
    scene, view, tgb, truths = pillars
    light = LIGHTS[kind]

    def wrong(**options):
        raster = rs.shadow(view, light, ShadowConfig(resolution=resolution, **options), gb)
        m, _ = shadow_metrics(tgb, truths[kind], raster, light)
        return m["false_shadow"] + m["false_lit"]

    with RasterScene(gl, scene) as rs:
        gb = rs.gbuffer(view)
        pcf = wrong(filter="pcf", pcf_size=3)
        # measured (llvmpipe) at 512, spot: pcf 79, pcf-light 95, pcss 98, vsm 128, evsm 109, msm 107, msm32 102
        got = {name: wrong(filter=name) for name in SOFT}
        got["msm float32"] = wrong(filter="msm", msm_storage="float32")
    assert pcf > 20
    assert all(n <= PCF_FACTOR * pcf for n in got.values()), (pcf, got)


# --- options ----------------------------------------------------------------------------------------


def test_soft_options_are_flags_toml_keys_and_reproducible():
    from shadowcheck.errors import InputError
    from shadowcheck.model.options import Spelling

    schema = ShadowConfig.schema
    for name in ("light_size", "light_angle", "penumbra_width", "filter_samples", "sample_pattern", "fixed_pattern",
                 "soft_max_radius", "blocker_samples", "moment_blur", "moment_filter", "min_variance",
                 "bleed_reduction", "evsm_positive", "evsm_negative", "evsm_positive_only", "msm_storage", "msm_alpha"):
        assert name in schema
    for t in TECHNIQUES.values():
        assert set(t.options) <= set(ShadowConfig().as_dict()), t
    cfg = ShadowConfig(filter="pcss", light_size=0.25, blocker_samples=8, sample_pattern="poisson")
    args = schema.command_args(cfg.as_dict())
    assert args[args.index("--light-size") + 1] == "0.25" and "--blocker-samples" in args
    assert ShadowConfig.from_dict({"filter": "msm", "msm_storage": "float32"}, Spelling.toml("t.toml")).msm_storage == "float32"
    with pytest.raises(InputError, match=r"^--msm-storage half: unknown msm storage"):
        ShadowConfig(msm_storage="half")
    with pytest.raises(InputError, match=r"^t.toml: evsm_positive 50.0: must be a number"):
        ShadowConfig.from_dict({"evsm_positive": 50.0}, Spelling.toml("t.toml"))


def test_light_size_defaults_to_the_emitter_extent_then_zero():
    import dataclasses

    from shadowcheck.raster.techniques.soft import emitter_angle, emitter_size

    assert emitter_size(SPOT, ShadowConfig()) == 0.0 and emitter_angle(SUN, ShadowConfig()) == 0.0
    assert emitter_size(SPOT, ShadowConfig(light_size=0.4)) == 0.4
    assert emitter_angle(SUN, ShadowConfig(light_angle=0.53)) == 0.53
    if "emitter" not in {f.name for f in dataclasses.fields(Light)}:
        pytest.skip("Light.emitter (the area-light issue) is not there yet")
    from shadowcheck.model.scene import AreaEmitter

    quad = np.array([[[-0.25, 3, -0.1], [0.25, 3, -0.1], [0.25, 3, 0.1]], [[-0.25, 3, -0.1], [0.25, 3, 0.1], [-0.25, 3, 0.1]]])
    proxy = dataclasses.replace(SPOT, emitter=AreaEmitter.from_triangles(1, quad))  # a 0.5 x 0.2 rectangle
    assert emitter_size(proxy, ShadowConfig()) == pytest.approx(0.5)
    assert emitter_size(proxy, ShadowConfig(light_size=0.1)) == 0.1
