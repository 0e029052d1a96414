#!/usr/bin/env bash
# The main job on the bundled default: the quick ablation matrix on synthetic scenes.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
# two workers of one torch thread each: the two cores, without threads waiting on each other
exec .venv/bin/ablate --matrix quick.yaml --workers 2 "$@"
