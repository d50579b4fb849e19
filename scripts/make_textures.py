"""Write the bundled scenes' textures (scenes/textures/), so that every texture
shadowcheck ships was made by the project.

- projector_slide.png: 32 x 18 (16:9) 8-bit grey slide for scenes/projector_boxes.xml;
  only its size matters to shadowcheck (a projector's aspect is its irradiance
  texture's), the pattern (a frame and a cross) shows the projection in a render.
- fence_opacity.png: 64 x 64 8-bit grey opacity of scenes/fence.xml: a chain-link-like
  lattice of 2-texel wires on an 8-texel period (255 wire, 0 hole), loaded with
  raw="true" and filter_type="nearest", so the cut-out is exactly the lattice's texels.

Run: python scripts/make_textures.py (rewrites both files; the output is deterministic).
"""

from __future__ import annotations

import os
import sys

import numpy as np
from PIL import Image

HERE = os.path.dirname(os.path.abspath(__file__))
OUT = os.path.join(HERE, "..", "scenes", "textures")


def projector_slide() -> np.ndarray:
    img = np.full((18, 32), 160, np.uint8)
    img[[0, -1], :] = img[:, [0, -1]] = 255
    img[9, :] = img[:, 16] = 255
    return img


def fence_opacity(size: int = 64, period: int = 8, wire: int = 2) -> np.ndarray:
    i = np.arange(size)
    on = (i % period) < wire
    return np.where(on[:, None] | on[None, :], 255, 0).astype(np.uint8)


def main(argv=None) -> int:
    os.makedirs(OUT, exist_ok=True)
    for name, img in (("projector_slide.png", projector_slide()), ("fence_opacity.png", fence_opacity())):
        path = os.path.join(OUT, name)
        tmp = path + ".tmp"
        Image.fromarray(img, mode="L").save(tmp, format="PNG", optimize=True)
        os.replace(tmp, path)
        print(f"wrote {os.path.relpath(path)} ({img.shape[1]}x{img.shape[0]})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
