#!/usr/bin/env bash
# Create .venv at the repository root and install the package (idempotent, quick when unchanged).
#   scripts/setup.sh            # package + dev tools
#   EXTRAS=dev,ray scripts/setup.sh
set -euo pipefail
cd "$(dirname "$0")/.."
EXTRAS="${EXTRAS:-dev}"
PY="${PYTHON:-python3}"
if [ ! -x .venv/bin/python ]; then
  "$PY" -m venv .venv
fi
VPY=.venv/bin/python
# torch first, pinned: an unpinned torch would pull a multi-GB CUDA build.
if ! "$VPY" -c "import torch, sys; sys.exit(0 if torch.__version__.startswith('2.13.0') else 1)" 2>/dev/null; then
  "$VPY" -m pip install -q --upgrade pip
  "$VPY" -m pip install -q torch==2.13.0
fi
stamp=".venv/.loat_graph-setup-$(cat pyproject.toml | sha256sum | cut -c1-16)-${EXTRAS//,/_}"
if [ ! -f "$stamp" ]; then
  "$VPY" -m pip install -q -e ".[${EXTRAS}]"
  rm -f .venv/.loat_graph-setup-*
  touch "$stamp"
fi
echo "setup: .venv ready ($("$VPY" -c 'import torch, loat_graph; print("torch", torch.__version__, "loat_graph", loat_graph.__version__)'))"
