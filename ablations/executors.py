"""Executors map RunSpec -> RunOutcome; everything else (store, resume, report) is shared.

Both executors call the same `execute_run` inside the worker: a run works in runs/.partial-<id>
and the folder is renamed to runs/<id> when the run ends, so runs/<id> is always complete. A run
that was killed leaves its partial folder; the next attempt starts in it (recon resumes from its
checkpoint there). Per-run timeouts kill the worker: a fresh process replaces it (local), or
Ray's force-cancel kills the task's worker (ray). A local run's clock starts when its worker
takes it up, so a replacement worker's start (a fork of the fork server, or a spawn and its
imports) is not the run's time; a worker that has not started its run WORKER_START_S after the
hand-over is killed and the run failed.
A worker runs a run at the torch thread count of its spec (`spec.context["threads"]`, part of
the run id) and measures the run's own peak memory (`PeakMemory`): a reused worker's ru_maxrss
would be an earlier run's peak.
"""

from __future__ import annotations

import json
import multiprocessing as mp
import os
import shutil
import signal
import sys
import threading
import time
import traceback
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from dataclasses import asdict, dataclass, replace
from multiprocessing.connection import Connection, wait
from pathlib import Path
from typing import Any

from ablations.env import environment
from ablations.errors import UsageError
from ablations.trainer import RunOutcome, RunSpec, Trainer

__all__ = [
    "execute_run",
    "partial_dir",
    "remove_stale",
    "PeakMemory",
    "threads_per_worker",
    "usable_cpus",
    "LocalExecutor",
    "RayExecutor",
    "make_executor",
]

Result = tuple[RunSpec, RunOutcome]
OnStart = Callable[[int, RunSpec], None]  # (worker slot from 0, the run it starts)


def _ignore(_slot: int, _spec: RunSpec) -> None:
    pass


def _last_line(tb: str) -> str:
    lines = [ln for ln in tb.strip().splitlines() if ln.strip()]
    return lines[-1].strip() if lines else "unknown error"


def _relative(path: str | Path | None, root: Path) -> str | None:
    if path is None:
        return None
    p = Path(path)
    return str(p.relative_to(root)) if p.is_absolute() and p.is_relative_to(root) else p.name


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


def _status_kib(field: str) -> float | None:
    """A `VmXXX:` figure of /proc/self/status in KiB (Linux), else None."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith(f"{field}:"):
                    return float(line.split()[1])
    except OSError:
        return None
    return None


def _statm_rss_kib() -> float | None:
    try:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 1024.0
    except (OSError, ValueError, IndexError):
        return None


class PeakMemory:
    """The peak resident memory of this process from `start()` to `stop()`, in MB.

    A worker runs many runs, and ru_maxrss is the process's peak since it started (in a
    spawned process it even starts at the parent's peak, inherited across exec), so it is not
    one run's figure. Linux can reset the peak: writing 5 to /proc/self/clear_refs sets VmHWM
    to the current RSS, and VmHWM is then exact (kept by the kernel, no sampling gap). Where
    the reset is refused, a thread samples /proc/self/statm every `interval_s` (it misses
    peaks shorter than that); without /proc the figure is None. `source` says which held.
    On CUDA the trainer's own figure (torch.cuda.max_memory_allocated) is the one to keep; its
    counter is reset here too.
    """

    def __init__(self, interval_s: float = 0.01):
        self.interval_s = interval_s
        self.source: str | None = None
        self._peak_kib = 0.0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def start(self) -> PeakMemory:
        _reset_cuda_peak()
        if _reset_high_water_mark() and _status_kib("VmHWM") is not None:
            self.source = "VmHWM"
        elif _statm_rss_kib() is not None:
            self.source = "sampled"
            self._thread = threading.Thread(target=self._sample, daemon=True)
            self._thread.start()
        return self

    def _sample(self) -> None:
        while True:
            self._peak_kib = max(self._peak_kib, _statm_rss_kib() or 0.0)
            if self._stop.wait(self.interval_s):
                return

    def stop(self) -> float | None:
        if self.source == "VmHWM":
            kib = _status_kib("VmHWM")
            return None if kib is None else kib / 1024.0
        if self._thread is not None:
            self._stop.set()
            self._thread.join()
            return max(self._peak_kib, _statm_rss_kib() or 0.0) / 1024.0
        return None


def _reset_high_water_mark() -> bool:
    try:
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")
    except OSError:  # not Linux, or the kernel refuses it here
        return False
    return True


def _reset_cuda_peak() -> None:
    torch = sys.modules.get("torch")  # a run that uses CUDA has imported torch by now
    if torch is not None and torch.cuda.is_available():
        torch.cuda.reset_peak_memory_stats()


def _with_peak_memory(outcome: RunOutcome, peak_mb: float | None, source: str | None) -> RunOutcome:
    """The cost figures with the run's own host peak: as peak_mem_mb on the CPU, beside the
    trainer's (CUDA) figure as host_peak_mem_mb on a GPU."""
    cost = outcome.metrics.get("cost")
    if not cost or peak_mb is None:
        return outcome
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
        outcome = RunOutcome("failed", _last_line(tb))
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


def _timeout_outcome(spec: RunSpec, started: float, env: dict[str, Any]) -> RunOutcome:
    now = time.time()
    reason = f"timed out after {spec.timeout_s:g} s (timeout_s); the worker was killed"
    return RunOutcome(
        "timeout", reason, env=env, started=started, finished=now, wall_s=now - started
    )


def _die_with_parent(alive: Connection) -> None:
    """SIGKILL this worker the moment `ablate` dies, so that an orphan never finishes a run
    (renaming its folder) while a resumed matrix works on it. `alive` is the read end of a pipe
    whose only write end `ablate` holds and never writes: its EOF is the parent's death, however
    it died, and also before this call. (PR_SET_PDEATHSIG would not do: a worker forked by the
    fork server is the server's child, and the server lives as long as any of its children.)"""

    def watch() -> None:
        try:
            alive.recv()
        except (EOFError, OSError):
            pass
        os.kill(os.getpid(), signal.SIGKILL)

    threading.Thread(target=watch, name="ablate-parent-watch", daemon=True).start()


def _worker_context(trainer: Trainer) -> Any:
    """Where the platform has it, a fork server that has imported torch and the trainer's module
    once: a worker is then a fork of it, ready in milliseconds, where a spawned one imports them
    again (seconds each, measured: `import torch` 4.5 s on a loaded 2-core machine). The server
    itself is single-threaded and never runs torch, so what it forks is clean. Elsewhere: spawn.
    Either way a worker starts with the parent's environment and working folder of the moment
    (`_worker_main`), not the server's of when it started."""
    if "forkserver" not in mp.get_all_start_methods():
        return mp.get_context("spawn")
    ctx = mp.get_context("forkserver")
    ctx.set_forkserver_preload(["torch", type(trainer).__module__])  # only read at its start
    return ctx


def threads_per_worker(workers: int, cpus: int | None = None) -> int:
    """CPU threads each of `workers` parallel runs gets: the cores split evenly, at least one.

    Without the split every worker's torch takes all cores, and two workers on two cores spend
    their time contending (measured: two 1-thread runs side by side give ~1.9x the throughput
    of one 2-thread run; bench/grad_step.py). The cores are the ones this process may run on
    (`taskset`, a cgroup cpuset), not every core of the machine."""
    return max(1, (cpus or usable_cpus()) // max(1, workers))


def usable_cpus() -> int:
    """Cores this process may run on: its affinity mask where the OS has one, else all."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # macOS and Windows have no affinity call
        return os.cpu_count() or 1


def _set_threads(n: int) -> None:
    try:
        import torch
    except ImportError:  # a trainer without torch has nothing to split
        return
    torch.set_num_threads(n)


_STARTED = "started"  # a worker's first message about a run; its outcome follows
WORKER_START_S = 300.0  # a fresh worker's spawn and imports: seconds, minutes on a loaded machine


@dataclass
class _Task:
    spec: RunSpec
    since: float  # the hand-over, then (started) the run's start in its worker
    started: bool = False

    def deadline(self) -> float | None:
        if not self.started:
            return self.since + WORKER_START_S + (self.spec.timeout_s or 0.0)
        return None if self.spec.timeout_s is None else self.since + self.spec.timeout_s


def _worker_main(
    conn: Connection, alive: Connection, trainer: Trainer, env: dict, threads: int,
    environ: dict[str, str], cwd: str,
) -> None:  # fmt: skip
    _die_with_parent(alive)
    os.environ.clear()  # the parent's of now: a fork server started earlier had older ones
    os.environ.update(environ)
    os.chdir(cwd)
    while True:
        try:
            msg = conn.recv()
        except (EOFError, OSError):
            return
        if msg is None:
            return
        spec, run_root = msg
        n = spec.context.get("threads", threads)  # the count the run id was made with
        _set_threads(n)  # the first call imports torch: seconds, part of the worker's start
        try:
            conn.send(_STARTED)  # the run's clock starts here, not at the hand-over
        except (BrokenPipeError, OSError):
            return
        outcome = execute_run(trainer, spec, run_root, {**env, "threads": n})
        try:
            conn.send(outcome)
        except (BrokenPipeError, OSError):
            return


class _Worker:
    def __init__(self, ctx: Any, trainer: Trainer, env: dict, threads: int):
        self.conn, child = ctx.Pipe(duplex=True)
        alive, self.alive = ctx.Pipe(duplex=False)  # never written: closed when we die
        self.proc = ctx.Process(
            target=_worker_main,
            args=(child, alive, trainer, env, threads, dict(os.environ), os.getcwd()),
            name="ablate-worker",
        )
        self.proc.start()
        child.close()  # so that the worker's death reads as EOF here
        alive.close()  # so that ours is the only write end
        self.task: _Task | None = None
        self.slot = 0  # which progress line shows its run

    def stop(self, kill: bool = False) -> None:
        if not kill:
            try:
                self.conn.send(None)
            except (BrokenPipeError, OSError):
                pass
            self.proc.join(timeout=5)
        if self.proc.is_alive():
            self.proc.kill()
            self.proc.join(timeout=5)
        self.conn.close()
        self.alive.close()


class LocalExecutor:
    """Long-lived worker processes (one run at a time each), killed on timeout."""

    def __init__(self, trainer: Trainer, workers: int = 1, threads: int | None = None):
        if workers < 1:
            raise ValueError(f"--workers must be at least 1, got {workers}")
        self.trainer = trainer
        self.workers = workers
        self.threads = threads  # for specs without a thread count: the cores split evenly

    def map(
        self, specs: Sequence[RunSpec], run_root: Path, env: dict, on_start: OnStart = _ignore
    ) -> Iterator[Result]:
        """Run `specs`, yielding each (spec, outcome) as it ends; `on_start(slot, spec)` is
        called as a run is handed to a worker (slot 0..workers-1; a replacement worker takes
        the slot of the one it replaces)."""
        ctx = _worker_context(self.trainer)
        threads = self.threads or threads_per_worker(self.workers)
        pending = deque(specs)
        idle: list[_Worker] = []
        busy: dict[Connection, _Worker] = {}
        free = list(range(self.workers))  # worker slots with no run
        try:
            while pending or busy:
                while pending and len(busy) < self.workers:
                    w = idle.pop() if idle else _Worker(ctx, self.trainer, env, threads)
                    spec = pending.popleft()
                    w.slot = free.pop(0)
                    on_start(w.slot, spec)
                    w.conn.send((spec, run_root))
                    w.task = _Task(spec, time.time())
                    busy[w.conn] = w
                for conn in wait(list(busy), timeout=_next_deadline(busy.values())):
                    w = busy[conn]
                    result = self._receive(w, idle)
                    if result is None:  # the run has started: its timeout counts from now
                        continue
                    del busy[conn]
                    free.append(w.slot)
                    yield result
                for w, result in self._expire(busy, run_root, env):
                    free.append(w.slot)
                    yield result
        finally:
            for w in [*idle, *busy.values()]:
                w.stop(kill=w in busy.values())

    def _receive(self, w: _Worker, idle: list[_Worker]) -> Result | None:
        """The run's result, or None when the message was the worker's start of the run."""
        task = w.task
        try:
            outcome = w.conn.recv()
            if outcome == _STARTED:
                w.task = _Task(task.spec, time.time(), started=True)
                return None
            idle.append(w)
        except (EOFError, OSError):
            w.proc.join(timeout=5)
            reason = f"worker process died (exit code {w.proc.exitcode})"
            outcome = RunOutcome("failed", reason, started=task.since, finished=time.time())
            w.stop(kill=True)
        w.task = None
        return task.spec, outcome

    def _expire(self, busy: dict, run_root: Path, env: dict) -> Iterator[tuple[_Worker, Result]]:
        now = time.time()
        for conn, w in list(busy.items()):
            task, deadline = w.task, w.task.deadline()
            if deadline is None or now < deadline:
                continue
            del busy[conn]
            w.stop(kill=True)
            if task.started:
                yield w, (task.spec, _timeout_outcome(task.spec, task.since, env))
            else:
                reason = f"the worker did not start the run within {WORKER_START_S:g} s"
                yield w, (task.spec, RunOutcome("failed", reason, env=env, started=task.since,
                                                finished=now))  # fmt: skip


def _next_deadline(workers: Any) -> float | None:
    deadlines = [d for w in workers if w.task and (d := w.task.deadline()) is not None]
    return max(0.0, min(deadlines) - time.time()) if deadlines else None


def _ray_task(trainer: Trainer, spec: RunSpec, run_root: Path, env: dict) -> RunOutcome:
    n = spec.context.get("threads", 1)  # the count the run id was made with
    _set_threads(n)
    return execute_run(trainer, spec, run_root, {**env, "threads": n})


def _import_ray() -> Any:
    try:
        import ray
    except ImportError as e:
        raise UsageError(
            "--executor ray needs the optional extra 'ray': pip install -e '.[ray]'"
        ) from e
    return ray


class RayExecutor:
    """Ray tasks (1 CPU each, 1 GPU when the cluster has GPUs); the output folder must be on a
    file system every node sees. `workers` caps the runs in flight (default: the cluster's CPUs).
    """

    def __init__(
        self,
        trainer: Trainer,
        workers: int | None = None,
        address: str | None = None,
        threads: int = 1,
    ):
        self.ray = _import_ray()
        self.trainer = trainer
        self.workers = workers
        self.address = address
        self.threads = threads  # torch threads per task: the task's CPUs

    def map(
        self, specs: Sequence[RunSpec], run_root: Path, env: dict, on_start: OnStart = _ignore
    ) -> Iterator[Result]:
        """As LocalExecutor.map; a slot is a place among the tasks in flight (Ray picks the
        node), and `on_start` is called as a task is submitted."""
        ray = self.ray
        started_here = not ray.is_initialized()
        if started_here:
            ray.init(address=self.address, include_dashboard=False, log_to_driver=True)
        res = ray.cluster_resources()
        cap = self.workers or max(1, int(res.get("CPU", 1)))
        task = ray.remote(_ray_task).options(
            num_cpus=self.threads, num_gpus=1 if res.get("GPU", 0) >= 1 else 0, max_retries=0
        )
        trainer_ref = ray.put(self.trainer)
        pending = deque(specs)
        inflight: dict[Any, tuple[RunSpec, float]] = {}
        slots: dict[Any, int] = {}
        free = list(range(cap))
        try:
            while pending or inflight:
                while pending and len(inflight) < cap:
                    spec = pending.popleft()
                    ref = task.remote(trainer_ref, spec, run_root, env)
                    slots[ref] = free.pop(0)
                    on_start(slots[ref], spec)
                    inflight[ref] = (spec, time.time())
                deadlines = [t + s.timeout_s for s, t in inflight.values() if s.timeout_s]
                timeout = max(0.0, min(deadlines) - time.time()) if deadlines else None
                ready, _ = ray.wait(list(inflight), num_returns=1, timeout=timeout)
                for ref in ready:
                    free.append(slots.pop(ref))
                    yield self._get(ref, inflight.pop(ref))
                now = time.time()
                for ref, (spec, t0) in list(inflight.items()):
                    if spec.timeout_s is not None and now - t0 >= spec.timeout_s:
                        del inflight[ref]
                        free.append(slots.pop(ref))
                        ray.cancel(ref, force=True)
                        yield spec, _timeout_outcome(spec, t0, env)
        finally:
            for ref in inflight:
                ray.cancel(ref, force=True)
            if started_here:
                ray.shutdown()

    def _get(self, ref: Any, task: tuple[RunSpec, float]) -> Result:
        spec, started = task
        try:
            return spec, self.ray.get(ref)
        except Exception as e:  # the worker died (OOM, segfault): a failed run, not a crash
            reason = f"ray task failed: {_last_line(str(e)) or type(e).__name__}"
            return spec, RunOutcome("failed", reason, started=started, finished=time.time())


def make_executor(
    name: str,
    trainer: Trainer,
    workers: int | None = 1,
    address: str | None = None,
    threads: int = 1,
) -> LocalExecutor | RayExecutor:
    """ "local" (spawned processes) or "ray"; raises ValueError for anything else. `threads`:
    torch threads per run (the runs' specs carry the same count)."""
    if name == "local":
        return LocalExecutor(trainer, 1 if workers is None else workers, threads)
    if name == "ray":
        return RayExecutor(trainer, workers, address, threads)
    raise ValueError(f"--executor {name!r}: expected 'local' or 'ray'")
