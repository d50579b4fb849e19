"""GPU <-> numpy image conversion: the only place where rows are flipped.

OpenGL stores images bottom row first; the project's images have row 0 at the
top (design invariant 2). `read_texture` is the one function that turns a GL
readback into numpy, `to_gl_rows` its inverse for uploads.
"""

from __future__ import annotations

import numpy as np

_DTYPES = {"f4": np.float32, "i4": np.int32, "u4": np.uint32, "f1": np.uint8, "u1": np.uint8, "i1": np.int8, "f2": np.float16}


def read_texture(texture) -> np.ndarray:
    """A moderngl 2D texture as a numpy image, row 0 = top.

    Returns (H, W) for one component, (H, W, C) otherwise, in the texture's dtype
    (depth textures: float32 window depth in [0, 1]).
    """
    w, h = texture.size
    c = texture.components
    dtype = _DTYPES[texture.dtype]
    raw = np.frombuffer(texture.read(alignment=1), dtype=dtype)
    img = raw.reshape(h, w, c) if c > 1 else raw.reshape(h, w)
    return np.ascontiguousarray(img[::-1])


def to_gl_rows(image: np.ndarray) -> bytes:
    """A numpy image (row 0 = top) as texture upload bytes (GL: first row = bottom)."""
    return np.ascontiguousarray(np.asarray(image)[::-1]).tobytes()
