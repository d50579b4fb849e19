"""`truth --out FILE.exr`: the truth file's images as one multi-layer OpenEXR file, for
compositors and engines (the OpenEXR Python bindings of the Academy Software Foundation).

Every image of the .npz (`truth_file.truth_arrays` with the metadata) becomes float32
channels named like the npz keys: an (H, W) image is the channel `depth`, `shape_id`,
`state_0`, ...; an (H, W, 3) image the channels `position.X`, `position.Y`, `position.Z`
(and `normal.*`), EXR's layer.channel naming. Integer images (shape ids, states, samples)
are exact in float32 (all below 2^24). EXR has no 64-bit float: `position` is the world
position rounded to float32 here (the .npz keeps it in float64). The scalars (seeds, AO
parameters, `origin`) and the metadata JSON go into the header as strings,
`shadowcheck:<key>` and `shadowcheck:metadata`, exactly (a seed is 64 bits).
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

import numpy as np

from shadowcheck.errors import InputError
from shadowcheck.files import write_atomic

HEADER_PREFIX = "shadowcheck:"
AXES = ("X", "Y", "Z")


def exr_layers(arrays: dict[str, np.ndarray]) -> tuple[dict[str, np.ndarray], dict[str, str]]:
    """(channels: name -> (H, W) float32, header: name -> str) of a truth file's arrays."""
    channels, header = {}, {}
    for key, value in arrays.items():
        value = np.asarray(value)
        if key == "metadata":
            header[HEADER_PREFIX + "metadata"] = str(value[()])
        elif value.ndim == 2:
            channels[key] = np.ascontiguousarray(value, np.float32)
        elif value.ndim == 3 and value.shape[2] == 3:
            for k, axis in enumerate(AXES):
                channels[f"{key}.{axis}"] = np.ascontiguousarray(value[..., k], np.float32)
        else:  # scalars and short vectors: exact text
            header[HEADER_PREFIX + key] = json.dumps(value.tolist())
    return channels, header


def save_truth_exr(path: Path, arrays: dict[str, np.ndarray]) -> None:
    """Write the arrays as a multi-layer EXR (ZIP compression), atomically."""
    import OpenEXR  # only where an EXR is written

    channels, extra = exr_layers(arrays)
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage, **extra}
    with tempfile.TemporaryDirectory() as tmp:  # the bindings write to a path: write aside, then place atomically
        aside = os.path.join(tmp, "truth.exr")
        with OpenEXR.File(header, channels) as f:
            f.write(aside)
        data = Path(aside).read_bytes()
    write_atomic(path, lambda fh: fh.write(data))


def load_truth_exr(path: Path) -> tuple[dict[str, np.ndarray], dict]:
    """(channels: name -> (H, W) float32, header: the `shadowcheck:` entries decoded, with
    'metadata' as a dict) of an EXR written by `save_truth_exr`."""
    import OpenEXR

    try:
        with OpenEXR.File(str(path)) as f:
            channels = {name: np.array(ch.pixels) for name, ch in f.channels().items()}
            raw = {k[len(HEADER_PREFIX):]: v for k, v in f.header().items() if k.startswith(HEADER_PREFIX)}
    except Exception as exc:  # noqa: BLE001 (the bindings raise RuntimeError / ValueError / ...)
        raise InputError(f"{path}: unreadable EXR ({type(exc).__name__}: {exc})") from None
    header = {}
    for key, value in raw.items():
        header[key] = json.loads(value)
    return channels, header
