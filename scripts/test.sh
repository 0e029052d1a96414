#!/usr/bin/env bash
# The test command: set-up, lint, then the fast test tier. Extra arguments go to pytest
# (e.g. `bash scripts/test.sh -m slow` for the slow tier).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
.venv/bin/ruff format --check .
.venv/bin/ruff check .
.venv/bin/python -m pytest -q "$@"
