"""`ablate --matrix paper.yaml [...]`: validate, run what is missing, write the report.

Exit codes: 0 done (failed runs are recorded results, listed in the summary), 1 a regression
against --baseline (OUT/baseline.md lists it), 2 bad input (a one-line message per problem, no
traceback), 130 interrupted (rerun to resume).
"""

from __future__ import annotations

import argparse
import sys
from collections import Counter
from pathlib import Path

from ablations.matrix import MatrixError, parse_matrix, resolve_matrix_path
from ablations.runner import LockedError, Summary, format_plan, run_matrix
from ablations.trainer import TrainerLoadError, load_trainer
from schema import ConfigError

__all__ = ["main", "build_parser"]


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="ablate",
        description="Run an ablation matrix (resumable) and write tables, charts and pictures.",
    )
    p.add_argument("--matrix", required=True, help="matrix YAML, or a bundled name (paper, quick)")
    p.add_argument("--out", help="output folder (default: reports/<matrix name>/)")
    p.add_argument("--workers", type=int, help="runs in parallel (local: 1; ray: cluster CPUs)")
    p.add_argument("--executor", choices=("local", "ray"), default="local")
    p.add_argument("--address", help="Ray cluster address (--executor ray; default: local Ray)")
    p.add_argument("--only", nargs="+", metavar="ID", help="run only these variant ids")
    p.add_argument("--scenes", nargs="+", metavar="SCENE", help="run only these scenes")
    p.add_argument("--seeds", nargs="+", type=int, metavar="N", help="run only these seeds")
    p.add_argument(
        "--set", dest="sets", action="extend", nargs="+", default=[], metavar="KEY=VALUE",
        help="config overrides for every variant (changes the run ids)",
    )  # fmt: skip
    p.add_argument("--dry-run", action="store_true", help="print the plan and exit")
    p.add_argument("--report-only", action="store_true", help="rebuild the report from the store")
    p.add_argument("--force", action="store_true", help="rerun the selected runs even if finished")
    p.add_argument(
        "--baseline", metavar="DIR",
        help="an earlier output folder: compare with it by variant, scene and seed; exit 1 on a "
        "regression (OUT/baseline.md)",
    )  # fmt: skip
    p.add_argument(
        "--tolerance", type=float, default=5.0, metavar="PCT",
        help="with --baseline: how much worse than the baseline mean counts as a regression, "
        "in percent (default 5)",
    )  # fmt: skip
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.add_argument(
        "--trainer", metavar="MODULE:ATTR",
        help="trainer class or factory, for tests and plugins (default: the recon core)",
    )  # fmt: skip
    return p


def _default_out(matrix: str) -> Path:
    return Path("reports") / parse_matrix(resolve_matrix_path(matrix)).name


def _print_summary(s: Summary) -> None:
    counts = ", ".join(f"{k} {v}" for k, v in sorted(s.counts.items())) or "no runs recorded"
    print(
        f"ablate: matrix {s.matrix!r}: ran {s.ran}, skipped {s.skipped} finished"
        f"{f', left {s.left} to run (--report-only)' if s.left else ''}; "
        f"selection: {counts} ({s.wall_s:.1f} s)"
    )
    if s.report is not None:
        print(f"ablate: report: {s.report} (and {s.report.with_suffix('.md')})")
    if s.changes is not None:
        n = Counter(c.verdict for c in s.changes)
        counts = ", ".join(f"{v} {n[v]}" for v in ("regressed", "failed", "improved", "same"))
        print(f"ablate: against the baseline: {counts} ({s.baseline_report})")


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        trainer = load_trainer(args.trainer) if args.trainer else None
        out = Path(args.out) if args.out else _default_out(args.matrix)
        if args.executor == "local" and args.workers is None:
            args.workers = 1
        summary = run_matrix(
            args.matrix, out, workers=args.workers, executor=args.executor,
            address=args.address, only=args.only, scenes=args.scenes, seeds=args.seeds,
            sets=args.sets, force=args.force, dry_run=args.dry_run,
            report_only=args.report_only, trainer=trainer, progress=not args.no_progress,
            baseline=args.baseline, tolerance_pct=args.tolerance,
        )  # fmt: skip
    except MatrixError as e:
        for line in str(e).splitlines():
            print(f"ablate: error: {line}", file=sys.stderr)
        return 2
    except (ConfigError, TrainerLoadError, LockedError, ValueError, RuntimeError) as e:
        print(f"ablate: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("ablate: interrupted; finished runs are saved, rerun to resume", file=sys.stderr)
        return 130
    if summary.dry_run:
        print(format_plan(summary))
        return 0
    _print_summary(summary)
    return 1 if summary.regressions else 0


if __name__ == "__main__":
    raise SystemExit(main())
