#!/usr/bin/env bash
# One-time (idempotent) set-up: Debian packages, a virtual environment, the Python packages.
# Re-running reuses what is installed: the venv is refreshed only when pyproject.toml or this
# script changes.
set -euo pipefail
cd "$(dirname "$0")/.."

need_apt=()
# open3d needs libusb at import time; the report test drives headless Chromium.
dpkg -s libusb-1.0-0 >/dev/null 2>&1 || need_apt+=(libusb-1.0-0)
dpkg -s libgomp1 >/dev/null 2>&1 || need_apt+=(libgomp1)
if [ "${SURFBENCH_NO_CHROMIUM:-0}" != 1 ]; then
  command -v chromium >/dev/null 2>&1 || need_apt+=(chromium)
fi
if [ ${#need_apt[@]} -gt 0 ]; then
  echo "setup: installing Debian packages: ${need_apt[*]}"
  SUDO=""; [ "$(id -u)" = 0 ] || SUDO=sudo
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${need_apt[@]}"
fi

PY=${PYTHON:-python3}
[ -x .venv/bin/python ] || "$PY" -m venv .venv
stamp=.venv/.surfbench-installed
want=$(cat pyproject.toml scripts/setup.sh | sha256sum | cut -d' ' -f1)
if [ ! -f "$stamp" ] || [ "$(cat "$stamp")" != "$want" ]; then
  echo "setup: installing Python packages into .venv"
  # torch first, pinned to the CPU build on this machine's disk; the project's range admits it.
  .venv/bin/pip install -q torch==2.13.0
  .venv/bin/pip install -q -e '.[dev,ray]'
  echo "$want" > "$stamp"
fi
# A real import, not a package list: open3d fails here when a system library is missing.
.venv/bin/python -c "import open3d, pycolmap, torch, trimesh, skimage" \
  || { echo "setup: an import failed (see above)"; exit 1; }
# The compiled CPU kernels (hash grid, softplus; kernels/), into $SURFBENCH_CACHE/kernels:
# about 20 s the first time, nothing once built. Without a compiler the PyTorch paths run.
.venv/bin/python -m kernels \
  || echo "setup: the compiled kernels did not build (see above); the PyTorch paths will run"
