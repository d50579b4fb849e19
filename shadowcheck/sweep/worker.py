"""The worker side of a sweep: tasks that run in this process, in spawned worker
processes or on Dask workers, and the per-thread state they keep (scenes, one GL
context, which warm-ups ran). Tasks are top-level functions of picklable dicts
(`Run.payload`); they never write results (the driver does).
"""

from __future__ import annotations

import contextlib
import threading

from shadowcheck.pipeline.reference_store import ReferenceStore
from shadowcheck.pipeline.shadow import select
from shadowcheck.sweep.run_kinds import _resolve
from shadowcheck.sweep.runs import DEFAULT_LOADER, load_with_params, payload_params, scene_cache_key

_local = threading.local()


def _state():
    if not hasattr(_local, "scenes"):
        _local.scenes = {}
        _local.gl = None
        _local.stack = None
        _local.warmed = set()
    return _local


def _worker_scene(payload):
    st = _state()
    params = payload_params(payload)
    key = (payload["scene_path"], payload["scene"], payload["loader"], params.key())
    scene = st.scenes.get(key)
    if scene is None:
        scene = load_with_params(_resolve(payload["loader"]), payload["scene_path"], payload["scene"], params)
        st.scenes[key] = scene
    if scene.content_hash != payload["scene_hash"]:
        raise RuntimeError(f"{payload['scene']}: the scene changed while the sweep ran (content hash differs)")
    return scene


def prime_worker_scenes(plan, loader: str = DEFAULT_LOADER) -> None:
    """Give this thread's worker cache the scenes the driver loaded (inline runs)."""
    st = _state()
    for entry in plan.sweep.scenes:
        scene = plan.scenes.get(scene_cache_key(entry))
        if scene is not None:
            st.scenes[(entry.path, entry.label, loader, entry.params.key())] = scene


def _worker_gl():
    """This thread's GL context (one per worker process/thread, made on first use)."""
    st = _state()
    if st.gl is None:
        from shadowcheck.raster.context import gl_context  # moderngl

        stack = contextlib.ExitStack()
        st.gl = stack.enter_context(gl_context())
        st.stack = stack
    return st.gl


def release_worker_state() -> None:
    """Release this thread's GL context and scene cache (the inline executor's close)."""
    st = _state()
    if st.stack is not None:
        st.stack.close()
    st.gl = st.stack = None
    st.scenes.clear()
    st.warmed.clear()


def _select(payload):
    scene = _worker_scene(payload)
    view, light = select(scene, payload["sensor"], payload["light"], payload["width"], payload["height"])
    return scene, view, light


def truth_task(payload: dict) -> dict:
    """Compute (or find) the truth entry of one run in the store."""
    kind = _resolve(payload["kind_ref"])
    scene, view, light = _select(payload)
    info = kind.truth(scene, view, light, payload["config"], ReferenceStore(payload["store"]))
    if info.key != payload["truth_key"]:
        raise RuntimeError(f"truth key mismatch ({info.key} != {payload['truth_key']})")
    return {"key": info.key, "cached": info.cached, "seconds": info.seconds, "warning": info.warning}


def run_task(payload: dict) -> dict:
    """One run: its record and output files (`RunKind.run`), computed on a worker."""
    kind = _resolve(payload["kind_ref"])
    scene, view, light = _select(payload)
    gl = _worker_gl() if getattr(kind, "needs_gl", True) else None
    warm_key = kind.warmup_key(payload) if hasattr(kind, "warmup_key") else None
    st = _state()
    if warm_key is not None and (payload["kind"], warm_key) not in st.warmed:
        kind.warmup(scene, view, light, payload["config"], gl)
        st.warmed.add((payload["kind"], warm_key))
    record, files, warning = kind.run(scene, payload["sensor"], view, light, payload["config"],
                                      ReferenceStore(payload["store"]), gl, images=payload.get("images", True))
    return {"record": record, "files": files, "warning": warning}
