"""The truth .npz format of design.md (numpy only): written atomically, read strictly.

Per light j: a hard light has `state_{j}` (0-4) and `occluder_distance_{j}`; an area
light (`SoftLightTruth`) has `state_{j}` (0, 1, 3, 4 umbra, 5 penumbra),
`visibility_{j}`, `visibility_stderr_{j}`, `irradiance_ratio_{j}`,
`irradiance_ratio_stderr_{j}` (float32, nan where not evaluated), `light_seed_{j}`
(uint64 scalar: the seed exactly), `light_samples_{j}` (an int64 scalar, or in the
adaptive mode the (H, W) int32 samples per pixel) and, in the adaptive mode only,
`light_target_stderr_{j}` (float64 scalar). AO adds `ao`, `ao_stderr`, `ao_params`
(radius, samples, seed as float64, as always) and `ao_seed` (uint64: the seed exactly;
files without it are read from `ao_params`).

The `truth` command's file (written with `metadata`) is for readers outside the pipeline:
`position` is (H, W, 3) float64 in the scene file's world coordinates (the re-centred
float32 position plus `Scene.origin`, in float64), `origin` (float64 (3,)) says where the
pipeline's frame sat, and `metadata` (a 0-d unicode array holding JSON, `truth_metadata`)
names the scene, its content hash, the sensor, the film, the lights, the truth version and
the versions that made it (`"position_frame": "world"`). `load_truth` hands the pipeline
the scene frame back (float32 of world - origin). Files of the `truth` command from before
(an `origin` but no `metadata`) hold scene-frame positions and are read as they were.
Reference-store entries carry neither: their arrays, and the store's truth version, are
unchanged (a hard light's arrays are exactly what they always were; entries written by
older versions, at zlib's default level, read the same).
"""

from __future__ import annotations

import collections
import json
import os
import zipfile
import zlib
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from shadowcheck.model.buffers import AOTruth, GBuffer, LightTruth, SoftLightTruth, Truth
from shadowcheck.errors import InputError
from shadowcheck.files import write_atomic

GBUFFER_KEYS = ("depth", "position", "normal", "shape_id")
#: The float32 images of an area light, named as in design.md (`{name}_{j}`).
AREA_IMAGES = ("visibility", "visibility_stderr", "irradiance_ratio", "irradiance_ratio_stderr")


def _area_arrays(j: int, lt: SoftLightTruth) -> dict[str, np.ndarray]:
    arrays = {f"state_{j}": lt.state.astype(np.uint8)}
    for name in AREA_IMAGES:
        arrays[f"{name}_{j}"] = getattr(lt, name).astype(np.float32)
    arrays[f"light_seed_{j}"] = np.array(int(lt.seed), np.uint64)
    if np.ndim(lt.samples):
        arrays[f"light_samples_{j}"] = np.asarray(lt.samples).astype(np.int32)
    else:
        arrays[f"light_samples_{j}"] = np.array(int(lt.samples), np.int64)
    if lt.target_stderr is not None:
        arrays[f"light_target_stderr_{j}"] = np.array(float(lt.target_stderr), np.float64)
    return arrays


#: what `metadata["position_frame"]` says of a file whose `position` is in world coordinates
WORLD_FRAME = "world"


def truth_metadata(scene, view, sensor: int, *, truth_version, versions: dict) -> dict:
    """What a reader of the `truth` command's file needs to know besides the images (JSON)."""
    return {
        "format": "shadowcheck-truth",
        "position_frame": WORLD_FRAME,
        "scene": scene.path,
        "content_hash": scene.content_hash,
        "origin": [float(x) for x in np.asarray(scene.origin, np.float64)],
        "sensor": {"index": int(sensor), "name": view.name, "kind": view.kind},
        "width": int(view.width),
        "height": int(view.height),
        "lights": [{"index": li.index, "kind": li.kind, "name": li.name} for li in scene.lights],
        "ignored_emitters": list(scene.ignored_emitters),
        "truth_version": truth_version,
        "versions": dict(versions),
    }


def truth_arrays(truth: Truth, *, origin=None, metadata: dict | None = None) -> dict[str, np.ndarray]:
    """The arrays of a truth file. Store entries pass neither option. `origin` (3,): the scene
    frame's place in world coordinates; with `metadata` (the `truth` command's file) `position`
    becomes float64 world coordinates and the metadata is stored as JSON."""
    gb = truth.gbuffer
    # np.asarray: no copy of an image that has its dtype already (a 4096x3072 G-buffer is 400 MB)
    position = np.asarray(gb.position, np.float32)
    if metadata is not None:
        if origin is None:
            raise ValueError("a truth file with metadata needs the origin (its positions are world coordinates)")
        position = np.add(position, np.asarray(origin, np.float64).reshape(3), dtype=np.float64)
    arrays = {
        "depth": np.asarray(gb.depth, np.float32),
        "position": position,
        "normal": np.asarray(gb.normal, np.float32),
        "shape_id": np.asarray(gb.shape_id, np.int32),
    }
    for j, lt in truth.lights.items():
        if isinstance(lt, SoftLightTruth):
            arrays.update(_area_arrays(j, lt))
            continue
        arrays[f"state_{j}"] = np.asarray(lt.state, np.uint8)
        arrays[f"occluder_distance_{j}"] = np.asarray(lt.occluder_distance, np.float32)
    if truth.ao is not None:
        arrays["ao"] = truth.ao.ao.astype(np.float32)
        arrays["ao_stderr"] = truth.ao.stderr.astype(np.float32)
        arrays["ao_params"] = np.array([truth.ao.radius, truth.ao.samples, truth.ao.seed], np.float64)
        arrays["ao_seed"] = np.array(int(truth.ao.seed), np.uint64)
    if origin is not None:
        arrays["origin"] = np.asarray(origin, np.float64).reshape(3)
    if metadata is not None:
        arrays["metadata"] = np.array(json.dumps(metadata, sort_keys=True))
    return arrays


#: zlib level of the .npz members. np.savez_compressed uses zlib's default (6); level 1 is
#: ~3x faster for ~5 % more bytes (a 4096x3072 truth file: 8.7 -> 2.9 s of compression,
#: 88 -> 92 MB; docs/benchmarks.md 1b), and compression was most of a large `truth` run.
NPZ_LEVEL = 1
#: Bytes per deflate block: large members are deflated block by block on a thread pool.
NPZ_BLOCK = 1 << 22


class _ParallelDeflate:
    """A compressor for zipfile's member writer that deflates blocks on a thread pool (zlib
    releases the GIL). Each block is a raw deflate segment ended by a sync flush, so the
    segments concatenate into one deflate stream (as pigz does), closed by an empty final
    block; blocks come back in order, at most `depth` in flight."""

    def __init__(self, pool, depth: int):
        self.pool, self.depth, self.pending = pool, depth, collections.deque()

    @staticmethod
    def _block(data) -> bytes:
        c = zlib.compressobj(NPZ_LEVEL, zlib.DEFLATED, -15)
        return c.compress(data) + c.flush(zlib.Z_SYNC_FLUSH)

    def compress(self, data) -> bytes:
        self.pending.append(self.pool.submit(self._block, data))
        done = []
        while self.pending and (self.pending[0].done() or len(self.pending) > self.depth):
            done.append(self.pending.popleft().result())
        return b"".join(done)

    def flush(self) -> bytes:
        done = [f.result() for f in self.pending]
        self.pending.clear()
        return b"".join(done) + zlib.compressobj(NPZ_LEVEL, zlib.DEFLATED, -15).flush(zlib.Z_FINISH)


def write_npz(f, arrays: dict[str, np.ndarray]) -> None:
    """np.savez_compressed(f, **arrays) at NPZ_LEVEL: a zip of .npy members (np.load reads
    it). Numeric members larger than a block are deflated in parallel blocks; the small
    ones (and any other dtype) through zipfile's own compressor."""
    workers = max(1, min(8, os.cpu_count() or 1))
    with ThreadPoolExecutor(max_workers=workers) as pool, \
            zipfile.ZipFile(f, mode="w", compression=zipfile.ZIP_DEFLATED, compresslevel=NPZ_LEVEL,
                            allowZip64=True) as zf:
        for name, a in arrays.items():
            a = np.asanyarray(a)
            with zf.open(f"{name}.npy", mode="w", force_zip64=True) as member:
                big = a.nbytes > NPZ_BLOCK and a.dtype.kind in "biuf" and hasattr(member, "_compressor")
                if not big:
                    np.lib.format.write_array(member, a, allow_pickle=False)
                    continue
                # zipfile computes the CRC and sizes from what is written; only the deflating
                # is handed to the pool (its member writer's one compressor attribute)
                member._compressor = _ParallelDeflate(pool, 2 * workers)
                a = np.ascontiguousarray(a)
                np.lib.format.write_array_header_1_0(member, np.lib.format.header_data_from_array_1_0(a))
                flat = a.reshape(-1).view(np.uint8)
                for start in range(0, flat.size, NPZ_BLOCK):
                    member.write(flat[start:start + NPZ_BLOCK])


def save_truth(path: Path, truth: Truth, *, origin=None, metadata: dict | None = None) -> None:
    arrays = truth_arrays(truth, origin=origin, metadata=metadata)
    write_atomic(path, lambda f: write_npz(f, arrays))


def file_metadata(arrays: dict) -> dict | None:
    """The metadata of a truth file's arrays (None: a store entry or an older file)."""
    if "metadata" not in arrays:
        return None
    value = arrays["metadata"]
    if value.ndim != 0 or value.dtype.kind != "U":
        raise ValueError("metadata is not a JSON string")
    try:
        meta = json.loads(str(value[()]))
    except json.JSONDecodeError as exc:
        raise ValueError(f"metadata is not JSON ({exc.msg})") from None
    if not isinstance(meta, dict):
        raise ValueError("metadata is not a JSON object")
    return meta


def read_metadata(path: Path) -> dict | None:
    """The metadata of a truth .npz (None when it has none); InputError when unreadable."""
    try:
        with np.load(path, allow_pickle=False) as data:
            return file_metadata({k: data[k] for k in data.files if k == "metadata"})
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        raise InputError(f"{path}: unreadable truth file ({type(exc).__name__}: {exc})") from None


def _scalar_int(a: np.ndarray, name: str) -> int:
    if a.ndim != 0 or not np.issubdtype(a.dtype, np.integer):
        raise ValueError(f"{name} is {a.dtype}{list(a.shape)}, expected an integer scalar")
    return int(a[()])


def _area_light(arrays: dict, j: int) -> SoftLightTruth:
    samples = arrays[f"light_samples_{j}"]
    target = arrays.get(f"light_target_stderr_{j}")
    return SoftLightTruth(
        state=arrays[f"state_{j}"],
        **{name: arrays[f"{name}_{j}"] for name in AREA_IMAGES},
        samples=samples if samples.ndim else _scalar_int(samples, f"light_samples_{j}"),
        seed=_scalar_int(arrays[f"light_seed_{j}"], f"light_seed_{j}"),
        target_stderr=None if target is None else float(target),
    )


def load_truth(path: Path) -> Truth:
    """Read a truth .npz; any damage is an InputError naming the file."""
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        raise InputError(f"{path}: unreadable truth file ({type(exc).__name__}: {exc})") from None
    missing = [k for k in GBUFFER_KEYS if k not in arrays]
    if missing:
        raise InputError(f"{path}: not a shadowcheck truth file (missing {', '.join(missing)})")
    lights = {}
    try:
        meta = file_metadata(arrays)
        if meta is not None and meta.get("position_frame") == WORLD_FRAME:  # back to the pipeline's scene frame
            if "origin" not in arrays or arrays["origin"].shape != (3,):
                raise ValueError("world positions without a (3,) origin")
            arrays["position"] = (arrays["position"].astype(np.float64) - arrays["origin"]).astype(np.float32)
        gb = GBuffer(**{k: arrays[k] for k in GBUFFER_KEYS})
        for key in arrays:
            if key.startswith("state_"):
                j = int(key.split("_", 1)[1])
                if f"visibility_{j}" in arrays:
                    lights[j] = _area_light(arrays, j)
                else:
                    lights[j] = LightTruth(state=arrays[key], occluder_distance=arrays[f"occluder_distance_{j}"])
        ao = None
        if "ao" in arrays:
            radius, samples, seed = arrays["ao_params"]
            if "ao_seed" in arrays:
                seed = _scalar_int(arrays["ao_seed"], "ao_seed")
            ao = AOTruth(ao=arrays["ao"], stderr=arrays["ao_stderr"], radius=float(radius), samples=int(samples),
                         seed=int(seed))
    except KeyError as exc:
        raise InputError(f"{path}: damaged truth file (missing {exc.args[0]})") from None
    except ValueError as exc:
        raise InputError(f"{path}: damaged truth file ({exc})") from None
    return Truth(gbuffer=gb, lights=lights, ao=ao)
