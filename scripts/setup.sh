#!/usr/bin/env bash
# Installs everything shadowcheck needs on a fresh Debian/Ubuntu machine:
# system libraries (a libLLVM >= 16 for Dr.Jit's CPU backend, Mesa's EGL for
# headless moderngl, Chromium for the report tests) and the package in .venv.
# Idempotent: a second run only checks.
set -euo pipefail
cd "$(dirname "$0")/.."

SUDO=""
if [ "$(id -u)" != 0 ]; then SUDO="sudo"; fi

need_pkgs=()
have_llvm() {  # any libLLVM >= 16 (Dr.Jit 1.5's CPU backend aborts on 15)
  local f
  for f in /usr/lib/*/libLLVM-1[6-9]*.so* /usr/lib/*/libLLVM-[2-9][0-9]*.so* /usr/lib/*/libLLVM.so.1[6-9]* \
           /usr/lib/*/libLLVM.so.[2-9][0-9]* /usr/lib/llvm-1[6-9]/lib/libLLVM*.so* /usr/lib/llvm-[2-9][0-9]/lib/libLLVM*.so*; do
    [ -e "$f" ] && return 0
  done
  return 1
}
have_llvm || need_pkgs+=("llvm")
ls /usr/lib/*/libEGL_mesa.so.0 >/dev/null 2>&1 || need_pkgs+=(libegl1 libegl-mesa0 libgl1-mesa-dri libgles2)
if [ "${SHADOWCHECK_BROWSER:-1}" = 1 ]; then command -v chromium >/dev/null 2>&1 || need_pkgs+=(chromium); fi
command -v python3 >/dev/null 2>&1 || need_pkgs+=(python3 python3-venv)
python3 -c "import venv, ensurepip" >/dev/null 2>&1 || need_pkgs+=(python3-venv)

if [ ${#need_pkgs[@]} -gt 0 ]; then
  $SUDO apt-get update -qq
  pkgs=()
  for p in "${need_pkgs[@]}"; do
    if [ "$p" = llvm ]; then
      # The newest libLLVM the distribution has, from 19 down to 16 (Dr.Jit 1.5 needs >= 16).
      for v in 19 18 17 16; do
        if apt-cache show "libllvm$v" >/dev/null 2>&1; then pkgs+=("libllvm$v"); break; fi
      done
    else
      pkgs+=("$p")
    fi
  done
  echo "setup: installing system packages: ${pkgs[*]}"
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${pkgs[@]}" >/dev/null
fi

if [ ! -x .venv/bin/python ]; then python3 -m venv .venv; fi
stamp=.venv/.shadowcheck-installed
if [ ! -f "$stamp" ] || [ pyproject.toml -nt "$stamp" ]; then
  .venv/bin/python -m pip install -q --disable-pip-version-check --upgrade pip
  .venv/bin/python -m pip install -q --disable-pip-version-check -e ".[test]"
  touch "$stamp"
fi
.venv/bin/shadowcheck doctor
