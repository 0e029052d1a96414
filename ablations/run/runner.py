"""`run_matrix`: validate, run what is missing (resumable), record, report.

Resume semantics (docs/ablations.md): a run whose id has a row with status ok or diverged is
finished and skipped; failed and timeout runs are retried on the next invocation (they may be
transient or fixed since); `force=True` reruns every selected run. Only the parent writes the
store, one transaction per finished run, so a kill loses only the runs in flight. An exclusive
lock (fcntl) on the output folder stops two `ablate` processes from writing it at once.
"""

from __future__ import annotations

import fcntl
import os
import sys
import threading
import time
from collections import Counter
from collections.abc import Callable, Iterable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from ablations.errors import UsageError
from ablations.gates.bars import propose_bars, saturation_warnings
from ablations.gates.baseline import (
    BAD_VERDICTS,
    Change,
    compare_to_baseline,
    format_changes,
    load_baseline,
    unmatched_runs,
)
from ablations.gates.check import BarResult, check_bars, format_check, load_thresholds
from ablations.matrix.estimate import PlanRow, est_notes, est_text, estimates, fmt_s
from ablations.matrix.plan import NO_DATA_ID, Plan, build_plan
from ablations.run.command_trainer import MethodRouter
from ablations.run.env import REPO_ROOT, environment, git_state
from ablations.run.executors import make_executor, threads_per_worker
from ablations.run.folder import remove_stale
from ablations.run.progress import Progress
from ablations.run.trainer import RunSpec, Trainer
from ablations.store import STORE_NAME, Store

__all__ = [
    "run_matrix",
    "Summary",
    "PlanRow",
    "LockedError",
    "format_plan",
    "RUNS_DIR",
]

RUNS_DIR = "runs"
GT_DIR = "gt"
HEARTBEAT_S = 2.0  # the session clock's period: a killed invocation loses at most this


class LockedError(UsageError):
    """Another process holds the output folder."""


@dataclass
class Summary:
    matrix: str
    matrix_path: Path
    out_dir: Path
    plan: list[PlanRow]
    ran: int = 0
    skipped: int = 0
    left: int = 0
    counts: dict[str, int] = field(default_factory=dict)  # status -> runs of the selection
    report: Path | None = None  # index.html
    wall_s: float = 0.0
    dry_run: bool = False
    changes: list[Change] | None = None  # against --baseline
    baseline_report: Path | None = None  # OUT/baseline.md
    baseline_unmatched: int = 0  # selected runs without an ok baseline run to compare with
    threads: int = 1  # torch threads per run (part of the ids)
    workers: int = 1  # runs in flight at once (the dry run's wall-time estimate)
    warnings: list[str] = field(
        default_factory=list
    )  # metrics at their bound (ablations.gates.bars)
    bars: list[BarResult] | None = None  # --check
    check_report: Path | None = None  # OUT/check.md
    proposed: Path | None = None  # --propose-bars
    missing: list[str] = field(default_factory=list)  # dataset folders and files not found

    @property
    def regressions(self) -> int:
        """Rows of the baseline check that are regressed or failed (0 without --baseline)."""
        return sum(c.verdict in BAD_VERDICTS for c in self.changes or [])

    @property
    def baseline_empty(self) -> bool:
        """--baseline compared nothing: no selected run matched an ok baseline run."""
        return self.changes is not None and not self.changes

    @property
    def failed_bars(self) -> int:
        return sum(b.verdict == "fail" for b in self.bars or [])

    @property
    def exit_code(self) -> int:
        """1 when a check failed (a regression, a baseline that matched nothing, a bar)."""
        return 1 if self.regressions or self.baseline_empty or self.failed_bars else 0


@contextmanager
def _locked(out_dir: Path) -> Iterator[None]:
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        fd = os.open(out_dir / ".lock", os.O_RDWR | os.O_CREAT, 0o644)
    except OSError as e:  # a path under a file, no permission, a read-only file system
        why = e.strerror or type(e).__name__
        raise UsageError(f"--out {out_dir}: cannot create or write the folder ({why})") from e
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError as e:
            raise LockedError(f"{out_dir}: another `ablate` is writing this folder") from e
        yield
    finally:
        os.close(fd)


@contextmanager
def _session_clock(path: Path, session: int, runs_done: Callable[[], int]) -> Iterator[None]:
    """Update the session's wall time every HEARTBEAT_S from a thread with its own SQLite
    connection: without it, an invocation killed before its first run ended kept no time."""
    stop = threading.Event()

    def beat() -> None:
        with Store(path) as store:
            while not stop.wait(HEARTBEAT_S):
                store.touch_session(session, runs_done())

    thread = threading.Thread(target=beat, name="ablate-session-clock", daemon=True)
    thread.start()
    try:
        yield
    finally:
        stop.set()
        thread.join()


def matrix_path_label(path: Path) -> str:
    """How the store names a matrix file: relative to the repository when it lies inside it (a
    committed store must not carry the folder of the clone that wrote it), else as given."""
    resolved = Path(path).resolve()
    if resolved.is_relative_to(REPO_ROOT):
        return resolved.relative_to(REPO_ROOT).as_posix()
    return str(path)


def _execute(
    plan: Plan,
    todo: list[RunSpec],
    out_dir: Path,
    store: Store,
    executor: Any,
    progress: Progress,
    force: bool,
    started: float,
) -> Counter:
    m = plan.matrix
    run_root = out_dir / RUNS_DIR
    run_root.mkdir(exist_ok=True)
    store.record_matrix(m.name, matrix_path_label(m.path), m.text, m.hash)
    git = git_state()
    session = store.start_session(m.name, m.hash, environment(), started=started)
    done: Counter = Counter()
    try:
        with _session_clock(store.path, session, lambda: sum(done.values())):
            for spec, outcome in executor.map(todo, run_root, git, on_start=progress.start):
                store.record_run(spec, outcome, m.name)
                done[outcome.status] += 1
                store.touch_session(session, sum(done.values()))
                progress.finish(spec, outcome)
    finally:
        store.touch_session(session, sum(done.values()))
    return done


def run_matrix(
    path: str | Path,
    out_dir: str | Path,
    *,
    workers: int | None = 1,
    executor: str = "local",
    address: str | None = None,
    only: Iterable[str] | None = None,
    scenes: Iterable[str] | None = None,
    seeds: Iterable[int] | None = None,
    sets: Iterable[str] | Mapping[str, Any] | None = None,
    force: bool = False,
    dry_run: bool = False,
    report_only: bool = False,
    trainer: Trainer | None = None,
    progress: bool = True,
    report: bool = True,
    baseline: str | Path | None = None,
    tolerance_pct: float = 5.0,
    threads: int | str = 1,
    check: str | Path | None = None,
    propose: str | Path | None = None,
    sigmas: float = 3.0,
) -> Summary:
    """Validate the whole matrix, run the selected runs not yet finished, rebuild the report.

    `trainer=None` is the real ReconTrainer. `workers=None` with the Ray executor keeps as many
    runs in flight as the cluster has CPUs. `threads`: torch threads per run, a number or
    "auto" (the cores split evenly between the workers); it is part of the run ids. Raises
    MatrixError (bad matrix or options), UsageError (a busy or unwritable folder, bad options,
    no store at `baseline`, a malformed `check` file); a run's failure is recorded. With
    `baseline` (an output folder of an earlier matrix run) the selection is compared with it
    (ablations/gates/baseline.py) into OUT/baseline.md; with `check` (a threshold file) its bars are
    checked (ablations/gates/check.py) into OUT/check.md; `propose` writes bars from the store
    (ablations/gates/bars.py, `sigmas` standard deviations beyond the mean).
    """
    t0 = time.time()
    _check_options(workers, tolerance_pct, sigmas, propose)
    if propose is not None and dry_run:
        raise UsageError(
            "--propose-bars reads the store: leave out --dry-run (or use --report-only)"
        )
    if trainer is None:
        from ablations.run.recon_trainer import ReconTrainer

        trainer = ReconTrainer()
    # runs of command variants go to the command trainer, the rest to `trainer`
    trainer = MethodRouter(trainer)
    n_threads = _threads(threads, executor, workers)
    plan = build_plan(
        path, trainer, sets=sets, only=only, scenes=scenes, seeds=seeds, threads=n_threads,
        require_data=not dry_run,
    )  # fmt: skip
    bars = load_thresholds(check, plan) if check is not None else None
    base = load_baseline(baseline) if baseline is not None and not dry_run else None
    out_dir = Path(out_dir)
    summary = Summary(plan.matrix.name, plan.matrix.path, out_dir, [], dry_run=dry_run)
    summary.threads = n_threads
    summary.workers = workers or 1
    summary.missing = list(plan.missing)
    if dry_run:  # reads the store if there is one, writes nothing
        summary.plan = _dry_plan(plan, out_dir / STORE_NAME, force)
        return summary
    with _locked(out_dir), Store(out_dir / STORE_NAME) as store:
        summary.plan = estimates(plan, store, force)
        due = [r.spec for r in summary.plan if r.will_run]
        todo = [] if report_only else due
        summary.skipped = len(plan.selected) - len(due)  # finished before, not rerun
        summary.left = len(due) - len(todo)  # due, but --report-only
        _tidy(out_dir / RUNS_DIR, store, todo, force)
        if todo:
            ex = make_executor(executor, trainer, workers, address, n_threads)
            # recon's own step bar only where it can redraw in place, below the matrix bar
            per_run_bar = progress and workers == 1 and sys.stderr.isatty()
            specs = [_prepare(s, out_dir, per_run_bar) for s in todo]
            summary.ran = _run_all(plan, specs, out_dir, store, ex, force, progress, workers, t0)
        records = store.planned(plan.runs)
        selected = {s.run_id for s in plan.selected}
        summary.counts = dict(Counter(r.status for k, r in records.items() if k in selected))
        summary.warnings = saturation_warnings(plan, records)
        if report:
            from ablations.report.build import build_report

            _write_missing_gt(trainer, plan, records, out_dir)
            summary.report = build_report(
                plan, store, out_dir, say=_report_say if progress else None
            )
        _compare(summary, plan, records, base, baseline, tolerance_pct)
        _check(summary, plan, records, bars, check)
        if propose is not None:
            summary.proposed = _propose(plan, records, sigmas, out_dir / STORE_NAME, propose)
    summary.wall_s = time.time() - t0
    return summary


def _write_missing_gt(trainer: Any, plan: Plan, records: dict, out_dir: Path) -> None:
    """The GT mesh of each scene with recorded runs, where the output folder lacks it (a
    committed report keeps only its preview; the pictures measure against the full mesh): the
    trainer's optional write_gt (Trainer.resolve's docstring)."""
    write = getattr(trainer, "write_gt", None)
    if write is None:
        return
    done: set[str] = set()
    for s in plan.runs:
        if s.scene_key not in done and s.run_id in records:
            done.add(s.scene_key)
            write(_prepare(s, out_dir, False))


def _tidy(run_root: Path, store: Store, todo: list[RunSpec], force: bool) -> None:
    """Leftovers of a killed session (the lock says none is running), before anything reads
    or writes the run folders: a half-swapped folder is put back, and the partial folders of
    runs that start afresh (--force) or that are finished and will not run now are deleted."""
    if not run_root.is_dir():
        return
    todo_ids = {s.run_id for s in todo}
    finished = [k for k, r in store.runs().items() if r.finished_ok and k not in todo_ids]
    remove_stale(run_root, sorted(todo_ids) if force else [], finished)


def _check_options(workers, tolerance_pct, sigmas, propose) -> None:
    if workers is not None and workers < 1:
        raise UsageError(f"--workers must be at least 1, got {workers}")
    if tolerance_pct < 0:
        raise UsageError(f"--tolerance must be at least 0 (percent), got {tolerance_pct}")
    if not sigmas > 0:
        raise UsageError(f"--sigmas must be above 0, got {sigmas}")
    if propose is not None and not Path(propose).parent.is_dir():
        raise UsageError(f"--propose-bars {propose}: no folder {Path(propose).parent} to write in")


def _threads(threads: int | str, executor: str, workers: int | None) -> int:
    """Torch threads per run: a number, or "auto" = the cores split between the local
    workers (a Ray task gets 1)."""
    if threads == "auto":
        return threads_per_worker(workers or 1) if executor == "local" else 1
    if isinstance(threads, bool) or not isinstance(threads, int) or threads < 1:
        raise UsageError(
            f"--threads must be a whole number of at least 1 or 'auto', got {threads!r}"
        )
    return threads


def _compare(summary: Summary, plan: Plan, records, base, baseline, tolerance_pct) -> None:
    """--baseline: the comparison into OUT/baseline.md (ablations/gates/baseline.py)."""
    if base is None:
        return
    from ablations.report.build import write_atomic

    selected = [records[s.run_id] for s in plan.selected if s.run_id in records]
    chosen = {r.id: r for r in selected}
    changes = compare_to_baseline(plan.selected, chosen, base, plan.matrix.metrics, tolerance_pct)
    summary.changes, summary.baseline_report = changes, summary.out_dir / "baseline.md"
    summary.baseline_unmatched = unmatched_runs(plan.selected, base)
    text = format_changes(changes, baseline, tolerance_pct, summary.baseline_unmatched)
    write_atomic(summary.baseline_report, text)


def _check(summary: Summary, plan: Plan, records, bars, path) -> None:
    """--check: every bar against the store, into OUT/check.md (ablations/gates/check.py)."""
    if bars is None:
        return
    from ablations.report.build import write_atomic

    summary.bars = check_bars(bars, plan, records)
    summary.check_report = summary.out_dir / "check.md"
    write_atomic(summary.check_report, format_check(summary.bars, bars, path, summary.warnings))


def _propose(plan: Plan, records, sigmas: float, store_path: Path, out: str | Path) -> Path:
    """--propose-bars: a threshold file from the store, written atomically."""
    from ablations.report.build import write_atomic

    text = propose_bars(plan, records, sigmas, store_path)
    try:
        write_atomic(Path(out), text)
    except OSError as e:
        raise UsageError(f"--propose-bars {out}: cannot write it ({e.strerror})") from e
    return Path(out)


def _dry_plan(plan: Plan, store_path: Path, force: bool) -> list[PlanRow]:
    if not store_path.exists():
        return estimates(plan, None, force)
    with Store(store_path, readonly=True) as store:
        return estimates(plan, store, force)


def _run_all(
    plan: Plan,
    specs: list[RunSpec],
    out_dir: Path,
    store: Store,
    ex: Any,
    force: bool,
    progress: bool,
    workers: int | None,
    started: float,
) -> int:
    n = len(plan.selected)
    slots = workers or getattr(ex, "workers", None) or 1
    bars = Progress(n, n - len(specs), slots, progress)
    try:
        return sum(_execute(plan, specs, out_dir, store, ex, bars, force, started).values())
    finally:
        bars.close()


def _report_say(step: str) -> None:
    """The report build's steps, one plain line each (the matrix's bars are closed by then)."""
    print(f"report: {step}", file=sys.stderr, flush=True)


def _prepare(spec: RunSpec, out_dir: Path, progress: bool) -> RunSpec:
    gt = (out_dir / GT_DIR / f"{spec.scene_key}.ply").resolve()
    return replace(spec, gt_path=gt, progress=progress)


def makespan(seconds: list[float], workers: int) -> float:
    """Wall seconds of runs taking `seconds` on `workers` parallel workers, each run going to
    the first free worker, longest first (the runner hands runs out as workers free up; its
    order differs, so this is an estimate). Example: [3, 2, 2, 1] on 2 workers gives 4."""
    loads = [0.0] * max(1, workers)
    for s in sorted(seconds, reverse=True):
        loads[loads.index(min(loads))] += s
    return max(loads)


def format_plan(summary: Summary) -> str:
    """The --dry-run listing: one line per selected run, then the totals."""
    head = f"{'id':16}  {'variant':14}  {'scene':24}  {'seed':>4}  {'status':8}  {'estimate':>10}"
    threads = f"{summary.threads} torch thread{'s' * (summary.threads != 1)} per run"
    lines = [f"matrix {summary.matrix!r} ({summary.matrix_path}), {threads}", head]
    for r in summary.plan:
        status = r.status or "-"
        if r.will_run and r.status:
            status += "*"
        lines.append(
            f"{r.spec.run_id:16}  {r.spec.variant:14}  {r.spec.scene_key:24}  "
            f"{r.spec.seed:>4}  {status:8}  {est_text(r):>10}"
        )
    todo = [r for r in summary.plan if r.will_run]
    known = [r.est_s for r in todo if r.est_s is not None]
    if not todo:
        total = "none, nothing to run"
    else:
        total = f"~{fmt_s(sum(known))}" if known else "unknown (no finished runs yet)"
    if known and summary.workers > 1:
        total += (
            f" of runs, ~{fmt_s(makespan(known, summary.workers))} with {summary.workers} workers"
        )
    if known and len(known) < len(todo):
        total += f" for {len(known)} of them"
    lines.append(
        f"{len(summary.plan)} runs selected, {len(summary.plan) - len(todo)} finished, "
        f"{len(todo)} to run (* = rerun); estimated time: {total}"
    )
    if summary.missing:
        lines.append(
            f"missing data ({len(summary.missing)}; runs {NO_DATA_ID}: without it `ablate` stops "
            "before it runs anything):"
        )
        lines += [f"  {m}" for m in summary.missing]
    return "\n".join(lines + est_notes(todo))
