"""Executors map RunSpec -> RunOutcome; everything else (store, resume, report) is shared.

Both call the same `execute_run` inside the worker (ablations/run/folder.py: the run's folder,
its provenance and its peak memory). A run past its timeout has its worker killed: a fresh
process replaces it (local), or Ray's force-cancel kills the task's worker (ray). A local run's
clock starts when its worker takes it up, so a replacement worker's start (a fork of the fork
server, or a spawn and its imports) is not the run's time; a worker that has not started its run
WORKER_START_S after the hand-over is killed and the run failed. A worker runs a run at the
torch thread count of its spec (`spec.context["threads"]`, part of the run id).
"""

from __future__ import annotations

import multiprocessing as mp
import os
import signal
import threading
import time
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from multiprocessing.connection import Connection, wait
from pathlib import Path
from typing import Any

from ablations.errors import UsageError
from ablations.run.folder import execute_run, last_line
from ablations.run.trainer import RunOutcome, RunSpec, Trainer

__all__ = [
    "WORKER_START_ENV",
    "worker_start_method",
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


WORKER_START_ENV = "SURFBENCH_WORKER_START"  # spawn (default) or forkserver
START_METHODS = ("spawn", "forkserver")


def worker_start_method() -> str:
    """How local workers start: `spawn` unless $SURFBENCH_WORKER_START says `forkserver`.

    Spawn is the default, the long-tested path: in one comparison two forked workers side by
    side trained 11–48 % slower than two spawned ones (the quick matrix at 2 workers, one
    invocation each, 2026-12-17), while one forked run alone trained as fast; the machine
    drifted as much within the hour, so it is not settled (docs/ablations.md, "Executors").
    A forked worker is ready in milliseconds where a spawned one imports torch and the trainer
    again (seconds each: `import torch` took 4.5 s on the loaded machine), so the fork server
    is for runs that barely train: the test suite's stub runs (tests/conftest.py sets it)."""
    method = os.environ.get(WORKER_START_ENV, "spawn")
    if method not in START_METHODS or method not in mp.get_all_start_methods():
        raise UsageError(
            f"${WORKER_START_ENV}={method!r}: expected one of "
            f"{', '.join(m for m in START_METHODS if m in mp.get_all_start_methods())}"
        )
    return method


def _worker_context(trainer: Trainer, method: str) -> Any:
    """The multiprocessing context of `method`. The fork server imports torch and the
    trainer's module once, and never runs torch itself, so what it forks has no thread pool to
    inherit. Either way a worker starts with the parent's environment and working folder of the
    moment (`_worker_main`), not those of when the server started."""
    ctx = mp.get_context(method)
    if method == "forkserver":
        ctx.set_forkserver_preload(["torch", type(trainer).__module__])  # read at its start only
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
        method = worker_start_method()
        ctx = _worker_context(self.trainer, method)
        env = {**env, "worker_start": method}  # it may move the timings: part of the record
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
            reason = f"ray task failed: {last_line(str(e)) or type(e).__name__}"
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
