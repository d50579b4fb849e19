"""Write the bundled glTF scenes (scenes/gltf_spot_boxes.gltf + .bin, scenes/gltf_spot_boxes.glb,
scenes/gltf_mask_fence.glb: an alpha-masked fence) from tests/gltf_scenes.py, the numpy + pygltflib description the tests also use.

    .venv/bin/python scripts/make_gltf_scenes.py
"""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))

import gltf_scenes  # noqa: E402 (tests/ on the path first)


def main() -> None:
    for name in ("gltf_spot_boxes.gltf", "gltf_spot_boxes.glb"):
        for written in gltf_scenes.write(ROOT / "scenes" / name):
            print(f"wrote {Path(written).relative_to(ROOT)}")
    for written in gltf_scenes.write_fence(ROOT / "scenes" / "gltf_mask_fence.glb"):
        print(f"wrote {Path(written).relative_to(ROOT)}")


if __name__ == "__main__":
    main()
