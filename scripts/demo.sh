#!/usr/bin/env bash
# The main job on a fresh machine: set up, then evaluate the agents on the test episodes of
# both suites and print the table (see README.md).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
export HF_HUB_OFFLINE=1 TRANSFORMERS_OFFLINE=1
.venv/bin/python scripts/demo.py "$@"
