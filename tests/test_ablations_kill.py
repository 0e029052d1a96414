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
