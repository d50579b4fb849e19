"""The one metric table (`shadowcheck.metrics.names`) against real runs of each kind and docs/metrics.md."""

from __future__ import annotations

from pathlib import Path

import pytest

from shadowcheck.metrics import names

ROOT = Path(__file__).resolve().parents[2]
SIZE = (32, 24)  # the smallest film that still has lit, shadowed and edge pixels in the bundled scenes


@pytest.fixture(scope="module")
def real_records(gl_session):
    """One real record of each kind: a shadow run (spot light) and an AO run, tiny, traced without a store."""
    from shadowcheck.model.options import AOTruthConfig, SSAOConfig
    from shadowcheck.catalogue import ShadowConfig
    from shadowcheck.pipeline.ao import run_ao
    from shadowcheck.pipeline.shadow import run_shadow, select
    from shadowcheck.truth.loader import load_scene

    spot = load_scene(str(ROOT / "scenes" / "spot_box_sphere.xml"))
    view, light = select(spot, 0, 0, *SIZE)
    shadow = run_shadow(spot, view, light, ShadowConfig(resolution=256), sensor=0, store=None, gl=gl_session)
    crease = load_scene(str(ROOT / "scenes" / "ao_crease.xml"))
    view, _ = select(crease, 0, None, *SIZE)
    ao = run_ao(crease, view, SSAOConfig(radius=0.5, samples=8), AOTruthConfig(radius=0.5, samples=4), sensor=0,
                store=None, gl=gl_session)
    return {"shadow": shadow.record, "ao": ao.record}


# Kinds whose records a pipeline run makes (pinned to real runs below). "soft" (metrics.soft, area lights)
# has no run of its own yet: it is pinned to the keys of `soft_metrics` itself; move it here once a run makes it.
RUN_KINDS = ("shadow", "ao")
FUNCTION_KINDS = ("soft",)
# "path" (compare --path) is pinned to the keys of a real path run in tests/pipeline/test_camera_path.py.
PINNED_ELSEWHERE = ("path", "volumes")  # volumes: a real shadow-volume run in tests/raster/test_shadow_volumes.py


def test_every_kind_is_pinned():
    assert set(RUN_KINDS) | set(FUNCTION_KINDS) | set(PINNED_ELSEWHERE) == set(names.KINDS)
    assert not set(RUN_KINDS) & set(FUNCTION_KINDS)


@pytest.mark.parametrize("kind", RUN_KINDS)
def test_table_covers_exactly_the_metrics_of_a_real_run(real_records, kind):
    """Every key of a real record's "metrics" is in the table for its kind, and nothing else is."""
    assert set(names.names(kind, dotted=False)) == set(real_records[kind]["metrics"])


def test_table_covers_exactly_the_soft_metrics():
    """The soft kind: exactly the keys `soft_metrics` returns, with and without a second truth, and
    no dotted names (nothing but its metrics exists yet)."""
    import numpy as np

    from shadowcheck.metrics.soft import soft_metrics

    v = np.clip((np.arange(32) + 0.5 - 6) / 20, 0, 1) * np.ones((16, 1))
    state = np.where(v <= 0, 4, np.where(v >= 1, 3, 5)).astype(np.uint8)
    args = (v, np.zeros_like(v), state, v)
    for b in (None, v):
        metrics, _ = soft_metrics(*args, mask=np.ones(v.shape, bool), truth_visibility_b=b)
        assert set(names.names("soft", dotted=False)) == set(metrics) == set(names.names("soft"))


@pytest.mark.parametrize("kind", RUN_KINDS)
def test_every_dotted_name_is_in_a_real_record(real_records, kind):
    record = real_records[kind]
    dotted = [n for n in names.names(kind) if "." in n]
    assert dotted and all(isinstance(names.value(record, n), (int, float)) for n in dotted), \
        {n: names.value(record, n) for n in dotted}
    other = next(k for k in names.KINDS if k != kind)
    only_other = [n for n in names.names(other) if "." in n and n not in names.names(kind)]
    assert all(names.value(record, n) is None for n in only_other)


def test_table_rows_are_well_formed():
    assert len(names.BY_NAME) == len(names.METRICS)  # no name twice
    for m in names.METRICS:
        assert m.direction in names.DIRECTIONS, m
        assert m.kinds and set(m.kinds) <= set(names.KINDS), m
        assert m.unit and m.description and "\n" not in m.description, m
        assert m.short


def test_docs_metrics_md_holds_the_generated_table():
    """docs/metrics.md is up to date (else run `python -m shadowcheck.metrics.names docs/metrics.md`)."""
    text = (ROOT / "docs" / "metrics.md").read_text()
    assert names.render_doc(text) == text
    for m in names.METRICS:
        assert f"| `{m.name}` |" in text
