"""Reading an engine's images for `shadowcheck score`: PNG (8 / 16-bit, Pillow), OpenEXR
(half / float, the OpenEXR bindings) and NumPy .npy, as one (H, W) float64 channel.

Every problem with a file is an InputError naming it (exit 2, one line): unreadable,
several channels and no --channel, an unknown channel, NaN, values out of range, a
size other than the view's. Integer images are scaled to [0, 1] by their type's range
(8-bit / 255, 16-bit / 65535); float images are taken as they are.

A 16-bit PNG with colour channels is refused: Pillow decodes only its top 8 bits, and
a result silently 256 times coarser than the file is worse than a clear error (write
a grey 16-bit PNG, an EXR or an .npy instead).
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from shadowcheck.errors import InputError

#: Channel names --channel takes for PNG / .npy colour images (index 0..3 as well).
PNG_CHANNELS = ("R", "G", "B", "A")
#: Pillow modes of one grey channel, and their full-scale value.
_GREY_MODES = {"1": 1.0, "L": 255.0, "I;16": 65535.0, "I;16B": 65535.0, "I;16L": 65535.0, "I": 65535.0, "F": 1.0}
#: PNG colour types (IHDR) that carry colour (2 RGB, 3 palette, 6 RGBA) or grey + alpha (4).
_PNG_MULTI = {2: "RGB", 3: "palette", 4: "grey + alpha", 6: "RGBA"}


@dataclass(frozen=True)
class EngineImage:
    """One channel of an engine's image: values (H, W) float64, row 0 as stored in the
    file (the first row written), and where it came from."""

    path: str
    values: np.ndarray
    format: str
    channel: str | None
    bits: int | None
    integer: bool = False  # stored as integers (scaled by 2^bits - 1)

    def describe(self) -> dict:
        return {"path": self.path, "format": self.format, "channel": self.channel, "bits": self.bits,
                "integer": self.integer}


def _channel_index(path, names: tuple[str, ...], channel: str | None, flag: str) -> int:
    if channel is None:
        raise InputError(f"{path}: {len(names)} channels ({', '.join(names)}): say which one holds the value "
                         f"with {flag}")
    key = str(channel)
    if key.isdigit() and int(key) < len(names):
        return int(key)
    upper = [n.upper() for n in names]
    if key.upper() in upper:
        return upper.index(key.upper())
    raise InputError(f"{path}: {flag} {channel}: no such channel (it has {', '.join(names)})")


def _png_header(path) -> tuple[int, int] | None:
    """(bit depth, colour type) of a PNG's IHDR, None for another format."""
    with open(path, "rb") as f:
        head = f.read(33)
    if len(head) < 26 or head[:8] != b"\x89PNG\r\n\x1a\n" or head[12:16] != b"IHDR":
        return None
    return head[24], head[25]


def _read_png_or_other(path, channel, flag) -> EngineImage:
    from PIL import Image, UnidentifiedImageError  # Pillow (a matplotlib dependency already)

    header = _png_header(path)
    if header and header[0] == 16 and header[1] in _PNG_MULTI:
        raise InputError(f"{path}: a 16-bit {_PNG_MULTI[header[1]]} PNG: Pillow reads only 8 of its 16 bits; "
                         "write one grey channel (16-bit grey PNG), an EXR or an .npy")
    try:
        with Image.open(path) as im:
            im.load()
            mode = im.mode
            if mode == "P":
                im = im.convert("RGBA" if "transparency" in im.info else "RGB")
                mode = im.mode
            data = np.asarray(im)
    except (UnidentifiedImageError, OSError, ValueError, struct.error, SyntaxError) as exc:
        raise InputError(f"{path}: not a readable image ({exc})") from None
    fmt = "png" if header else "image"
    if mode in _GREY_MODES:
        scale = _GREY_MODES[mode]
        bits = 16 if scale == 65535.0 else (8 if scale == 255.0 else None)
        return EngineImage(str(path), data.astype(np.float64) / scale, fmt, None, bits, integer=bits is not None)
    names = {"LA": ("L", "A"), "RGB": ("R", "G", "B"), "RGBA": ("R", "G", "B", "A")}.get(mode)
    if names is None or data.ndim != 3:
        raise InputError(f"{path}: unsupported image mode {mode}")
    k = _channel_index(path, names, channel, flag)
    return EngineImage(str(path), data[..., k].astype(np.float64) / 255.0, fmt, names[k], 8, integer=True)


def _read_exr(path, channel, flag) -> EngineImage:
    import OpenEXR  # the OpenEXR bindings: only where an EXR is read

    try:
        with OpenEXR.File(str(path), separate_channels=True) as f:
            channels = {name: np.array(c.pixels) for name, c in f.channels().items()}
    except Exception as exc:  # the bindings raise plain exceptions for any unreadable file
        raise InputError(f"{path}: not a readable OpenEXR file ({str(exc).splitlines()[0] if str(exc) else exc})") from None
    names = tuple(channels)
    if not names:
        raise InputError(f"{path}: an EXR without channels")
    k = 0 if len(names) == 1 and channel is None else _channel_index(path, names, channel, flag)
    data = channels[names[k]]
    if data.ndim != 2 or not np.issubdtype(data.dtype, np.number):
        raise InputError(f"{path}: channel {names[k]} is not a 2-D numeric image")
    bits = {np.dtype(np.float16): 16, np.dtype(np.float32): 32, np.dtype(np.uint32): 32}.get(data.dtype)
    return EngineImage(str(path), data.astype(np.float64), "exr", names[k], bits)


def _read_npy(path, channel, flag) -> EngineImage:
    try:
        data = np.load(path, allow_pickle=False)
    except (ValueError, OSError, EOFError) as exc:
        raise InputError(f"{path}: not a readable .npy file ({exc})") from None
    if data.ndim == 3 and data.shape[-1] == 1:
        data = data[..., 0]
    bits, integer = None, False
    if data.ndim == 3:
        names = PNG_CHANNELS[:data.shape[-1]] if data.shape[-1] <= 4 else tuple(str(i) for i in range(data.shape[-1]))
        k = _channel_index(path, names, channel, flag)
        data, chosen = data[..., k], names[k]
    elif data.ndim == 2:
        chosen = None
    else:
        raise InputError(f"{path}: an array of shape {data.shape}: expected (H, W) or (H, W, C)")
    if data.dtype == np.bool_:
        values = data.astype(np.float64)
    elif data.dtype in (np.uint8, np.uint16):
        bits, integer = 8 * data.dtype.itemsize, True
        values = data.astype(np.float64) / float(np.iinfo(data.dtype).max)
    elif np.issubdtype(data.dtype, np.floating):
        values = data.astype(np.float64)
        bits = 8 * data.dtype.itemsize
    else:
        raise InputError(f"{path}: dtype {data.dtype}: expected float, bool, uint8 or uint16")
    return EngineImage(str(path), values, "npy", chosen, bits, integer=integer)


def read_image(path, *, channel: str | None = None, flag: str = "--channel") -> EngineImage:
    """One channel of the image at `path` (by extension: .exr, .npy, else Pillow: PNG and
    the other formats it reads). channel: a name (R, G, B, A; an EXR channel's name) or an
    index; needed when the file has more than one channel. InputError for a file that
    cannot be read."""
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{path}: no such file")
    suffix = p.suffix.lower()
    if suffix == ".exr":
        return _read_exr(p, channel, flag)
    if suffix == ".npy":
        return _read_npy(p, channel, flag)
    return _read_png_or_other(p, channel, flag)


def check_image(image: EngineImage, shape: tuple[int, int], *, flag: str, lo: float | None = 0.0,
                hi: float | None = 1.0, allow_inf: bool = False) -> np.ndarray:
    """The values, checked: size (H, W) = shape, no NaN (nor inf unless allow_inf), every
    value in [lo, hi] (None: unbounded). InputError naming the file and the option."""
    v = image.values
    if v.shape != tuple(shape):
        raise InputError(f"{flag} {image.path}: {v.shape[1]}x{v.shape[0]} pixels, the view is "
                         f"{shape[1]}x{shape[0]} (render at the size `shadowcheck views` reports, or pass --width/--height)")
    bad = np.isnan(v) if allow_inf else ~np.isfinite(v)
    if bad.any():
        j, i = np.argwhere(bad)[0]
        raise InputError(f"{flag} {image.path}: {int(bad.sum())} pixels are NaN{'' if allow_inf else ' or inf'} "
                         f"(first at row {j}, column {i})")
    finite = v[np.isfinite(v)]
    if finite.size and ((lo is not None and finite.min() < lo) or (hi is not None and finite.max() > hi)):
        bounds = f"[{lo if lo is not None else '-inf'}, {hi if hi is not None else 'inf'}]"
        raise InputError(f"{flag} {image.path}: values from {finite.min():.6g} to {finite.max():.6g}, outside "
                         f"{bounds}" + (" (visibility: 1 lit, 0 shadowed)" if hi == 1.0 else ""))
    return v
