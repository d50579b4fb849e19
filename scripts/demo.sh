#!/usr/bin/env bash
# Installs everything (scripts/setup.sh) and runs the main job on a bundled
# scene: a shadow-mapped raster against the ray-traced truth, with metrics,
# pictures and a report in reports/demo/.
set -euo pipefail
cd "$(dirname "$0")/.."
SHADOWCHECK_BROWSER=0 bash scripts/setup.sh
scene="${1:-scenes/spot_box_sphere.xml}"
.venv/bin/shadowcheck compare "$scene" --resolution 1024 --json reports/demo/result.json --out reports/demo
echo "open reports/demo/index.html (pictures: reports/demo/*.png)"
