"""Cascade fits as engines ship them (issue 19): the bounding-sphere fit with whole-texel
snapping (Valient 2008), the light space's roll (fixed or view-aligned), blend bands
(dithered or linear) and the map-use metrics (texel utilisation, seam error).

Float64 geometry against closed forms; the raster (GL fixtures of conftest.py) against
the float64 twins of the shader's cascade choice."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from shadowcheck.catalogue import ShadowConfig
from shadowcheck.metrics.map_use import seam_mask, texel_utilisation
from shadowcheck.model.buffers import LIT, SHADOWED, GBuffer, ShadowRaster
from shadowcheck.raster.gbuffer import RasterScene
from shadowcheck.shadowmaps.body import view_body, view_frustum_corners
from shadowcheck.shadowmaps.body import turn_invariant_depth_range
from shadowcheck.shadowmaps.cascades import BAYER4, blend_bands, blend_weight, dither_threshold
from shadowcheck.shadowmaps.frames import map_coords, transform_points
from shadowcheck.shadowmaps.methods import map_set
from shadowcheck.shadowmaps.ortho import slice_sphere
from synthetic_scenes import box_scene, mitsuba_to_world
from test_cascades import MATRIX, SUN, long_view
from test_lispsm import SCENE_BOUNDS

#: float64 geometry after a few operations (relative).
GEOM = 1e-9
#: pixels whose shader cascade choice may differ from the float64 twin (float32 depths at a threshold).
AGREEMENT = 0.995


def test_slice_sphere_is_the_closed_form_and_holds_the_slice():
    view = long_view()
    a, b = 0.5, 3.0
    tx = np.tan(np.radians(view.fov_x_deg) / 2.0)
    k = tx**2 + (tx / view.aspect) ** 2  # squared half-diagonal per unit depth
    z = min((a + b) * (1.0 + k) / 2.0, b)
    r = np.sqrt((z - a) ** 2 + a * a * k) if z < b else b * np.sqrt(k)
    centre, radius = slice_sphere(view, a, b)
    np.testing.assert_allclose(centre, view.eye + z * view.forward, rtol=GEOM, atol=GEOM)
    np.testing.assert_allclose(radius, r, rtol=GEOM)
    assert np.all(np.linalg.norm(view_frustum_corners(view, a, b) - centre, axis=1) <= radius * (1 + GEOM))
    # turning the camera moves the sphere but never changes its size
    turned = replace(view, to_world=mitsuba_to_world(view.eye, view.eye + [1.0, -0.3, 0.2], [0, 1, 0]))
    assert slice_sphere(turned, a, b)[1] == pytest.approx(radius, rel=GEOM)


def map_x_range(space):
    x0 = (-1.0 - space.proj[:2, 3]) / np.diag(space.proj)[:2]
    x1 = (1.0 - space.proj[:2, 3]) / np.diag(space.proj)[:2]
    return x0, x1


@pytest.mark.parametrize("method", ["uniform", "pssm"])
def test_snapped_sphere_fit_keeps_its_texel_grid_when_the_camera_turns_and_moves(method):
    res = 512
    cfg = ShadowConfig(method=method, cascades=3, resolution=res, cascade_fit="sphere", snap_texels=True)
    a = map_set(SUN, long_view(), SCENE_BOUNDS, cfg)
    eye = np.array([0.83, 0.35, 1.97])
    moved = long_view(eye=eye)
    moved = replace(moved, to_world=mitsuba_to_world(eye, [-0.2, 0.05, -2.0], [0, 1, 0]))  # turned as well
    b = map_set(SUN, moved, SCENE_BOUNDS, cfg)
    splits = a.splits if a.splits is not None else turn_invariant_depth_range(long_view(), SCENE_BOUNDS)
    for k, (sa, sb) in enumerate(zip(a.spaces, b.spaces)):
        (x0a, x1a), (x0b, x1b) = map_x_range(sa), map_x_range(sb)
        texel = (x1a - x0a) / res
        np.testing.assert_allclose((x1b - x0b) / res, texel, rtol=GEOM)  # the same texel size ...
        shift = (x0b - x0a) / texel
        np.testing.assert_allclose(shift, np.round(shift), atol=1e-6)  # ... on the same grid
        np.testing.assert_allclose(sa.view, sb.view, atol=MATRIX)  # fixed roll: one light space
        # the map holds the whole sphere of its slice (snapping grows it by less than 9 %)
        centre, radius = slice_sphere(long_view(), splits[k], splits[k + 1])
        c = transform_points(sa.view, centre[None])[0, :2]
        assert np.all(x0a <= c - radius) and np.all(x1a >= c + radius)
        assert np.all(x1a - x0a <= 2 * radius * 1.1 + 2 * texel)


def test_view_aligned_rotation_turns_the_map_with_the_camera():
    cfg = ShadowConfig(method="pssm", cascades=2, light_rotation="view")
    view = long_view()
    space = map_set(SUN, view, SCENE_BOUNDS, cfg).spaces[0]
    # light-space +y is the view direction projected on the map plane
    f = view.forward - np.dot(view.forward, SUN.direction) * SUN.direction
    y_axis = space.view[1, :3]
    np.testing.assert_allclose(y_axis, f / np.linalg.norm(f), atol=1e-12)
    fixed = map_set(SUN, view, SCENE_BOUNDS, cfg.replace(light_rotation="fixed")).spaces[0]
    assert abs(np.dot(fixed.view[1, :3], y_axis)) < 1.0 - 1e-3  # this view's fixed roll is another one


def test_blend_weight_and_bands_are_the_closed_form():
    splits = np.array([1.0, 3.0, 7.0, 15.0])
    np.testing.assert_allclose(blend_bands(splits, 0.25), [0.5, 1.0, 0.0])
    k, t = blend_weight(splits, 0.25, [2.0, 2.5, 2.75, 3.0, 6.0, 6.5, 14.9])
    np.testing.assert_array_equal(k, [0, 0, 0, 1, 1, 1, 2])
    np.testing.assert_allclose(t, [0.0, 0.0, 0.5, 0.0, 0.0, 0.5, 0.0])
    # the dither thresholds are the 16 levels of a 4 x 4 Bayer matrix, each once per tile
    th = dither_threshold(*np.meshgrid(np.arange(4), np.arange(4)))
    np.testing.assert_allclose(np.sort(th.ravel()), (np.arange(16) + 0.5) / 16)
    assert sorted(BAYER4.ravel()) == list(range(16))


def test_blended_cascades_reach_back_over_their_band():
    cfg = ShadowConfig(method="pssm", cascades=3, blend_width=0.3)
    view = long_view()
    ms = map_set(SUN, view, SCENE_BOUNDS, cfg)
    bands = blend_bands(ms.splits, 0.3)
    for k in range(1, 3):  # the band before split k lies inside cascade k's map
        a = ms.splits[k] - bands[k - 1]
        body = view_body(view, SCENE_BOUNDS, a, ms.splits[k])  # the band's receivers
        assert len(body) >= 4
        uv = map_coords(ms.spaces[k].texture_matrix, body)[:, :2]
        assert np.all((uv >= -1e-9) & (uv <= 1 + 1e-9)), k


@pytest.mark.parametrize("mode", ["dither", "linear"])
def test_raster_blends_as_its_float64_twin(gl, mode):
    view = long_view(128, 96)
    scene = box_scene(view)
    base = ShadowConfig(method="pssm", resolution=128, cascades=3, split_lambda=0.75)
    cfg = base.replace(blend_width=0.4, blend_mode=mode)
    with RasterScene(gl, scene) as rs:
        blended = rs.shadow(view, SUN, cfg)
        ms = rs._shadow.maps(view, SUN, cfg)
    ev = (blended.state == LIT) | (blended.state == SHADOWED)
    rows, cols = np.nonzero(ev)
    p = blended.gbuffer.position[ev].astype(np.float64)
    k, t = blend_weight(ms.splits, 0.4, (p - view.eye) @ view.forward)
    band = t > 0
    assert band.sum() > 100
    if mode == "dither":
        expected = ms.index_of(p, view, gl_pixels=(cols, view.height - 1 - rows))
        assert (blended.map_index[ev] == expected).mean() >= AGREEMENT
        # in the band the next cascade serves about a fraction t of the pixels (ordered dither)
        nxt = blended.map_index[ev][band] == k[band] + 1
        assert abs(nxt.mean() - t[band].mean()) < 0.1
    else:
        # linear: each pixel's own cascade (map index) and a visibility between its two lookups
        assert (blended.map_index[ev] == k).mean() >= AGREEMENT
        with RasterScene(gl, scene) as rs:
            own = rs.shadow(view, SUN, cfg.replace(blend_width=0.4, blend_mode="dither"))
        vis = blended.visibility[ev]
        assert np.all((vis >= 0) & (vis <= 1))
        # outside the bands the linear blend is exactly the one-cascade lookup of the dithered run
        same = ~band & (own.map_index[ev] == k)
        np.testing.assert_array_equal(vis[same], own.visibility[ev][same])


def test_texel_utilisation_counts_distinct_texels_per_map():
    h, w = 2, 3
    texel = np.array([[[0.2, 0.3], [0.9, 0.1], [1.5, 0.5]], [[3.99, 3.99], [np.nan, np.nan], [0.5, 0.5]]], np.float32)
    map_index = np.array([[0, 0, 0], [1, -1, 1]], np.int16)
    state = np.array([[LIT, SHADOWED, LIT], [LIT, 0, SHADOWED]], np.uint8)
    nan = np.full((h, w), np.nan, np.float32)
    gb = GBuffer(nan, np.zeros((h, w, 3), np.float32), np.zeros((h, w, 3), np.float32), np.zeros((h, w), np.int32))
    r = ShadowRaster(gb, nan, state, nan, nan, np.zeros((h, w), np.int32), texel, map_index, nan, nan, nan, nan)
    # map 0: texels (0, 0) twice and (1, 0): 2 of 16; map 1: (3, 3) and (0, 0): 2 of 16; map 2: none
    assert texel_utilisation(r, 3, 4) == [2 / 16, 2 / 16, 0.0]


def test_map_use_metrics_are_the_declared_keys_and_null_without_a_map():
    from shadowcheck.metrics.map_use import MAP_USE_METRICS, map_use_metrics
    from shadowcheck.model.buffers import LightTruth

    h, w = 2, 2
    nan = np.full((h, w), np.nan, np.float32)
    gb = GBuffer(nan, np.zeros((h, w, 3), np.float32), np.zeros((h, w, 3), np.float32), np.zeros((h, w), np.int32))
    state = np.full((h, w), LIT, np.uint8)
    # a technique that draws no map: map_index -1 everywhere (shadow volumes)
    r = ShadowRaster(gb, nan + 1, state, nan, nan, np.zeros((h, w), np.int32), np.zeros((h, w, 2), np.float32),
                     np.full((h, w), -1, np.int16), nan, nan, nan, nan)
    ms = map_set(SUN, long_view(), SCENE_BOUNDS, ShadowConfig(method="uniform"))
    metrics, per_map = map_use_metrics(long_view(), ms, gb, LightTruth(state, nan), r, np.ones((h, w), bool), 16)
    assert tuple(metrics) == MAP_USE_METRICS and per_map == []
    assert metrics["texel_utilisation"] is None and metrics["seam_pixels"] == 0
    assert metrics["seam_misclassified_fraction"] is None


def test_seam_band_is_the_blend_band_or_a_tenth_of_each_cascade():
    view = long_view(64, 48)
    ms = map_set(SUN, view, SCENE_BOUNDS, ShadowConfig(method="pssm", cascades=2))
    depths = np.array([ms.splits[1] - 0.11 * (ms.splits[1] - ms.splits[0]),
                       ms.splits[1] - 0.09 * (ms.splits[1] - ms.splits[0]), ms.splits[1] + 0.01])
    pos = (view.eye + depths[:, None] * view.forward)[None]
    np.testing.assert_array_equal(seam_mask(view, ms, pos)[0], [False, True, False])
    wide = replace(ms, blend=0.2)
    np.testing.assert_array_equal(seam_mask(view, wide, pos)[0], [True, True, False])
    one = map_set(SUN, view, SCENE_BOUNDS, ShadowConfig(method="uniform"))
    assert not seam_mask(view, one, pos).any()


def test_light_space_x_axis_is_orthonormal_for_every_fit():
    # every fit keeps an orthonormal light view (a bad roll would shear the map)
    for fit in ("tight", "sphere"):
        for rot in ("fixed", "view"):
            sp = map_set(SUN, long_view(), SCENE_BOUNDS, ShadowConfig(method="pssm", cascade_fit=fit,
                                                                       light_rotation=rot)).spaces[0]
            r = sp.view[:3, :3]
            np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-12)
            np.testing.assert_allclose(-r[2], SUN.direction, atol=1e-12)
