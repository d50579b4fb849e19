"""The vertical slice end to end: bundled scenes through truth, raster and metrics."""

from pathlib import Path

import numpy as np
import pytest

from shadowcheck.pipeline import shadow as compare
from shadowcheck.catalogue import ShadowConfig
from shadowcheck.metrics.alignment import alignment
from shadowcheck.raster.gbuffer import RasterScene
from shadowcheck.truth.loader import load_scene
from shadowcheck.truth.trace import TruthScene

ROOT = Path(__file__).resolve().parents[2]
BUNDLED = sorted(p for pattern in ("*.xml", "*.gltf", "*.glb") for p in (ROOT / "scenes").glob(pattern))
ALIGN_MIN_AGREEMENT = 0.999  # design invariant 2: shape ids agree on >= 99.9% of pixels
ALIGN_DEPTH_REL = 1e-4  # ... and depth to 1e-4 relative where they agree
SIZE = (256, 192)


@pytest.mark.parametrize("path", BUNDLED, ids=lambda p: p.stem)
def test_alignment_on_every_bundled_scene(path, gl):
    scene = load_scene(path)
    view = scene.views[0].resized(*SIZE)
    with TruthScene(scene) as ts:
        truth_gb = ts.gbuffer(view)
    with RasterScene(gl, scene) as rs:
        raster_gb = rs.gbuffer(view)
    al = alignment(truth_gb, raster_gb)
    assert 1.0 - al["mismatch_fraction"] >= ALIGN_MIN_AGREEMENT, al
    assert al["depth_rel_error_max"] <= ALIGN_DEPTH_REL, al
    assert truth_gb.covered.mean() > 0.2  # the view actually shows the scene


@pytest.mark.parametrize("scene_name", ["spot_box_sphere", "sun_box_sphere"])
def test_misclassification_falls_with_resolution(scene_name, gl):
    scene = load_scene(ROOT / "scenes" / f"{scene_name}.xml")
    view, light = compare.select(scene, 0, 0, *SIZE)
    truth_gb, truth_light, _ = compare.shadow_truth(scene, view, light, store=None)
    fractions = []
    for res in (256, 512, 1024, 2048, 4096):
        raster = compare.shadow_raster(scene, view, light, ShadowConfig(resolution=res), gl)
        record, _ = compare.result_record(scene, 0, view, light, ShadowConfig(resolution=res), truth_gb, truth_light,
                                          raster, compare.TruthInfo(False, 0.0, ""))
        fractions.append(record["metrics"]["misclassified_fraction"])
    # Falls overall by a large factor, and never rises by more than a few boundary pixels per step.
    assert fractions[-1] < fractions[0] / 4, fractions
    evaluated = record["metrics"]["evaluated_pixels"]
    for lo, hi in zip(fractions[1:], fractions[:-1]):
        assert lo <= hi + 5 / evaluated, fractions


def test_record_is_reproducible(gl):
    scene = load_scene(ROOT / "scenes" / "thin_touching.xml")
    view, light = compare.select(scene, 0, 0, 128, 96)
    results = []
    for _ in range(2):
        truth_gb, truth_light, info = compare.shadow_truth(scene, view, light, store=None)
        raster = compare.shadow_raster(scene, view, light, ShadowConfig(resolution=512), gl)
        record, images = compare.result_record(scene, 0, view, light, ShadowConfig(), truth_gb, truth_light, raster, info)
        results.append((record["metrics"], images["classes"]))
    assert results[0][0] == results[1][0]
    assert np.array_equal(results[0][1], results[1][1])
