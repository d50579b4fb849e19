"""Shared fixtures. This is the one place that creates GL contexts for the tests.

`gl_session`: one headless context for the whole session (context creation and
shader JIT are slow on llvmpipe). `gl`: the same context for one test, asserting
that there is no GL error before and after the test and that the test released
every GL object it created (through the raster package's owners).
"""

from __future__ import annotations

import pytest


@pytest.fixture(scope="session")
def gl_session():
    from shadowcheck.raster.context import gl_context

    with gl_context() as gl:
        yield gl


@pytest.fixture
def gl(gl_session):
    assert gl_session.ctx.error == "GL_NO_ERROR", "GL error left over before the test"
    before = {id(obj) for obj in gl_session.live()}
    yield gl_session
    assert gl_session.ctx.error == "GL_NO_ERROR", "the test left a GL error"
    leaked = [obj for obj in gl_session.live() if id(obj) not in before]
    assert not leaked, f"GL objects not released: {leaked}"


@pytest.fixture(autouse=True)
def _bundled_store_untouched():
    """No test writes into the project's own reference store (reference/): a test's
    truth goes to its tmp_path (`--reference`), or it would leave stray entries that a
    later `check` or a commit picks up."""
    from pathlib import Path

    store = Path(__file__).resolve().parent.parent / "reference"
    before = set(store.iterdir()) if store.is_dir() else set()
    yield
    after = set(store.iterdir()) if store.is_dir() else set()
    new = sorted(p.name for p in after - before)
    assert not new, f"the test wrote into the bundled reference store: {new}"
