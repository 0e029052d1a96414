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
import time
from collections import Counter
from collections.abc import Iterable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from ablations.baseline import (
    BAD_VERDICTS,
    Change,
    compare_to_baseline,
    format_changes,
    load_baseline,
)
from ablations.env import environment, git_state
from ablations.executors import make_executor, remove_stale
from ablations.plan import Plan, build_plan
from ablations.progress import Progress
from ablations.store import STORE_NAME, Store
from ablations.trainer import RunSpec, Trainer

__all__ = [
    "run_matrix",
    "run_seconds",
    "Summary",
    "PlanRow",
    "LockedError",
    "format_plan",
    "RUNS_DIR",
]

RUNS_DIR = "runs"
GT_DIR = "gt"


class LockedError(RuntimeError):
    """Another process holds the output folder."""


@dataclass(frozen=True)
class PlanRow:
    spec: RunSpec
    status: str | None  # status in the store, None when never run
    will_run: bool
    est_s: float | None  # estimated seconds (from finished runs), None when unknown
    steps: int | None  # train.steps of the resolved config, when it has one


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

    @property
    def regressions(self) -> int:
        """Rows of the baseline check that are regressed or failed (0 without --baseline)."""
        return sum(c.verdict in BAD_VERDICTS for c in self.changes or [])


@contextmanager
def _locked(out_dir: Path) -> Iterator[None]:
    out_dir.mkdir(parents=True, exist_ok=True)
    fd = os.open(out_dir / ".lock", os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError as e:
            raise LockedError(f"{out_dir}: another `ablate` is writing this folder") from e
        yield
    finally:
        os.close(fd)


def _steps(spec: RunSpec) -> int | None:
    steps = (spec.config.get("train") or {}).get("steps")
    return int(steps) if isinstance(steps, int) else None


def run_seconds(rec: Any) -> float | None:
    """What a run costs to redo: train + extraction + evaluation (geometry and held-out
    rendering) seconds from its cost figures (train_s adds up over resumes), else its wall
    time. wall_s alone understates a run that resumed from a checkpoint (it counts only the
    last invocation); the prior's build (prior_s) is left out: the cache builds it once per
    scene."""
    parts = [rec.cost.get(k) for k in ("train_s", "extract_s", "geometry_s", "eval_s")]
    if isinstance(parts[0], (int, float)) and parts[0] > 0:
        return float(sum(p for p in parts if isinstance(p, (int, float))))
    return rec.wall_s or None


def _estimates(plan: Plan, store: Store | None, force: bool) -> list[PlanRow]:
    """Estimated cost (`run_seconds`): the run's own record, else the mean of the same variant
    and scene's, else seconds per step over all finished runs times this run's steps."""
    records = store.runs() if store is not None else {}
    ok = [(r, run_seconds(r)) for r in records.values() if r.status == "ok"]
    ok = [(r, s) for r, s in ok if s]
    per_step = [s / r.config["train"]["steps"] for r, s in ok if _has_steps(r.config)]
    sps = sum(per_step) / len(per_step) if per_step else None
    rows = []
    for spec in plan.selected:
        rec = records.get(spec.run_id)
        same = [s for r, s in ok if r.variant == spec.variant and r.scene_key == spec.scene_key]
        steps = _steps(spec)
        est = run_seconds(rec) if rec is not None else None
        if est is None and same:
            est = sum(same) / len(same)
        if est is None and sps is not None and steps is not None:
            est = sps * steps
        will = force or rec is None or not rec.finished_ok
        rows.append(PlanRow(spec, rec.status if rec else None, will, est, steps))
    return rows


def _has_steps(cfg: dict) -> bool:
    return isinstance((cfg.get("train") or {}).get("steps"), int) and cfg["train"]["steps"] > 0


def _execute(
    plan: Plan,
    todo: list[RunSpec],
    out_dir: Path,
    store: Store,
    executor: Any,
    progress: Progress,
    force: bool,
) -> Counter:
    m = plan.matrix
    run_root = out_dir / RUNS_DIR
    run_root.mkdir(exist_ok=True)
    # Leftovers of a killed session (the lock says none is running); --force starts afresh.
    remove_stale(run_root, [s.run_id for s in todo] if force else [])
    store.record_matrix(m.name, str(m.path), m.text, m.hash)
    git = git_state()
    session = store.start_session(m.name, m.hash, environment())
    done: Counter = Counter()
    try:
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
) -> Summary:
    """Validate the whole matrix, run the selected runs not yet finished, rebuild the report.

    `trainer=None` is the real ReconTrainer. `workers=None` with the Ray executor keeps as many
    runs in flight as the cluster has CPUs. Raises MatrixError (bad matrix or options),
    LockedError (folder busy), ValueError (bad executor/workers, no store at `baseline`); a
    run's failure is recorded. With `baseline` (an output folder of an earlier matrix run) the
    selection is compared with it (ablations/baseline.py) into OUT/baseline.md.
    """
    t0 = time.time()
    if workers is not None and workers < 1:
        raise ValueError(f"--workers must be at least 1, got {workers}")
    if trainer is None:
        from ablations.recon_trainer import ReconTrainer

        trainer = ReconTrainer()
    if tolerance_pct < 0:
        raise ValueError(f"--tolerance must be at least 0 (percent), got {tolerance_pct}")
    plan = build_plan(path, trainer, sets=sets, only=only, scenes=scenes, seeds=seeds)
    base = load_baseline(baseline) if baseline is not None and not dry_run else None
    out_dir = Path(out_dir)
    summary = Summary(plan.matrix.name, plan.matrix.path, out_dir, [], dry_run=dry_run)
    if dry_run:  # reads the store if there is one, writes nothing
        summary.plan = _dry_plan(plan, out_dir / STORE_NAME, force)
        return summary
    with _locked(out_dir), Store(out_dir / STORE_NAME) as store:
        summary.plan = _estimates(plan, store, force)
        due = [r.spec for r in summary.plan if r.will_run]
        todo = [] if report_only else due
        summary.skipped = len(plan.selected) - len(due)  # finished before, not rerun
        summary.left = len(due) - len(todo)  # due, but --report-only
        if todo:
            ex = make_executor(executor, trainer, workers, address)
            # recon's own step bar only where it can redraw in place, below the matrix bar
            per_run_bar = progress and workers == 1 and sys.stderr.isatty()
            specs = [_prepare(s, out_dir, per_run_bar) for s in todo]
            summary.ran = _run_all(plan, specs, out_dir, store, ex, force, progress, workers)
        records = store.runs([s.run_id for s in plan.selected])
        summary.counts = dict(Counter(r.status for r in records.values()))
        if report:
            from ablations.report import build_report

            summary.report = build_report(
                plan, store, out_dir, say=_report_say if progress else None
            )
        if base is not None:
            from ablations.report import write_atomic

            changes = compare_to_baseline(
                plan.selected, records, base, plan.matrix.metrics, tolerance_pct
            )
            summary.changes, summary.baseline_report = changes, out_dir / "baseline.md"
            text = format_changes(changes, baseline, tolerance_pct)
            write_atomic(summary.baseline_report, text)
    summary.wall_s = time.time() - t0
    return summary


def _dry_plan(plan: Plan, store_path: Path, force: bool) -> list[PlanRow]:
    if not store_path.exists():
        return _estimates(plan, None, force)
    with Store(store_path, readonly=True) as store:
        return _estimates(plan, store, force)


def _run_all(
    plan: Plan,
    specs: list[RunSpec],
    out_dir: Path,
    store: Store,
    ex: Any,
    force: bool,
    progress: bool,
    workers: int | None,
) -> int:
    n = len(plan.selected)
    slots = workers or getattr(ex, "workers", None) or 1
    bars = Progress(n, n - len(specs), slots, progress)
    try:
        return sum(_execute(plan, specs, out_dir, store, ex, bars, force).values())
    finally:
        bars.close()


def _report_say(step: str) -> None:
    """The report build's steps, one plain line each (the matrix's bars are closed by then)."""
    print(f"report: {step}", file=sys.stderr, flush=True)


def _prepare(spec: RunSpec, out_dir: Path, progress: bool) -> RunSpec:
    gt = (out_dir / GT_DIR / f"{spec.scene_key}.ply").resolve()
    return replace(spec, gt_path=gt, progress=progress)


def _fmt_s(s: float | None) -> str:
    if s is None:
        return "?"
    if s < 120:
        return f"{s:.0f} s"
    return f"{s / 60:.1f} min" if s < 7200 else f"{s / 3600:.1f} h"


def format_plan(summary: Summary) -> str:
    """The --dry-run listing: one line per selected run, then the totals."""
    head = f"{'id':16}  {'variant':14}  {'scene':24}  {'seed':>4}  {'status':8}  {'estimate':>10}"
    lines = [f"matrix {summary.matrix!r} ({summary.matrix_path})", head]
    for r in summary.plan:
        est = _fmt_s(r.est_s) if r.est_s is not None else f"{r.steps} steps" if r.steps else "?"
        status = r.status or "-"
        if r.will_run and r.status:
            status += "*"
        lines.append(
            f"{r.spec.run_id:16}  {r.spec.variant:14}  {r.spec.scene_key:24}  "
            f"{r.spec.seed:>4}  {status:8}  {est:>10}"
        )
    todo = [r for r in summary.plan if r.will_run]
    known = [r.est_s for r in todo if r.est_s is not None]
    if not todo:
        total = "none, nothing to run"
    else:
        total = f"~{_fmt_s(sum(known))}" if known else "unknown (no finished runs yet)"
    if known and len(known) < len(todo):
        total += f" for {len(known)} of them"
    lines.append(
        f"{len(summary.plan)} runs selected, {len(summary.plan) - len(todo)} finished, "
        f"{len(todo)} to run (* = rerun); estimated time: {total}"
    )
    return "\n".join(lines)
