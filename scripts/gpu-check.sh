#!/usr/bin/env bash
# The CUDA checks, for a machine with an NVIDIA GPU (about 8 minutes on one H100):
#   1. the `gpu`-marked tests (CUDA against the CPU reference, determinism of the CUDA path);
#   2. `python -m bench encoding` and `python -m bench recon_quality` on CUDA;
#   3. one default run, `recon-train --scene csg-object` on CUDA, with its curve.
# It uses the Python it finds (PYTHON, else python3) and does not install anything: a GPU image
# brings its own CUDA build of torch. The project's other dependencies must import; the script
# names any that do not. Figures go to ${OUT:-runs/gpu-check}/ (JSON lines and the run folder).
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
OUTDIR=${OUT:-runs/gpu-check}
mkdir -p "$OUTDIR"
export PYTHONPATH="$PWD${PYTHONPATH:+:$PYTHONPATH}" PYTHONUNBUFFERED=1

missing=$("$PY" - <<'PY'
import importlib
names = ["torch", "numpy", "scipy", "skimage", "trimesh", "pydantic", "yaml", "tqdm", "open3d"]
print(" ".join(n for n in names if importlib.util.find_spec(n) is None))
PY
)
if [ -n "$missing" ]; then
  echo "gpu-check: missing Python packages: $missing (install them, or carry them as wheels)"
  exit 2
fi
"$PY" -c "import torch, sys; ok = torch.cuda.is_available(); print('gpu-check:', torch.__version__, torch.cuda.get_device_name(0) if ok else 'no CUDA device'); sys.exit(0 if ok else 2)"

t0=$(date +%s)
"$PY" -m pytest -q -m gpu -p no:cacheprovider tests 2>&1 | tee "$OUTDIR/gpu-tests.log"
"$PY" -m bench encoding --device cuda | tee "$OUTDIR/bench-encoding.jsonl"
"$PY" -m bench recon_quality --set device=cuda --out "$OUTDIR/recon_quality" | tee "$OUTDIR/bench-recon_quality.jsonl"
"$PY" -m recon.cli --scene csg-object --set device=cuda --out "$OUTDIR/default-run" | tee "$OUTDIR/default-run.log"
echo "gpu-check: done in $(( $(date +%s) - t0 )) s"
