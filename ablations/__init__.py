"""The ablation harness: matrix files, a resumable runner, the SQLite store and the report.

Python entry point: `ablations.run_matrix(path, out_dir, ...) -> Summary` (run/runner.py);
command line: `ablate --matrix paper.yaml` (see cli.py and docs/ablations.md).
"""

from __future__ import annotations

from ablations.matrix.model import MatrixError
from ablations.run.runner import LockedError, Summary, run_matrix
from ablations.run.trainer import RunOutcome, RunSpec, Trainer

__all__ = [
    "run_matrix",
    "Summary",
    "MatrixError",
    "LockedError",
    "Trainer",
    "RunSpec",
    "RunOutcome",
]
