#!/usr/bin/env bash
# Set up (package, dev and ray extras), then run the whole test suite, slow tests included.
set -euo pipefail
cd "$(dirname "$0")/.."
EXTRAS=dev,ray scripts/setup.sh
export HF_HUB_OFFLINE=1 TRANSFORMERS_OFFLINE=1
.venv/bin/python -m pytest -q "$@"
