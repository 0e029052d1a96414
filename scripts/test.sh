#!/usr/bin/env bash
# The test command: set-up, lint, then the fast test tier. Extra arguments go to pytest
# (e.g. `bash scripts/test.sh -m slow` for the slow tier, `-n 0` for one process).
# pytest-xdist runs one worker per core and keeps each test file on one worker (--dist loadfile),
# so a file's module fixtures are built once; tests/conftest.py splits the cores' torch threads.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
.venv/bin/ruff format --check .
.venv/bin/ruff check .
.venv/bin/python -m pytest -q -n auto --dist loadfile --durations=15 "$@"
