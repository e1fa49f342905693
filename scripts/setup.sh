#!/usr/bin/env bash
# Set up symslip on a fresh machine: system Fortran compiler (escnn's py3nj), a virtualenv with the
# CPU build of torch 2.13.0 and numpy<2 (lie-learn), and the package in editable mode.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
VENV=${VENV:-.venv}

if ! command -v gfortran >/dev/null 2>&1; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
    echo "[setup] installing gfortran (needed to build escnn's py3nj)"
    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq gfortran >/dev/null
  else
    echo "[setup] error: gfortran is missing. Install a Fortran compiler first, e.g." >&2
    echo "        sudo apt-get install -y gfortran      (Debian/Ubuntu)" >&2
    exit 1
  fi
fi
# Headless rendering of videos needs no display; ffmpeg comes from imageio-ffmpeg (pip).

if [ ! -x "$VENV/bin/python" ]; then
  "$PY" -m venv "$VENV"
fi
"$VENV/bin/python" -m pip install -q --upgrade pip wheel setuptools
# torch first and pinned: a plain 'torch' requirement may pull a multi-GB CUDA build.
"$VENV/bin/python" -m pip install -q "torch==2.13.0" "numpy<2"
"$VENV/bin/python" -m pip install -q -e ".[test]"
"$VENV/bin/python" -c "import symslip, escnn, pybullet, pinocchio, torchrl" 2>/dev/null
touch "$VENV/.symslip-installed"
echo "[setup] ready: $VENV"
