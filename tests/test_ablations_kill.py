"""SIGKILL `ablate` in the middle of a run: only that run is lost, the rerun finishes the rest
without repeating finished runs, and the store stays consistent."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import pytest
from test_ablations_stub import StubTrainer

from ablations.store import Store

MATRIX = """\
name: k
variants:
  - {id: NG+P, overrides: {}}
  - {id: AG, overrides: {grad.mode: analytic}}
scenes: [sphere]
seeds: [0, 1]
metrics: [chamfer]
charts: {plots: []}
"""


def _events(path: Path) -> list[tuple[str, str]]:
    if not path.exists():
        return []
    return [tuple(ln.split()) for ln in path.read_text().splitlines() if ln.strip()]


def test_sigkill_mid_run_loses_only_that_run(tmp_path):
    matrix, out, calls = tmp_path / "m.yaml", tmp_path / "out", tmp_path / "calls.log"
    matrix.write_text(MATRIX)
    tests_dir = str(Path(__file__).parent)
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([tests_dir, os.environ.get("PYTHONPATH", "")]),
        "SURFBENCH_STUB_CALLS": str(calls),
        "SURFBENCH_STUB_SLEEP": "1.0",
    }
    cmd = [sys.executable, "-m", "ablations", "--matrix", str(matrix), "--out", str(out),
           "--trainer", "test_ablations_stub:StubTrainer", "--no-progress"]  # fmt: skip
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.time() + 60
    # The second "start" comes after the first run was recorded: kill during the second run.
    while sum(e == "start" for e, _ in _events(calls)) < 2:
        assert proc.poll() is None, proc.stderr.read().decode()
        assert time.time() < deadline, "the stub never started a second run"
        time.sleep(0.02)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=10)
    with Store(out / "results.sqlite", readonly=True) as store:
        assert [r.status for r in store.runs().values()] == ["ok"]
        assert store.integrity_ok()
    killed = _events(calls)[-1][1]
    rerun = subprocess.run(cmd, env={**env, "SURFBENCH_STUB_SLEEP": "0"}, capture_output=True)
    assert rerun.returncode == 0, rerun.stderr.decode()
    events = _events(calls)
    done = Counter(rid for e, rid in events if e == "done")
    assert len(done) == 4 and set(done.values()) == {1}  # every run finished exactly once
    assert Counter(rid for e, rid in events if e == "start")[killed] == 2
    with Store(out / "results.sqlite", readonly=True) as store:
        rows = store.runs()
        assert store.integrity_ok()
    assert len(rows) == 4 and {(r.status, r.attempts) for r in rows.values()} == {("ok", 1)}
    assert all((out / r.run_dir / "mesh.ply").is_file() for r in rows.values())
    assert not list((out / "runs").glob(".*"))  # no partial or half-replaced folders left
    assert "ran 3, skipped 1" in rerun.stdout.decode()


ONE = """\
name: one
variants:
  - {id: NG+P, overrides: {}}
scenes: [sphere]
seeds: [0]
metrics: [chamfer]
charts: {plots: []}
pictures: {size: 32}
"""


def _setup(tmp_path: Path, trainer: str = "test_ablations_stub:StubTrainer", **env_extra):
    matrix, out, calls = tmp_path / "m.yaml", tmp_path / "out", tmp_path / "calls.log"
    matrix.write_text(ONE)
    path = os.pathsep.join([str(Path(__file__).parent), os.environ.get("PYTHONPATH", "")])
    env = {**os.environ, "PYTHONPATH": path, "SURFBENCH_STUB_CALLS": str(calls), **env_extra}
    cmd = [sys.executable, "-m", "ablations", "--matrix", str(matrix), "--out", str(out),
           "--trainer", trainer, "--no-progress"]  # fmt: skip
    return cmd, env, out, calls


def _wait_for_starts(proc: subprocess.Popen, calls: Path, n: int) -> float:
    deadline = time.time() + 60
    while sum(e == "start" for e, _ in _events(calls)) < n:
        assert proc.poll() is None, proc.stderr.read().decode()
        assert time.time() < deadline, f"the stub never started run {n}"
        time.sleep(0.02)
    return time.time()


def test_a_killed_session_keeps_its_wall_time_from_the_invocations_start(tmp_path):
    from ablations.run.runner import HEARTBEAT_S

    cmd, env, out, calls = _setup(tmp_path, SURFBENCH_STUB_SLEEP="60")
    launched = time.time()
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    first = _wait_for_starts(proc, calls, 1)
    time.sleep(4 * HEARTBEAT_S)  # killed before its first run ends
    killed = time.time()
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=10)
    with Store(out / "results.sqlite", readonly=True) as store:
        (session,) = store._db.execute("SELECT started, wall_s, runs_done FROM sessions")
    started, wall_s, runs_done = session
    assert launched <= started <= first and runs_done == 0
    # the session clock ticks every HEARTBEAT_S; one more period of slack for a busy machine
    assert killed - started - 2 * HEARTBEAT_S <= wall_s <= killed - started


class KillAtSwapTrainer(StubTrainer):
    """With SURFBENCH_KILL_AT_SWAP set, kills `ablate` (the worker's parent) inside the worker
    right after `_commit_folder` moved the old runs/<id> aside, before the new one is in place."""

    def run(self, spec, out_dir):
        if os.environ.get("SURFBENCH_KILL_AT_SWAP") and not getattr(os, "_kill_armed", False):
            real = os.rename

            def rename(src, dst):
                real(src, dst)
                if Path(dst).name.startswith(".old-"):
                    os.kill(os.getppid(), signal.SIGKILL)
                    time.sleep(60)  # PR_SET_PDEATHSIG ends this worker with its parent

            os.rename, os._kill_armed = rename, True
        return super().run(spec, out_dir)


@pytest.mark.slow  # a forced rerun killed mid-way, 30 s; the default tier keeps the plain kills
def test_a_kill_between_the_renames_of_a_forced_rerun_loses_nothing(tmp_path):
    # spawned workers: a forked one's parent is the fork server (tests/conftest.py), not ablate
    cmd, env, out, calls = _setup(tmp_path, "test_ablations_kill:KillAtSwapTrainer",
                                  SURFBENCH_WORKER_START="spawn")  # fmt: skip
    assert subprocess.run(cmd, env=env, capture_output=True).returncode == 0
    with Store(out / "results.sqlite", readonly=True) as store:
        (rec,) = store.runs().values()
    forced = subprocess.run(cmd + ["--force"], env={**env, "SURFBENCH_KILL_AT_SWAP": "1"},
                            capture_output=True, timeout=120)  # fmt: skip
    assert forced.returncode == -signal.SIGKILL
    runs = out / "runs"
    # the only complete copy of the stored run is aside; the new one waits in its partial folder
    assert not (runs / rec.id).exists() and len(list(runs.glob(f".old-{rec.id}-*"))) == 1
    assert (runs / f".partial-{rec.id}" / "run.json").is_file()
    again = subprocess.run(cmd, env=env, capture_output=True, timeout=120)
    assert again.returncode == 0, again.stderr.decode()
    assert "ran 0, skipped 1" in again.stdout.decode()
    with Store(out / "results.sqlite", readonly=True) as store:
        assert store.get(rec.id).run_dir == f"runs/{rec.id}"
    assert (out / rec.run_dir / "mesh.ply").is_file() and (out / rec.run_dir / "run.json").is_file()
    assert not list(runs.glob(".*"))


@pytest.mark.slow  # a forced rerun killed mid-way, 30 s; the default tier keeps the plain kills
def test_a_killed_forced_rerun_leaves_no_partial_folder_behind(tmp_path):
    cmd, env, out, calls = _setup(tmp_path)
    assert subprocess.run(cmd, env=env, capture_output=True).returncode == 0
    proc = subprocess.Popen(cmd + ["--force"], env={**env, "SURFBENCH_STUB_SLEEP": "60"},
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)  # fmt: skip
    _wait_for_starts(proc, calls, 2)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=10)
    (partial,) = (out / "runs").glob(".partial-*")
    assert not any(partial.iterdir())  # the stub was still asleep
    again = subprocess.run(cmd, env=env, capture_output=True, timeout=120)
    assert again.returncode == 0 and "ran 0, skipped 1" in again.stdout.decode()
    assert not list((out / "runs").glob(".*"))
