#!/usr/bin/env bash
# The whole study (docs/results.md): set up, then train every learned method with 3 seeds under
# one wall-clock budget, select on val, evaluate on test, write docs/results.{md,json}, release
# the best seed of each method to data/checkpoints/. Extra arguments go to scripts/study.py.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
export HF_HUB_OFFLINE=1 TRANSFORMERS_OFFLINE=1
.venv/bin/python scripts/study.py "$@"
