#!/usr/bin/env bash
# Issue 8, item 6: items 1 (truth vs the bare Mitsuba loop), 3 (raster cost vs a
# bare depth pass) and 5 (scaling) on a machine with an NVIDIA GPU:
#   - Mitsuba variant cuda_ad_rgb (SHADOWCHECK_VARIANT), Dr.Jit on CUDA/OptiX;
#   - moderngl through EGL on the NVIDIA driver: shadowcheck's GL.measure then
#     uses GL timer queries (timing.timer = "GL timer query"), and so does the
#     bare depth pass of raster_cost.py (it times through the same GL.measure).
# JSON results go to $OUT (if set) or benchmarks/results/gpu-<date>/.
#
#   bash benchmarks/gpu.sh [--quick]
#
# Needs: the project's .venv (or PYTHON=/path/to/python with shadowcheck
# installed: `pip install -e .`), an NVIDIA driver with EGL (libEGL_nvidia) and
# CUDA. It installs nothing (such a machine may have no network). Not run in the
# session that wrote it (no GPU was lent): see docs/benchmarks.md.
set -euo pipefail
cd "$(dirname "$0")/.."
PY="${PYTHON:-.venv/bin/python}"
DEST="${OUT:-benchmarks/results/gpu-$(date -u +%Y%m%dT%H%M%SZ)}"
mkdir -p "$DEST"
QUICK=()
[[ "${1:-}" == "--quick" ]] && QUICK=(--quick)

export SHADOWCHECK_VARIANT="${SHADOWCHECK_VARIANT:-cuda_ad_rgb}"
# moderngl's EGL backend picks the default EGL device; with the NVIDIA driver
# present that is the GPU. __EGL_VENDOR_LIBRARY_FILENAMES can force the vendor.
if [[ -z "${__EGL_VENDOR_LIBRARY_FILENAMES:-}" && -f /usr/share/glvnd/egl_vendor.d/10_nvidia.json ]]; then
  export __EGL_VENDOR_LIBRARY_FILENAMES=/usr/share/glvnd/egl_vendor.d/10_nvidia.json
fi

{
  echo "date: $(date -u +%FT%TZ)"
  echo "nproc: $(nproc)"
  grep -m1 'model name' /proc/cpuinfo || true
  echo "loadavg: $(cat /proc/loadavg)"
  nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv,noheader 2>&1 || echo "nvidia-smi: not available"
  "$PY" -m shadowcheck doctor 2>&1 || true
} | tee "$DEST/machine.txt"

# Refuse to report CPU numbers as GPU numbers.
"$PY" - <<'EOF'
import sys
from shadowcheck.truth import variant
from shadowcheck.raster.context import gl_context
v = variant.variant_name()
with gl_context() as gl:
    print(f"variant {v}; GL {gl.device}; timer {gl.timer}")
    if not v.startswith("cuda") or gl.software:
        sys.exit(f"not a GPU set-up (variant {v}, GL {gl.device}): stopping")
EOF

status=0
for part in truth_limit raster_cost scaling; do
  echo "== $part" >&2
  "$PY" "benchmarks/$part.py" "${QUICK[@]}" --out "$DEST/$part.json" || status=1
done
echo "results in $DEST" >&2
exit $status
