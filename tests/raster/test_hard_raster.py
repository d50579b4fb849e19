"""The raster math holds on the hard cases (scenes/hard/, docs/hard-cases.md).

For every hard-case scene, every light and every shadow-map method of
`shadowcheck.catalogue.ShadowConfig`'s `--method` choices (a point light always uses a cube map, so it
runs once; a spot light has no cascades, so the pssm methods must refuse it with
a one-line InputError): every light matrix is finite, every per-pixel field of
the raster is finite where it evaluated a pixel, and the misclassified fraction
stays within the bound measured for the scene. Depth-precision trouble (near
0.01 / far 1e5, lights touching surfaces) shows up as measured error, not as a
crash or a NaN.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest


from shadowcheck.catalogue import ShadowConfig
from shadowcheck.errors import InputError
from shadowcheck.metrics.shadow import shadow_metrics
from shadowcheck.shadowmaps.methods import methods_for

HARD = Path(__file__).resolve().parents[2] / "scenes" / "hard"
W, H, RESOLUTION = 128, 96, 512

#: Lights of each hard-case scene, by kind (file order).
LIGHTS = {
    "grazing": ["directional"] * 4 + ["spot", "point"],
    "light_parallel_view": ["directional", "directional", "spot"],
    "light_behind_camera": ["directional", "spot", "point"],
    "extreme_depth": ["directional", "point"],
    "far_origin_1e4": ["spot", "directional"],
    "far_origin_1e5": ["spot", "directional"],
    "thin_walls": ["spot", "directional"],
    "coplanar": ["spot", "directional"],
    "point_light_touching": ["point", "point"],
    "degenerate": ["spot", "directional"],
    "edge_on": ["directional", "directional"],
}

#: Largest misclassified fraction per scene over its lights and methods, at 128x96
#: with 512-texel maps and the default biases. Measured on llvmpipe (2-core CPU):
#: the worst case of each scene in brackets; the bound is about twice that plus
#: 0.002 (a dozen pixels), so that a real regression fails and noise does not.
MAX_MISCLASSIFIED = {
    "grazing": 0.002,  # [0: the default slope bias removes all acne, even at 89.9 deg]
    "light_parallel_view": 0.004,  # [0.0011, the headlight spot]
    "light_behind_camera": 0.003,  # [0.0007]
    "extreme_depth": 0.008,  # [0.0026: the 30 cm box's shadow is lost (peter-panning)]
    "far_origin_1e4": 0.006,  # [0.0021]
    "far_origin_1e5": 0.006,  # [0.0021, the same pixels as 1e4]
    "thin_walls": 0.02,  # [0.0090: light leaks through the 5 mm wall's foot]
    "coplanar": 0.005,  # [0.0015]
    "point_light_touching": 0.08,  # [0.0364: the lamp 1 mm above the ground, peter-panning]
    "degenerate": 0.006,  # [0.0020]
    "edge_on": 0.022,  # [0.0100, uniform]
}
#: What every method achieves on extreme_depth (near 0.01, far 1e5; measured below
#: 0.0026 for all methods). LiSPSM used to put most of the ground in acne there
#: (0.31 lispsm, 0.50 lispsm-pssm, before the raster's float64 pre-clipping).
EXTREME_DEPTH_TARGET = 0.01

FIELDS = ("visibility", "receiver_depth", "occluder_depth", "bias", "depth_per_world", "bias_world", "texel_world")


def cases():
    for scene, kinds in LIGHTS.items():
        for j, kind in enumerate(kinds):
            # the map methods only: shadow-volume draws no maps (tests/raster/test_shadow_volumes.py
            # runs it on this suite against the truth)
            for method in (["cube"] if kind == "point" else methods_for(kind)):
                yield pytest.param(scene, j, method, id=f"{scene}-{j}-{kind}-{method}")


_truth_cache: dict = {}


def scene_and_truth(name: str):
    """The scene, its view at W x H and the truth of every light (computed once)."""
    if name not in _truth_cache:
        from shadowcheck.truth import TruthScene, load_scene

        sc = load_scene(str(HARD / f"{name}.xml"))
        view = sc.view(0).resized(W, H)
        with TruthScene(sc) as ts:
            gb = ts.gbuffer(view)
            lights = {li.index: ts.light(gb, li) for li in sc.lights}
        _truth_cache[name] = (sc, view, gb, lights)
    return _truth_cache[name]


def test_light_table_matches_the_scenes():
    assert sorted(LIGHTS) == sorted(p.stem for p in HARD.glob("*.xml"))
    for name, kinds in LIGHTS.items():
        sc = scene_and_truth(name)[0]
        assert [li.kind for li in sc.lights] == kinds, name


def cascaded(method: str) -> bool:
    """The cascade methods (directional lights only): PSSM and SDSM, with or without LiSPSM."""
    return "pssm" in method or "sdsm" in method


@pytest.mark.parametrize("name, j, method", list(cases()))
def test_finite_matrices_and_images_and_bounded_error(gl, name, j, method):
    from shadowcheck.raster.gbuffer import RasterScene
    from shadowcheck.raster.shadows import ShadowRenderer

    sc, view, truth_gb, truths = scene_and_truth(name)
    light = sc.light(j)
    config = ShadowConfig(method="uniform" if method == "cube" else method, resolution=RESOLUTION)
    with RasterScene(gl, sc) as rs:
        if light.kind == "spot" and cascaded(method):
            with pytest.raises(InputError, match="directional"):
                ShadowRenderer(rs).maps(view, light, config)
            return
        spaces = ShadowRenderer(rs).maps(view, light, config).spaces
        raster = rs.shadow(view, light, config)
    assert len(spaces) == (6 if light.kind == "point" else config.cascades if cascaded(method) else 1)
    for k, s in enumerate(spaces):
        for what in ("view", "proj", "texture_matrix"):
            assert np.isfinite(getattr(s, what)).all(), f"map {k}: {what} not finite"
        assert np.isfinite([s.near, s.far]).all() and s.far > s.near, f"map {k}: near {s.near}, far {s.far}"
    ev = np.isfinite(raster.visibility)
    assert ev.sum() > 0.5 * ((truths[j].state == 3) | (truths[j].state == 4)).sum(), "the raster evaluates the lit scene"
    assert (raster.visibility[ev] >= 0).all() and (raster.visibility[ev] <= 1).all()
    for field in FIELDS:
        values = getattr(raster, field)[ev]
        assert np.isfinite(values).all(), f"{field}: {np.count_nonzero(~np.isfinite(values))} non-finite values"
    assert np.isfinite(raster.texel[ev]).all()
    assert (raster.map_index[ev] >= 0).all() and (raster.map_index[ev] < len(spaces)).all()

    metrics, _ = shadow_metrics(truth_gb, truths[j], raster, light)
    assert all(np.isfinite(metrics[k]) for k in ("misclassified_fraction", "ssim", "visibility_mae"))
    bound = MAX_MISCLASSIFIED[name]
    assert metrics["misclassified_fraction"] <= bound, (
        f"{name} light {j} {method}: misclassified {metrics['misclassified_fraction']:.4f} > {bound} "
        f"(acne {metrics['acne']}, peter-panning {metrics['peter_panning']}, aliasing {metrics['aliasing']})"
    )


@pytest.mark.parametrize("method", ["lispsm", "lispsm-pssm"])
def test_lispsm_handles_the_extreme_depth_range(gl, method):
    """Regression: LiSPSM's warp over f/n = 1e7 once left 31-50 % of the pixels in acne."""
    from shadowcheck.raster.gbuffer import RasterScene

    sc, view, truth_gb, truths = scene_and_truth("extreme_depth")
    with RasterScene(gl, sc) as rs:
        raster = rs.shadow(view, sc.light(0), ShadowConfig(method=method, resolution=RESOLUTION))
    metrics, _ = shadow_metrics(truth_gb, truths[0], raster, sc.light(0))
    assert metrics["acne"] <= 0.001 * metrics["evaluated_pixels"]
    assert metrics["misclassified_fraction"] <= EXTREME_DEPTH_TARGET
