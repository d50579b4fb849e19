#!/usr/bin/env python3
"""Prints the shadow-volume table of docs/hard-cases.md: every point, spot and directional
light of every scenes/hard/*.xml at 160x120 with `--method shadow-volume` (through
`pipeline.shadow.run_shadow`, as `compare` runs it), beside the best shadow-map method of
the page's own table for the same (scene, light).

    .venv/bin/python scripts/hard_case_volumes.py > /tmp/rows.md
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from shadowcheck.catalogue import ShadowConfig  # noqa: E402
from shadowcheck.pipeline.shadow import run_shadow, select  # noqa: E402
from shadowcheck.raster.context import gl_context  # noqa: E402
from shadowcheck.truth.loader import load_scene  # noqa: E402

W, H = 160, 120
ROW = re.compile(r"^\| (\w+) \| (\d+) [^|]* \| ([\w-]+) \| \d+ \| ([\d.]+)% \|")


def best_map_rows() -> dict:
    """(scene, light) -> (misclassified %, method) of the best shadow-map row in docs/hard-cases.md."""
    best = {}
    for line in (ROOT / "docs" / "hard-cases.md").read_text().splitlines():
        m = ROW.match(line)
        if m and m.group(3) != "shadow-volume":
            key, value = (m.group(1), int(m.group(2))), float(m.group(4))
            if key not in best or value < best[key][0]:
                best[key] = (value, m.group(3))
    return best


def main() -> int:
    best = best_map_rows()
    print("| scene | light | evaluated | misclassified | false shadow / false light | silhouette edges | "
          "extruded triangles | fill (fragments) | id mismatch | best shadow map (page's table) |")
    print("| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | --- |")
    with gl_context() as gl:
        for path in sorted((ROOT / "scenes" / "hard").glob("*.xml")):
            scene = load_scene(str(path))
            for light in scene.lights:
                if light.kind not in ("point", "spot", "directional"):
                    continue
                view, light = select(scene, 0, light.index, W, H)
                run = run_shadow(scene, view, light, ShadowConfig(method="shadow-volume"), sensor=0, store=None, gl=gl)
                m, c = run.record["metrics"], run.record["cost"]
                value, method = best.get((path.stem, light.index), (None, ""))
                other = f"{value:.2f}% ({method})" if value is not None else "-"
                print(f"| {path.stem} | {light.index} {light.kind} ({light.name}) | {m['evaluated_pixels']} | "
                      f"{100 * m['misclassified_fraction']:.2f}% | {m['false_shadow']} / {m['false_lit']} | "
                      f"{c['silhouette_edges']} | {c['extruded_triangles']} | {c['fill_fragments']} | "
                      f"{run.record['alignment']['mismatched_pixels']} | {other} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
