"""One run inside its worker, and its folder: what both executors call (`execute_run`).

A run works in runs/.partial-<id>; the folder is renamed to runs/<id> when the run ends, so
runs/<id> is always complete. A killed run leaves its partial folder, and the next attempt starts
in it (recon resumes from its checkpoint there). `remove_stale` tidies what a kill left.
"""

from __future__ import annotations

import json
import os
import shutil
import time
import traceback
from collections.abc import Sequence
from dataclasses import asdict, replace
from pathlib import Path
from typing import Any

from ablations.run.env import environment
from ablations.run.peak_memory import PeakMemory
from ablations.run.trainer import RunOutcome, RunSpec, Trainer

__all__ = ["execute_run", "last_line", "partial_dir", "remove_stale"]


def last_line(tb: str) -> str:
    lines = [ln for ln in tb.strip().splitlines() if ln.strip()]
    return lines[-1].strip() if lines else "unknown error"


def _relative(path: str | Path | None, root: Path) -> str | None:
    """`path` relative to the run folder `root` (a command run's mesh lies in its method/
    folder), both taken from the working folder when relative; its name where it lies outside."""
    if path is None:
        return None
    p, r = Path(path).resolve(), Path(root).resolve()
    return str(p.relative_to(r)) if p.is_relative_to(r) else p.name


def _old_dir(final: Path) -> Path:
    """Where `_commit_folder` moves an older runs/<id> aside: .old-<id>-<pid>-<ns>."""
    return final.with_name(f".old-{final.name}-{os.getpid()}-{time.time_ns()}")


def _commit_folder(tmp: Path, final: Path) -> None:
    """Move `tmp` to `final`; an older `final` is moved aside first, then deleted.

    Between the two renames the older copy, the one the store's row describes, lives only in
    .old-*: `remove_stale` renames it back when runs/<id> is missing after a kill there."""
    old = None
    if final.exists():
        old = _old_dir(final)
        os.rename(final, old)
    os.rename(tmp, final)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def _with_peak_memory(outcome: RunOutcome, peak_mb: float | None, source: str | None) -> RunOutcome:
    """The cost figures with the run's own host peak: as peak_mem_mb on the CPU, beside the
    trainer's (CUDA) figure as host_peak_mem_mb on a GPU."""
    cost = outcome.metrics.get("cost")
    if not cost or peak_mb is None or "peak_mem_source" in cost:
        return outcome  # none, or the trainer measured its own (a command's: its process)
    gpu = str(cost.get("device", "")).startswith("cuda")
    cost = {**cost, "host_peak_mem_mb" if gpu else "peak_mem_mb": peak_mb}
    cost["peak_mem_source"] = f"host {source}" if gpu else source
    return replace(outcome, metrics={**outcome.metrics, "cost": cost})


def execute_run(trainer: Trainer, spec: RunSpec, run_root: Path, env: dict[str, Any]) -> RunOutcome:
    """Run one spec in this process: never raises for a trainer error (-> status failed)."""
    run_root = Path(run_root)
    final = run_root / spec.run_id
    tmp = partial_dir(run_root, spec.run_id)
    tmp.mkdir(parents=True, exist_ok=True)
    started = time.time()
    load_start = os.getloadavg()  # timings drift with the machine's load: record it beside them
    memory = PeakMemory().start()
    try:
        outcome = trainer.run(spec, tmp)
        if outcome.status not in ("ok", "failed", "diverged"):
            outcome = RunOutcome("failed", f"trainer returned status {outcome.status!r}")
    except Exception:  # a broken run is a result, never the end of the matrix
        tb = traceback.format_exc()
        (tmp / "traceback.txt").write_text(tb)
        outcome = RunOutcome("failed", last_line(tb))
    finished = time.time()
    outcome = _with_peak_memory(outcome, memory.stop(), memory.source)
    device = (outcome.metrics.get("cost") or {}).get("device")
    outcome = replace(
        outcome,
        mesh=_relative(outcome.mesh, tmp),
        log=_relative(outcome.log, tmp),
        env={
            **environment(device),
            **env,
            **spec.context,
            "loadavg_start": [round(x, 2) for x in load_start],
            "loadavg_end": [round(x, 2) for x in os.getloadavg()],
        },
        started=started,
        finished=finished,
        wall_s=finished - started,
        run_dir=f"{run_root.name}/{spec.run_id}",
    )
    _write_run_json(tmp / "run.json", spec, outcome)
    _commit_folder(tmp, final)
    return outcome


def partial_dir(run_root: Path, run_id: str) -> Path:
    """Where a run works before its folder is renamed to runs/<id>."""
    return Path(run_root) / f".partial-{run_id}"


def _write_run_json(path: Path, spec: RunSpec, outcome: RunOutcome) -> None:
    """The run's own provenance next to its files (the store holds the same)."""
    info = {"spec": asdict(spec), "outcome": asdict(outcome)}
    path.write_text(json.dumps(info, indent=1, sort_keys=True, default=str))


def _old_dirs(root: Path) -> list[tuple[Path, str | None, int]]:
    """[(.old-<id>-<pid>-<ns> folder, id, ns)]; id None (and ns 0) for a name not of that form."""
    out = []
    for p in root.glob(".old-*"):
        parts = p.name[len(".old-") :].rsplit("-", 2)
        ok = len(parts) == 3 and bool(parts[0]) and parts[1].isdigit() and parts[2].isdigit()
        out.append((p, parts[0], int(parts[2])) if ok else (p, None, 0))
    return out


def remove_stale(run_root: Path, run_ids: Sequence[str] = (), finished: Sequence[str] = ()) -> None:
    """Tidy the run folders a killed session left, before the next one runs anything.

    - `.old-<id>-*` (`_commit_folder` killed between its renames): where runs/<id> is missing
      it is the only complete copy of the run the store describes, and is renamed back (the
      newest one, if a run has several); every other .old-* is deleted.
    - partial folders are deleted for `run_ids` (they start afresh: --force), for `finished`
      (finished runs that will not run now: a killed --force rerun left them), and where they
      are empty (nothing to resume from)."""
    root = Path(run_root)
    for old, run_id, _ns in sorted(_old_dirs(root), key=lambda x: x[2], reverse=True):
        final = root / run_id if run_id else None
        if final is not None and not final.exists():
            os.rename(old, final)
        else:
            shutil.rmtree(old, ignore_errors=True)
    stale = {partial_dir(root, r) for r in (*run_ids, *finished)}
    stale |= {p for p in root.glob(".partial-*") if p.is_dir() and not any(p.iterdir())}
    for p in stale:
        shutil.rmtree(p, ignore_errors=True)
