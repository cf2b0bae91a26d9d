#!/usr/bin/env bash
# Creates (or reuses) a virtual environment and installs torchrl_fusion into it.
#
#   VENV=<path>        where the environment lives (default: .venv in the repository)
#   PYTHON=<python>    interpreter used to create it (default: python3)
#   TORCH_SPEC=<spec>  torch requirement installed when the environment has no torch yet
#                      (default: torch==2.13.0, the CPU build that lies on this project's machines).
#
# A GPU user installs the torch build of their choice into the environment first
# (e.g. `.venv/bin/pip install torch --index-url <their CUDA index>`): an importable
# torch is never replaced, because the package's torch requirement is a range.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
VENV="${VENV:-.venv}"
PYTHON="${PYTHON:-python3}"
TORCH_SPEC="${TORCH_SPEC:-torch==2.13.0}"

if [ ! -x "$VENV/bin/python" ]; then
    echo "[setup] creating virtual environment in $VENV"
    "$PYTHON" -m venv "$VENV"
fi
PIP=("$VENV/bin/python" -m pip --disable-pip-version-check -q)
if ! "$VENV/bin/python" -c "import torch" >/dev/null 2>&1; then
    echo "[setup] installing $TORCH_SPEC"
    "${PIP[@]}" install "$TORCH_SPEC"
fi
echo "[setup] installing torchrl_fusion and its dependencies"
"${PIP[@]}" install -e ".[test]"
"$VENV/bin/python" -c "import torch, torchrl, torchrl_fusion; print(f'[setup] torch {torch.__version__}, torchrl {torchrl.__version__}, torchrl_fusion {torchrl_fusion.__version__}')"
