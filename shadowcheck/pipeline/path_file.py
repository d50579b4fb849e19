"""Camera path files: TOML -> `CameraPath` (frames, keyframes), validated, and the
per-frame views of a scene's sensor (numpy only).

```toml
frames = 16                       # N >= 1 frames: frame 0 is the first keyframe, frame N-1 the last
[[keyframe]]
origin = [0.0, 1.5, 0.0]          # eye, in the scene file's world coordinates
target = [0.0, 0.0, -6.0]
up = [0.0, 1.0, 0.0]
fov = 60.0                        # optional: horizontal field of view in degrees (default: the sensor's)
frame = 0                         # optional: where this keyframe sits (default: evenly spread)
[[keyframe]]
origin = [0.5, 1.5, 0.0]
target = [0.5, 0.0, -6.0]
up = [0.0, 1.0, 0.0]
```

Between two keyframes origin, target, up and fov are interpolated linearly over the
frames; keyframes without `frame` are spread evenly between their neighbours that give
one (the first keyframe defaults to frame 0, the last to frame N - 1). Film size,
principal point and clip planes are the sensor's (`--sensor`, `--width/--height`).
Every error is an InputError naming the file and the field.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from shadowcheck.errors import InputError
from shadowcheck.files import display_path
from shadowcheck.model.camera import mitsuba_look_at
from shadowcheck.model.scene import Scene, View
from shadowcheck.toml_input import read_toml

#: Most frames one path may have (every frame is a truth entry and a raster).
MAX_PATH_FRAMES = 100_000
TOP_LEVEL_KEYS = ("frames", "keyframe")
KEYFRAME_KEYS = ("origin", "target", "up", "fov", "frame")


@dataclass(frozen=True)
class Keyframe:
    origin: tuple[float, float, float]
    target: tuple[float, float, float]
    up: tuple[float, float, float]
    fov: float | None = None
    frame: int | None = None


@dataclass(frozen=True)
class CameraPath:
    """path: the file (as the user named it); frames: N; keyframes: in file order;
    at: the frame of each keyframe (strictly increasing, at[0] = 0, at[-1] = N - 1)."""

    path: str
    frames: int
    keyframes: tuple[Keyframe, ...]
    at: tuple[int, ...]

    def camera(self, frame: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, float | None]:
        """(origin, target, up, fov or None) of one frame, world coordinates, float64."""
        at = self.at
        if len(at) == 1 or frame <= at[0]:
            i, s = 0, 0.0
        else:
            i = min(int(np.searchsorted(at, frame, side="right")) - 1, len(at) - 2)
            s = (frame - at[i]) / (at[i + 1] - at[i])
        a, b = self.keyframes[i], self.keyframes[min(i + 1, len(at) - 1)]

        def lerp(x, y):
            return (1.0 - s) * np.asarray(x, np.float64) + s * np.asarray(y, np.float64)

        fov = None
        if a.fov is not None or b.fov is not None:
            fa = a.fov if a.fov is not None else b.fov
            fb = b.fov if b.fov is not None else a.fov
            fov = float((1.0 - s) * fa + s * fb)
        return lerp(a.origin, b.origin), lerp(a.target, b.target), lerp(a.up, b.up), fov

    def views(self, scene: Scene, base: View) -> list[View]:
        """The view of every frame: `base` (the sensor, resized) with the frame's camera
        (world coordinates moved into the scene frame) and field of view."""
        if base.kind != "perspective":
            raise InputError(f"{self.path}: a camera path needs a perspective sensor ({base.name} is {base.kind})")
        shift = np.asarray(scene.origin, np.float64)
        out = []
        for f in range(self.frames):
            origin, target, up, fov = self.camera(f)
            forward = target - origin
            if np.linalg.norm(np.cross(forward, up)) <= 1e-12 * np.linalg.norm(forward) * np.linalg.norm(up):
                raise InputError(f"{self.path}: frame {f}: up is parallel to target - origin")
            to_world = mitsuba_look_at(origin - shift, target - shift, up)
            out.append(replace(base, to_world=to_world, fov_x_deg=base.fov_x_deg if fov is None else fov))
        return out

    def summary(self) -> dict:
        """The path as the record states it."""
        return {"file": self.path, "frames": self.frames, "keyframe_frames": list(self.at),
                "keyframes": [{"origin": list(k.origin), "target": list(k.target), "up": list(k.up), "fov": k.fov}
                              for k in self.keyframes]}


def _vector(value, where: str) -> tuple[float, float, float]:
    ok = (isinstance(value, list) and len(value) == 3
          and all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in value))
    if not ok:
        raise InputError(f"{where}: must be a list of 3 finite numbers (got {value!r})")
    return tuple(float(x) for x in value)


def _keyframe(table, where: str, frames: int) -> Keyframe:
    if not isinstance(table, dict):
        raise InputError(f"{where}: must be a table with origin, target and up")
    unknown = [k for k in table if k not in KEYFRAME_KEYS]
    if unknown:
        raise InputError(f"{where}: unknown key(s) {', '.join(unknown)} (known: {', '.join(KEYFRAME_KEYS)})")
    for key in ("origin", "target", "up"):
        if key not in table:
            raise InputError(f"{where}.{key}: missing")
    origin, target, up = (_vector(table[k], f"{where}.{k}") for k in ("origin", "target", "up"))
    d = np.subtract(target, origin)
    if not np.linalg.norm(d) > 0:
        raise InputError(f"{where}.target: equals origin")
    if not np.linalg.norm(up) > 0 or np.linalg.norm(np.cross(d, up)) <= 1e-9 * np.linalg.norm(d) * np.linalg.norm(up):
        raise InputError(f"{where}.up: must not be zero or parallel to target - origin")
    fov = table.get("fov")
    if fov is not None:
        if not (isinstance(fov, (int, float)) and not isinstance(fov, bool) and 0.0 < fov < 180.0):
            raise InputError(f"{where}.fov: must be a number in (0, 180) degrees (got {fov!r})")
        fov = float(fov)
    frame = table.get("frame")
    if frame is not None and not (isinstance(frame, int) and not isinstance(frame, bool) and 0 <= frame < frames):
        raise InputError(f"{where}.frame: must be an integer in [0, {frames - 1}] (got {frame!r})")
    return Keyframe(origin, target, up, fov, frame)


def _frames_of(keys: list[Keyframe], frames: int, where: str) -> tuple[int, ...]:
    """Each keyframe's frame: given ones kept, the first / last default to 0 / N - 1, the
    others spread evenly (rounded) between the given neighbours; strictly increasing."""
    given = [k.frame for k in keys]
    if len(keys) == 1:
        if given[0] not in (None, 0):
            raise InputError(f"{where}: keyframe[0].frame: a single keyframe is frame 0 (got {given[0]})")
        return (0,)
    if given[0] is None:
        given[0] = 0
    if given[-1] is None:
        given[-1] = frames - 1
    anchors = [i for i, g in enumerate(given) if g is not None]
    out = list(given)
    for a, b in zip(anchors, anchors[1:]):
        for i in range(a + 1, b):
            out[i] = int(round(given[a] + (given[b] - given[a]) * (i - a) / (b - a)))
    if out[0] != 0 or out[-1] != frames - 1:
        which = 0 if out[0] != 0 else len(out) - 1
        raise InputError(f"{where}: keyframe[{which}].frame: the first keyframe is frame 0 and the last frame "
                         f"{frames - 1} (got {out[which]})")
    for i in range(1, len(out)):
        if out[i] <= out[i - 1]:
            raise InputError(f"{where}: keyframe[{i}].frame: keyframes need strictly increasing frames (got "
                             f"{out[i - 1]} then {out[i]}; {frames} frames for {len(out)} keyframes)")
    return tuple(out)


def read_path(path) -> CameraPath:
    """The camera path in the TOML file `path`; InputError "FILE: field: why" when it is bad."""
    where = display_path(path)
    data = read_toml(path, where, "path")
    unknown = [k for k in data if k not in TOP_LEVEL_KEYS]
    if unknown:
        raise InputError(f"{where}: unknown key(s) {', '.join(unknown)} (known: frames, [[keyframe]])")
    frames = data.get("frames")
    if frames is None:
        raise InputError(f"{where}: frames: missing")
    if not (isinstance(frames, int) and not isinstance(frames, bool) and 1 <= frames <= MAX_PATH_FRAMES):
        raise InputError(f"{where}: frames: must be an integer in [1, {MAX_PATH_FRAMES}] (got {frames!r})")
    tables = data.get("keyframe")
    if not isinstance(tables, list) or not tables:
        raise InputError(f"{where}: keyframe: at least one [[keyframe]] table is needed")
    if len(tables) > frames:
        raise InputError(f"{where}: keyframe: {len(tables)} keyframes for {frames} frames")
    keys = [_keyframe(t, f"{where}: keyframe[{i}]", frames) for i, t in enumerate(tables)]
    return CameraPath(where, frames, tuple(keys), _frames_of(keys, frames, where))
