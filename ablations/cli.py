"""`ablate --matrix paper.yaml [...]`: validate, run what is missing, write the report.

Exit codes: 0 done (failed runs are recorded results, listed in the summary), 1 a check failed
(a regression against --baseline or a baseline that matched no run: OUT/baseline.md; a bar of
--check: OUT/check.md), 2 bad input (a one-line message per problem, no traceback; a closed
output pipe too), 130 interrupted (rerun to resume). Anything else that escapes is a bug and
shows its traceback.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections import Counter
from pathlib import Path

from ablations.errors import UsageError
from ablations.gates.check import bar_text
from ablations.matrix.model import MatrixError, parse_matrix, resolve_matrix_path
from ablations.run.runner import Summary, format_plan, run_matrix
from ablations.run.trainer import TrainerLoadError, load_trainer
from schema import ConfigError

__all__ = ["main", "build_parser"]

_USER_ERRORS = (MatrixError, ConfigError, TrainerLoadError, UsageError)
_SHOWN_FAILURES = 10  # failed bars listed on the terminal (all of them are in check.md)


def _threads(text: str) -> int | str:
    if text == "auto":
        return text
    try:
        n = int(text)
    except ValueError:
        n = 0
    if n < 1:
        raise argparse.ArgumentTypeError(
            f"expected a whole number of at least 1 or 'auto', got {text!r}"
        )
    return n


# `ablate SUBCOMMAND --matrix M ...`: each a mode of `ablate --matrix M` over the store, with
# what it needs as a positional argument. `ablate --matrix M` stays the spelling of `run`.
SUBCOMMANDS = {
    "run": "validate, run what is missing, write the report (as `ablate --matrix M`)",
    "plan": "print the plan and its estimated time; run nothing (--dry-run)",
    "report": "rebuild the report from the store (--report-only)",
    "check": "hold the store to a threshold file's bars; exit 1 when one fails (OUT/check.md)",
    "compare": "compare the store with an earlier output folder; exit 1 on a regression",
    "propose-bars": "write bars proposed from the store, for a human to review and commit",
}
_POSITIONAL = {"check": ("check", "FILE.yaml"), "compare": ("baseline", "DIR"),
               "propose-bars": ("propose", "OUT.yaml")}  # fmt: skip


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The parser of `ablate --matrix M ...`, or of `ablate COMMAND` (SUBCOMMANDS)."""
    p = argparse.ArgumentParser(
        prog=f"ablate {command}" if command else "ablate",
        description=SUBCOMMANDS[command] if command else (
            "Run an ablation matrix (resumable) and write tables, charts and pictures. "
            f"Subcommands: {', '.join(SUBCOMMANDS)} (`ablate COMMAND --help`)."
        ),
    )  # fmt: skip
    if command in _POSITIONAL:
        dest, metavar = _POSITIONAL[command]
        p.add_argument(dest, metavar=metavar)
    whole = command in (None, "run")  # `ablate --matrix M`: every option
    p.add_argument("--matrix", required=True, help="matrix YAML, or a bundled name (paper, quick)")
    p.add_argument("--out", help="output folder (default: reports/<matrix name>/)")
    if whole or command == "plan":
        p.add_argument("--workers", type=int, help="runs in parallel (local: 1; ray: cluster CPUs)")
    p.add_argument(
        "--threads", type=_threads, default=1, metavar="N|auto",
        help="torch threads per run (default 1; auto: the cores split between the workers); "
        "part of the run ids, since the thread count changes the float sums",
    )  # fmt: skip
    if whole:
        p.add_argument("--executor", choices=("local", "ray"), default="local")
        p.add_argument("--address", help="Ray cluster address (--executor ray; default: local Ray)")
    p.add_argument("--only", nargs="+", metavar="ID", help="run only these variant ids")
    p.add_argument("--scenes", nargs="+", metavar="SCENE", help="run only these scenes")
    p.add_argument("--seeds", nargs="+", type=int, metavar="N", help="run only these seeds")
    p.add_argument(
        "--set", dest="sets", action="extend", nargs="+", default=[], metavar="KEY=VALUE",
        help="config overrides for every variant (changes the run ids)",
    )  # fmt: skip
    if command is None:
        p.add_argument("--dry-run", action="store_true", help="print the plan and exit")
        p.add_argument(
            "--report-only", action="store_true", help="rebuild the report from the store"
        )
    if whole:
        p.add_argument(
            "--force", action="store_true", help="rerun the selected runs even if finished"
        )
        p.add_argument(
            "--baseline", metavar="DIR",
            help="an earlier output folder: compare with it by variant, scene and seed; exit 1 on "
            "a regression (OUT/baseline.md)",
        )  # fmt: skip
    if whole or command == "compare":
        p.add_argument(
            "--tolerance", type=float, default=5.0, metavar="PCT",
            help="with a baseline: how much worse than the baseline mean counts as a regression, "
            "in percent (default 5)",
        )  # fmt: skip
    if whole:
        p.add_argument(
            "--check", metavar="FILE.yaml",
            help="a threshold file: hold each (variant, scene) to its bars; exit 1 when a bar "
            "fails (OUT/check.md)",
        )  # fmt: skip
        p.add_argument(
            "--propose-bars", dest="propose", metavar="OUT.yaml",
            help="write bars proposed from the store (mean ± --sigmas seed std) for a human to "
            "review and commit",
        )  # fmt: skip
    if whole or command == "propose-bars":
        p.add_argument(
            "--sigmas", type=float, default=3.0, metavar="K",
            help="proposed bars: how many seed standard deviations beyond the mean (default 3)",
        )  # fmt: skip
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.add_argument(
        "--trainer", metavar="MODULE:ATTR",
        help="trainer class or factory, for tests and plugins (default: the recon core)",
    )  # fmt: skip
    return p


def _mode(command: str | None, args: argparse.Namespace) -> argparse.Namespace:
    """The namespace `ablate --matrix M` would have for `ablate COMMAND`: its mode flags, and
    the defaults of the options the subcommand does not take. check, compare and propose-bars
    read the store without rebuilding the report (seconds, not minutes)."""
    defaults = vars(build_parser().parse_args(["--matrix", args.matrix]))
    full = {**defaults, **vars(args)}
    full["dry_run"] = command == "plan" or full.get("dry_run", False)
    full["report_only"] = command in ("report", "check", "compare", "propose-bars") or full.get(
        "report_only", False
    )
    full["report"] = command not in ("check", "compare", "propose-bars")
    return argparse.Namespace(**full)


def _default_out(matrix: str) -> Path:
    return Path("reports") / parse_matrix(resolve_matrix_path(matrix)).name


def _print_summary(s: Summary) -> None:
    counts = ", ".join(f"{k} {v}" for k, v in sorted(s.counts.items())) or "no runs recorded"
    print(
        f"ablate: matrix {s.matrix!r}: ran {s.ran}, skipped {s.skipped} finished"
        f"{f', left {s.left} to run (--report-only)' if s.left else ''}; "
        f"selection: {counts} ({s.wall_s:.1f} s)"
    )
    for w in s.warnings:
        print(f"ablate: warning: {w}", file=sys.stderr)
    if s.report is not None:
        print(f"ablate: report: {s.report} (and {s.report.with_suffix('.md')})")
    if s.baseline_empty:
        print(
            "ablate: against the baseline: nothing compared, no selected run matches an ok "
            f"baseline run by variant, scene and seed ({s.baseline_report})"
        )
    elif s.changes is not None:
        n = Counter(c.verdict for c in s.changes)
        counts = ", ".join(f"{v} {n[v]}" for v in ("regressed", "failed", "improved", "same"))
        print(f"ablate: against the baseline: {counts} ({s.baseline_report})")
    if s.bars is not None:
        n = Counter(b.verdict for b in s.bars)
        counts = ", ".join(f"{v} {n[v]}" for v in ("fail", "pass", "not selected"))
        print(f"ablate: check: {counts} ({s.check_report})")
        failed = [b for b in s.bars if b.verdict == "fail"]
        for b in failed[:_SHOWN_FAILURES]:
            print(f"ablate: check: FAIL {bar_text(b)}: {b.reason}")
        if len(failed) > _SHOWN_FAILURES:
            print(f"ablate: check: ... and {len(failed) - _SHOWN_FAILURES} more")
    if s.proposed is not None:
        print(f"ablate: proposed bars: {s.proposed} (review them, then commit)")


def _error(text: str) -> None:
    for line in text.splitlines() or [""]:
        print(f"ablate: error: {line}", file=sys.stderr)


def _run(args: argparse.Namespace) -> int:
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
            baseline=args.baseline, tolerance_pct=args.tolerance, threads=args.threads,
            check=args.check, propose=args.propose, sigmas=args.sigmas,
            report=getattr(args, "report", True),
        )  # fmt: skip
    except _USER_ERRORS as e:
        _error(str(e))
        return 2
    except KeyboardInterrupt:
        print("ablate: interrupted; finished runs are saved, rerun to resume", file=sys.stderr)
        return 130
    if summary.dry_run:
        print(format_plan(summary))
        return 0
    _print_summary(summary)
    return summary.exit_code


def _quiet_stdout() -> None:
    """After a broken pipe, point stdout at /dev/null so that the interpreter's final flush
    does not fail again (the Python docs' recipe for SIGPIPE)."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (AttributeError, OSError, ValueError):  # a stdout without a file descriptor
        pass


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    command = argv[0] if argv and argv[0] in SUBCOMMANDS else None
    args = build_parser(command).parse_args(argv[1:] if command else argv)
    if command is not None:
        args = _mode(command, args)
    try:
        return _run(args)
    except BrokenPipeError:  # `ablate ... | head`: the reader left
        _quiet_stdout()
        try:
            _error("the output was closed before ablate finished writing it (broken pipe)")
        except BrokenPipeError:
            pass
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
