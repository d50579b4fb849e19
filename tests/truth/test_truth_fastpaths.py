"""The Dr.Jit fast paths of the truth passes give the reference implementations'
answers, array for array.

AO: `trace_ao` (Dr.Jit rays, traces and counts) against `trace_ao(..., fast=False)`
(the numpy reference): the same AO and stderr bit for bit, on real scenes (curved
and tilted surfaces, contact shadows, far-from-origin geometry) for several
sample counts (one replicate, unequal replicate sizes, the default 64), seeds
and chunkings.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from shadowcheck.truth import ao as tao
from shadowcheck.truth.loader import load_scene
from shadowcheck.truth.trace import TruthScene

SCENES = Path(__file__).resolve().parents[2] / "scenes"
AO_SCENES = ["spot_box_sphere.xml", "ao_crease.xml", "hard/far_origin_1e4.xml", "hard/thin_walls.xml"]


def assert_same_ao(a, b):
    np.testing.assert_array_equal(np.isnan(a.ao), np.isnan(b.ao))
    np.testing.assert_array_equal(a.ao, b.ao)
    np.testing.assert_array_equal(a.stderr, b.stderr)
    assert (a.radius, a.samples, a.seed) == (b.radius, b.samples, b.seed)


@pytest.fixture(scope="module", params=AO_SCENES)
def scene_gbuffer(request):
    scene = load_scene(str(SCENES / request.param))
    with TruthScene(scene) as ts:
        gb = ts.gbuffer(scene.view(0).resized(80, 60))
        yield ts, gb


@pytest.mark.parametrize("samples,seed", [(64, 0), (40, 9), (7, 3), (1, 5)])
def test_ao_fast_path_is_the_numpy_reference(scene_gbuffer, samples, seed):
    ts, gb = scene_gbuffer
    radius = 0.1 * ts.scale
    fast = tao.trace_ao(ts, gb, radius=radius, samples=samples, seed=seed)
    ref = tao.trace_ao(ts, gb, radius=radius, samples=samples, seed=seed, fast=False)
    assert_same_ao(fast, ref)
    covered = np.isfinite(ref.ao)
    assert covered.any()
    if samples > 1:  # the comparison is not trivial: partly occluded pixels exist
        assert np.any((ref.ao[covered] > 0) & (ref.ao[covered] < 1))


def test_ao_fast_path_chunking_and_mitsuba_scene_target(scene_gbuffer):
    ts, gb = scene_gbuffer
    radius = 0.05 * ts.scale
    ref = tao.trace_ao(ts, gb, radius=radius, samples=24, seed=2, fast=False)
    assert_same_ao(tao.trace_ao(ts, gb, radius=radius, samples=24, seed=2, chunk_rays=1000), ref)
    # a bare Mitsuba scene (extent from its bounding box) takes the fast path too
    extent = tao.scene_extent(ts.mi_scene)
    a = tao.trace_ao(ts.mi_scene, gb, radius=radius, samples=24, seed=2)
    b = tao.trace_ao(ts.mi_scene, gb, radius=radius, samples=24, seed=2, fast=False)
    assert_same_ao(a, b)
    assert extent > 0


# --------------------------------------------------------------------------- gbuffer
GB_SCENES = ["spot_box_sphere.xml", "long_view.xml", "thin_touching.xml", "room_point.xml", "hard/far_origin_1e5.xml",
             "hard/edge_on.xml", "hard/grazing.xml", "hard/extreme_depth.xml", "hard/degenerate.xml"]


def assert_same_gbuffer(a, b):
    np.testing.assert_array_equal(a.shape_id, b.shape_id)
    np.testing.assert_array_equal(a.depth, b.depth)
    np.testing.assert_array_equal(a.position, b.position)
    np.testing.assert_array_equal(a.normal, b.normal)


@pytest.mark.parametrize("name", GB_SCENES)
@pytest.mark.parametrize("size", [(97, 61), (320, 240)])
def test_gbuffer_fast_path_is_the_numpy_reference(name, size):
    from shadowcheck.truth import fast

    scene = load_scene(str(SCENES / name))
    with TruthScene(scene) as ts:
        for k in range(len(scene.views)):
            view = scene.view(k).resized(*size)
            if view.kind != "perspective":
                continue
            assert fast._pick_ray_form(ts, view) is not None  # Dr.Jit makes numpy's rays bit for bit
            assert_same_gbuffer(ts.gbuffer(view), ts._gbuffer_numpy(view))


def test_camera_rows_are_rows_of_the_image():
    from shadowcheck.model import camera

    view = load_scene(str(SCENES / "spot_box_sphere.xml")).view(0).resized(64, 48)
    full = camera.primary_rays(view)
    rows = np.array([0, 17, 47])
    part = camera.primary_rays(view, rows)
    for a, b in zip(full, part):
        np.testing.assert_array_equal(a[rows], b)


def test_small_axis_helpers_are_numpys_reductions_bit_for_bit():
    from shadowcheck.lights.base import norm3
    from shadowcheck.truth.trace import _absmax3

    rng = np.random.default_rng(0)
    x = rng.standard_normal((200_000, 3)) * rng.random((200_000, 1)) * 10.0 ** rng.integers(-8, 8, (200_000, 1))
    x[:5] = [[0, 0, 0], [-0.0, 1, -1], [np.inf, 1, 2], [np.nan, 1, 2], [1e300, 1e300, 1e-300]]
    for a in (x, x[::3], np.ascontiguousarray(x[:, ::-1])):
        np.testing.assert_array_equal(_absmax3(a), np.abs(a).max(axis=-1))
        np.testing.assert_array_equal(norm3(a), np.linalg.norm(a, axis=-1))
    image = x[: 400 * 500].reshape(400, 500, 3)  # images too (the metrics' light vectors)
    np.testing.assert_array_equal(norm3(image), np.linalg.norm(image, axis=-1))


# --------------------------------------------------------------------------- every bundled scene
# scenes/real/common/parts.xml is an include fragment (no sensor); the corpus scenes that
# need Mitsuba's -D / -a get them as their own tests do (tests/truth/test_real_scenes.py).
FRAGMENTS = {"real/common/parts.xml"}
SCENE_PARAMS = {"real/params_spp_res.xml": {"defines": ["res=64"]},
                "real/curves.xml": {"search_path": [str(SCENES / "real" / "common")]},
                "real/include_ref.xml": {"search_path": [str(SCENES / "real" / "common")]}}
ALL_SCENES = sorted(n for n in (str(p.relative_to(SCENES)) for p in SCENES.rglob("*.xml")) if n not in FRAGMENTS)


@pytest.mark.parametrize("name", ALL_SCENES)
def test_fast_passes_are_the_numpy_references_on_every_bundled_scene(name, monkeypatch):
    """G-buffer (depth, positions, normals, shape ids) and every hard light's states and
    occluder distances, the Dr.Jit passes against the numpy references, bit for bit:
    once in one chunk, once in chunks smaller than a row pair (chunk seams inside the
    spike test's and the neighbour test's windows)."""
    from shadowcheck.model.scene_params import from_cli

    scene = load_scene(str(SCENES / name), params=from_cli(**SCENE_PARAMS.get(name, {})))
    with TruthScene(scene) as ts:
        ref, _, _ = assert_fast_passes_are_the_references(ts, scene.view(0).resized(96, 61), (256, 333), monkeypatch)
        assert ref.covered.any()


def assert_fast_passes_are_the_references(ts, view, small_chunks, monkeypatch):
    """The G-buffer (perspective views) and every hard light's states and occluder distances
    of the Dr.Jit passes against the numpy references, bit for bit, in one chunk and in
    `small_chunks` (G-buffer, light pixels). Returns the reference G-buffer, hard lights
    and their reference truths."""
    from shadowcheck.truth import fast, fast_light

    ref = ts._gbuffer_numpy(view)
    hard = [li for li in ts.scene.lights if li.kind != "area"]
    refs = [ts._light_numpy(ref, li) for li in hard]
    for gb_chunk, light_chunk in ((1 << 20, 1 << 20), small_chunks):
        monkeypatch.setattr(fast, "CHUNK_PIXELS", gb_chunk)
        monkeypatch.setattr(fast_light, "CHUNK_PIXELS", light_chunk)
        if view.kind == "perspective":
            assert_same_gbuffer(ts.gbuffer(view), ref)
        for li, lt in zip(hard, refs):
            got = ts.light(ref, li)
            np.testing.assert_array_equal(got.state, lt.state)
            np.testing.assert_array_equal(got.occluder_distance, lt.occluder_distance)
    return ref, hard, refs


@pytest.mark.parametrize("name", ["fence.xml", "gltf_mask_fence.glb"])
def test_fast_passes_see_through_cutouts_as_the_references_do(name, monkeypatch):
    """Scenes with cut-out surfaces (a textured mask BSDF, a glTF alphaMode MASK): the
    Dr.Jit passes trace every first layer and hand the rays that meet a cut-out triangle
    to the reference's loop through the holes; the answer is the references' bit for bit,
    in one chunk and in small chunks, and the holes matter (the view and the shadows
    differ from the same scene traced opaque)."""
    scene = load_scene(str(SCENES / name))
    with TruthScene(scene) as ts:
        assert ts.cutouts is not None
        view = scene.view(0).resized(160, 120)
        ref, hard, refs = assert_fast_passes_are_the_references(ts, view, (1024, 777), monkeypatch)
        cutouts, ts.cutouts = ts.cutouts, None  # the same scene, every surface opaque
        try:
            opaque = ts._gbuffer_numpy(view)
            opaque_light = ts._light_numpy(ref, hard[0])
        finally:
            ts.cutouts = cutouts
        assert (opaque.shape_id != ref.shape_id).sum() > 100  # the camera sees through holes
        assert (opaque_light.state != refs[0].state).sum() > 100  # and so does the light


@pytest.mark.parametrize("name", ["fence.xml", "gltf_mask_fence.glb"])
def test_ao_fast_path_sees_through_cutouts_as_the_reference_does(name):
    """AO of scenes with cut-outs: the kernel traces each ray's closest hit and sets aside
    the rays whose hit lies on a cut-out triangle, which go through the holes after their
    chunk; the AO and stderr are the numpy reference's bit for bit (several sample counts,
    small chunks), and the holes matter (the same scene traced opaque differs)."""
    scene = load_scene(str(SCENES / name))
    with TruthScene(scene) as ts:
        gb = ts.gbuffer(scene.view(0).resized(96, 72))
        radius = 0.3 * ts.scale
        for samples, seed, chunk in ((64, 0, tao.AO_CHUNK_RAYS), (13, 4, tao.AO_CHUNK_RAYS), (24, 2, 1000)):
            fast = tao.trace_ao(ts, gb, radius=radius, samples=samples, seed=seed, chunk_rays=chunk)
            ref = tao.trace_ao(ts, gb, radius=radius, samples=samples, seed=seed, chunk_rays=chunk, fast=False)
            assert_same_ao(fast, ref)
        cutouts, ts.cutouts = ts.cutouts, None  # every surface opaque: the Dr.Jit path with ray_test
        try:
            opaque = tao.trace_ao(ts, gb, radius=radius, samples=64, seed=0)
        finally:
            ts.cutouts = cutouts
        seen_through = np.isfinite(ref.ao) & (opaque.ao != tao.trace_ao(ts, gb, radius=radius, samples=64, seed=0).ao)
        assert seen_through.sum() > 100


def test_films_larger_than_a_wavefront_take_the_fast_path(monkeypatch):
    """Films of more pixels than the reference's MAX_WAVEFRONT (2^24: an 8K film has 33 M)
    run in the kernels too, chunk by chunk, with the answer of the reference, which traces
    them in batches of MAX_WAVEFRONT rays (here 2^12, chunks of 2^10: aligned as 2^24 and
    2^20 are)."""
    from shadowcheck.truth import fast, trace

    monkeypatch.setattr(trace, "MAX_WAVEFRONT", 1 << 12)
    monkeypatch.setattr(fast, "CHUNK_PIXELS", 1 << 10)
    called = []
    real = fast.gbuffer
    monkeypatch.setattr(fast, "gbuffer", lambda ts, view: called.append(1) or real(ts, view))
    scene = load_scene(str(SCENES / "spot_box_sphere.xml"))
    with TruthScene(scene) as ts:
        view = scene.view(0).resized(120, 90)  # 10,800 pixels: three wavefronts
        got = ts.gbuffer(view)
        assert called
        assert_same_gbuffer(got, ts._gbuffer_numpy(view))


def test_light_fast_path_takes_float64_gbuffers_to_the_reference():
    """A G-buffer in float64 (not what GBuffer promises, but a caller may build one) is
    answered by the numpy reference on its float64 values, not rounded to float32."""
    from shadowcheck.model.buffers import GBuffer

    scene = load_scene(str(SCENES / "spot_box_sphere.xml"))
    with TruthScene(scene) as ts:
        gb = ts.gbuffer(scene.view(0).resized(48, 36))
        nudged = gb.position.astype(np.float64) * (1.0 + 1e-9)  # values no float32 holds
        g64 = GBuffer(depth=gb.depth, position=nudged, normal=gb.normal.astype(np.float64), shape_id=gb.shape_id)
        got, ref = ts.light(g64, scene.light(0)), ts._light_numpy(g64, scene.light(0))
        np.testing.assert_array_equal(got.state, ref.state)
        np.testing.assert_array_equal(got.occluder_distance, ref.occluder_distance)
        assert (got.state == 4).any()  # shadowed pixels exist: the comparison is not trivial


@pytest.mark.parametrize("samples,seed", [(13, 4), (1030, 1)])
def test_ao_fast_path_with_replicates_of_unequal_sizes(samples, seed):
    """The kernel's lanes loop over their own replicate's M_k rays: 13 = 2+2+2+2+2+1+1+1
    and 1030 = 6 x 129 + 2 x 128 samples give the numpy reference's answer."""
    scene = load_scene(str(SCENES / "ao_crease.xml"))
    with TruthScene(scene) as ts:
        gb = ts.gbuffer(scene.view(0).resized(24, 18))
        assert tao.replicate_sizes(samples)[0] != tao.replicate_sizes(samples)[-1]
        radius = 0.2 * ts.scale
        fast = tao.trace_ao(ts, gb, radius=radius, samples=samples, seed=seed, chunk_rays=50_000)
        ref = tao.trace_ao(ts, gb, radius=radius, samples=samples, seed=seed, fast=False)
        assert_same_ao(fast, ref)
        covered = np.isfinite(ref.ao)
        assert np.any((ref.ao[covered] > 0) & (ref.ao[covered] < 1))


def test_ao_covered_pixels_and_row_sums_are_the_references():
    """`_covered_pixels` (no nan_to_num pass) against the code it replaces: normals that
    are unit, short (|n| = 0.5 exactly, just above), zero, partly nan or inf, positions
    with nan or inf; `_ordered_sum` of the columns against numpy's row sum (replicate
    means of counts over M_k and random numbers of mixed magnitude), K = 2..8."""
    from shadowcheck.model.buffers import GBuffer

    rng = np.random.default_rng(5)
    h, w = 40, 30
    n = rng.normal(size=(h, w, 3)).astype(np.float32)
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    flat = n.reshape(-1, 3)
    flat[0:50] *= rng.uniform(0.3, 0.7, (50, 1)).astype(np.float32)  # both sides of |n| = 0.5
    flat[50] = (0.5, 0.0, 0.0)
    flat[51] = (np.nextafter(np.float32(0.5), np.float32(1)), 0.0, 0.0)
    flat[52] = 0.0
    flat[53] = (np.nan, 0.9, 0.1)  # nan_to_num keeps |(0, 0.9, 0.1)| > 0.5
    flat[54] = (np.nan, 0.1, 0.1)
    flat[55] = (np.inf, 0.0, 0.0)
    flat[56] = (-np.inf, np.nan, 0.0)
    pos = rng.normal(size=(h, w, 3)).astype(np.float32)
    pos.reshape(-1, 3)[60] = (np.nan, 0, 0)
    pos.reshape(-1, 3)[61] = (0, np.inf, 0)
    sid = np.where(rng.uniform(size=(h, w)) < 0.9, 0, -1).astype(np.int32)
    sid.reshape(-1)[:62] = 0
    gb = GBuffer(depth=np.ones((h, w), np.float32), position=pos, normal=n, shape_id=sid)
    with np.errstate(over="ignore"):
        ref = tao._covered_pixels_reference(gb)
    np.testing.assert_array_equal(tao._covered_pixels(gb), ref)
    assert 53 in ref and 55 in ref and 51 in ref and 50 not in ref and 54 not in ref and 60 not in ref
    for k in range(2, 9):
        m = np.arange(k) % 3 + 5.0
        for means in (rng.integers(0, 6, (997, k)) / m, rng.uniform(size=(501, k)) * 10.0 ** rng.integers(-8, 9, (501, k))):
            np.testing.assert_array_equal(tao._ordered_sum([means[:, i] for i in range(k)]),
                                          np.add.reduce(means, axis=1))


def test_ao_kernel_replicate_stats_are_numpys_mean_and_std():
    """The kernel's statistics (`_replicate_stats_dr`) against the numpy reference's
    means = counts / M_k, means.mean(axis=1) and means.std(axis=1, ddof=1) / sqrt(K),
    rounded to float32, for K = 2..8 replicates of unequal sizes."""
    from shadowcheck.truth import variant

    mi = variant.mitsuba()
    rng = np.random.default_rng(8)
    for samples in (2, 3, 5, 8, 13, 64, 300, 1031):
        sizes = tao.replicate_sizes(samples)
        k = len(sizes)
        counts = np.stack([rng.integers(0, m + 1, 4001) for m in sizes], 1)
        ao, se = tao._replicate_stats_dr(mi, mi.UInt32(counts.reshape(-1).astype(np.uint32)), sizes, len(counts))
        means = counts.astype(np.float64) / np.asarray(sizes, np.float64)
        np.testing.assert_array_equal(ao.numpy(), means.mean(axis=1).astype(np.float32))
        np.testing.assert_array_equal(se.numpy(), (means.std(axis=1, ddof=1) / np.sqrt(k)).astype(np.float32))
