"""SDSM (Lauritzen et al. 2011, issue 19 item 4) and texel utilisation (item 5).

Float64: the reduction's range and splits are the G-buffer's min/max and the PSSM
splits of it; tight x/y bounds hold exactly the slice's receivers. Raster against the
truth on the long-view scene: with a visible depth range far shorter than the far plane
SDSM misclassifies fewer pixels than PSSM with the same cascades at 1024^2; the texel
utilisation of a uniform map is small and rises with cascades and SDSM."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from shadowcheck.catalogue import ShadowConfig
from shadowcheck.errors import InputError
from shadowcheck.model.camera import mitsuba_look_at
from shadowcheck.pipeline.reference_store import ReferenceStore
from shadowcheck.pipeline.shadow import run_shadow, select
from shadowcheck.shadowmaps.cascades import pssm_splits
from shadowcheck.shadowmaps.frames import FIT_MARGIN, transform_points
from shadowcheck.shadowmaps.methods import map_set
from shadowcheck.shadowmaps.sdsm import receiver_depth_range
from test_cascades import SUN, long_view
from test_lispsm import SCENE_BOUNDS

ROOT = Path(__file__).resolve().parents[2]


def receivers_on_a_line(view, depths):
    """(H, W, 3) positions: points on the view axis at `depths`, the rest background (nan)."""
    pos = np.full((4, 4, 3), np.nan)
    pts = view.eye + np.asarray(depths, np.float64)[:, None] * view.forward
    pos.reshape(-1, 3)[: len(pts)] = pts
    return pos


def test_reduction_is_the_min_max_of_the_receivers_and_the_splits_follow_it():
    view = long_view()
    pos = receivers_on_a_line(view, [1.2, 0.7, 3.4, 2.0])
    assert receiver_depth_range(view, pos) == pytest.approx((0.7, 3.4))
    assert receiver_depth_range(view, np.full((2, 2, 3), np.nan)) is None
    ms = map_set(SUN, view, SCENE_BOUNDS, ShadowConfig(method="sdsm", cascades=3, split_lambda=0.5), pos)
    np.testing.assert_allclose(ms.splits, pssm_splits(0.7, 3.4, 3, 0.5), rtol=1e-12)
    with pytest.raises(InputError, match="receivers"):
        map_set(SUN, view, SCENE_BOUNDS, ShadowConfig(method="sdsm"))  # no G-buffer: said, not guessed


def test_tight_xy_bounds_hold_exactly_the_slice_receivers():
    view = long_view()
    rng = np.random.default_rng(3)
    # receivers on the box scene's plane (y = 0) in front of the camera
    pts = np.stack([rng.uniform(-1.5, 1.5, 400), np.zeros(400), rng.uniform(-3.0, 1.0, 400)], axis=1)
    z = (pts - view.eye) @ view.forward
    pts = pts[z > view.near]
    pos = np.full((20, 20, 3), np.nan)
    pos.reshape(-1, 3)[: len(pts)] = pts
    cfg = ShadowConfig(method="sdsm", cascades=3, sdsm_tight_xy=True)
    ms = map_set(SUN, view, SCENE_BOUNDS, cfg, pos)
    loose = map_set(SUN, view, SCENE_BOUNDS, cfg.replace(sdsm_tight_xy=False), pos)
    depth = (pts - view.eye) @ view.forward
    for k, (space, a, b) in enumerate(zip(ms.spaces, ms.splits[:-1], ms.splits[1:])):
        mine = pts[(depth >= a) & (depth <= b)]
        xy = transform_points(space.view, mine)[:, :2]
        lo, hi = xy.min(axis=0), xy.max(axis=0)
        x0 = (-1.0 - space.proj[:2, 3]) / np.diag(space.proj)[:2]
        x1 = (1.0 - space.proj[:2, 3]) / np.diag(space.proj)[:2]
        pad = 1.01 * FIT_MARGIN * np.maximum(hi - lo, np.maximum(np.abs(lo), np.abs(hi)))
        assert np.all(x0 <= lo) and np.all(x1 >= hi) and np.all(lo - x0 <= pad) and np.all(x1 - hi <= pad), k
        # never larger than the frustum fit of the same slice
        area = 1.0 / abs(np.linalg.det(space.proj[:2, :2]))
        assert area <= 1.0 / abs(np.linalg.det(loose.spaces[k].proj[:2, :2])) * (1 + 1e-9), k


@pytest.fixture(scope="module")
def long_view_scene():
    from shadowcheck.truth.loader import load_scene

    return load_scene(str(ROOT / "scenes" / "long_view.xml"))


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    return ReferenceStore(str(tmp_path_factory.mktemp("sdsm-store")))


def test_sdsm_beats_pssm_when_the_visible_range_is_far_shorter_than_the_far_plane(gl_session, long_view_scene,
                                                                                      store):
    scene = long_view_scene
    view, light = select(scene, 0, 0, 128, 96)
    shift = np.asarray(scene.origin, np.float64)
    # looking down at the ground: receivers 6 .. ~25 units away, far plane 500
    down = replace(view, to_world=mitsuba_look_at(np.array([0.0, 6.0, 0.0]) - shift,
                                                  np.array([0.0, 0.0, -8.0]) - shift, [0, 1, 0]))
    runs = {}
    for method in ("pssm", "sdsm", "lispsm-pssm", "lispsm-sdsm"):
        cfg = ShadowConfig(method=method, resolution=1024, cascades=4)
        runs[method] = run_shadow(scene, down, light, cfg, sensor=0, store=store, gl=gl_session)
    z = runs["sdsm"].raster.gbuffer.depth
    assert np.nanmax(np.where(np.isfinite(z), z, np.nan)) < 0.1 * down.far  # the premise
    m = {k: r.record["metrics"]["misclassified_fraction"] for k, r in runs.items()}
    assert m["sdsm"] < 0.7 * m["pssm"], m
    assert m["lispsm-sdsm"] < m["lispsm-pssm"], m


def test_texel_utilisation_is_small_for_a_uniform_map_and_rises_with_cascades_and_sdsm(gl_session, long_view_scene,
                                                                                        store):
    scene = long_view_scene
    view, light = select(scene, 0, 0, 256, 192)
    used = []
    for kw in (dict(method="uniform"), dict(method="pssm", cascades=2), dict(method="pssm", cascades=4),
               dict(method="sdsm", cascades=4), dict(method="sdsm", cascades=4, sdsm_tight_xy=True)):
        rec = run_shadow(scene, view, light, ShadowConfig(resolution=256, **kw), sensor=0, store=store,
                         gl=gl_session).record
        per_map = rec["shadow_maps"]["texel_utilisation"]
        assert rec["metrics"]["texel_utilisation"] == pytest.approx(np.mean(per_map))
        used.append((rec["metrics"]["texel_utilisation_max"], sum(per_map)))
    assert used[0][0] < 0.01  # a uniform map on a long view: under 1 % of its texels are ever looked up
    best, total = zip(*used)
    assert all(a < b for a, b in zip(best, best[1:])), best  # the best-used map ...
    assert all(a < b for a, b in zip(total, total[1:])), total  # ... and the texels used in all
