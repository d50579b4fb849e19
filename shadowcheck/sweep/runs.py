"""One planned run of a sweep, as plain data (everything a worker needs), and its deterministic id."""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass

from shadowcheck.model.scene_params import NO_PARAMS, SceneParams

DEFAULT_LOADER = "shadowcheck.truth.loader:load_scene"


@dataclass(frozen=True)
class Run:
    """One planned run: everything a worker needs, as plain data."""

    run_id: str
    kind: str
    scene: str  # label (rows, commands)
    scene_path: str  # absolute
    scene_hash: str
    sensor: int
    light: int | None
    width: int
    height: int
    config: dict
    truth_key: str
    params: SceneParams = NO_PARAMS  # the scene's -D values and -a folders

    def payload(self, store_root: str, loader: str, kind_ref: str) -> dict:
        return {"run_id": self.run_id, "kind": self.kind, "kind_ref": kind_ref, "scene": self.scene,
                "scene_path": self.scene_path, "scene_hash": self.scene_hash, "sensor": self.sensor,
                "light": self.light, "width": self.width, "height": self.height, "config": self.config,
                "truth_key": self.truth_key, "store": store_root, "loader": loader,
                "scene_defines": [list(d) for d in self.params.defines],
                "scene_search_path": list(self.params.search_path)}


def payload_params(payload: dict) -> SceneParams:
    """The SceneParams a task payload carries (`Run.payload`)."""
    return SceneParams(tuple(tuple(d) for d in payload.get("scene_defines", ())),
                       tuple(payload.get("scene_search_path", ())))


def scene_cache_key(entry) -> tuple:
    """How a sweep's loaded scenes are keyed: one file with other -D values is another scene."""
    return (entry.path, entry.params.key())


def load_with_params(load, path: str, label: str, params: SceneParams):
    """Call a sweep loader ("module:function"), with params only when there are any (a custom
    loader of the old signature keeps working for scenes without -D / -a)."""
    return load(path, name=label, params=params) if params else load(path, name=label)


def run_id(kind: str, scene_path: str, scene_hash: str, sensor: int, light, width: int, height: int,
           config: dict) -> str:
    """Deterministic id of a run from its parameters: the scene's file name and
    content hash (not its folder, so the id does not depend on the working
    directory), view, light, film size and the full configuration."""
    blob = json.dumps({"kind": kind, "scene": os.path.basename(scene_path), "scene_hash": scene_hash,
                       "sensor": sensor, "light": light, "width": width, "height": height, "config": config},
                      sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(blob.encode()).hexdigest()[:16]
