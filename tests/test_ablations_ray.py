"""The Ray executor on a local Ray instance: same results and store as the local executor,
resume, failures, and a timeout cancelled with force."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from test_ablations_stub import StubTrainer

from ablations import run_matrix
from ablations.store import Store

ray = pytest.importorskip("ray")  # the optional extra `ray`

MATRIX = """\
name: ray
variants:
  - {id: NG+P, overrides: {}}
  - {id: AG, overrides: {grad.mode: analytic}}
  - {id: FAIL, overrides: {stub.fail: true}}
scenes: [sphere]
seeds: [0, 1]
metrics: [chamfer]
"""


@pytest.fixture()
def local_ray(monkeypatch):
    # Ray's workers inherit the environment: let them import the stub from tests/.
    tests_dir = str(Path(__file__).parent)
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([tests_dir, os.environ.get("PYTHONPATH", "")]))
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


@pytest.mark.slow  # starts a local Ray cluster, 30 s; the default tier runs the local executor
def test_ray_executor_matches_local_and_resumes(tmp_path, local_ray):
    m = tmp_path / "m.yaml"
    m.write_text(MATRIX)
    kw = {"trainer": StubTrainer(), "progress": False, "report": False}
    s = run_matrix(m, tmp_path / "ray", executor="ray", workers=2, **kw)
    assert s.ran == 6 and s.counts == {"ok": 4, "failed": 2}
    again = run_matrix(m, tmp_path / "ray", executor="ray", **kw)
    assert (again.ran, again.skipped) == (2, 4)  # only the failed runs are retried
    run_matrix(m, tmp_path / "local", **kw)
    with Store(tmp_path / "ray/results.sqlite") as a, Store(tmp_path / "local/results.sqlite") as b:
        ra, rb = a.runs(), b.runs()
    assert ra.keys() == rb.keys()
    assert all(ra[k].metrics == rb[k].metrics for k in ra)
    assert {r.reason for r in ra.values() if r.status == "failed"} == {
        "RuntimeError: stub failure on FAIL"
    }
    # Workers are warm now: a short timeout only catches the sleeping variant.
    slow = MATRIX.replace("{stub.fail: true}", "{stub.sleep_s: 60}") + "timeout_s: 3\n"
    m.write_text(slow)
    s = run_matrix(m, tmp_path / "ray", executor="ray", only=["FAIL"], **kw)
    assert s.counts == {"timeout": 2}


@pytest.mark.slow  # a local Ray cluster
def test_a_command_variant_runs_under_ray_as_under_the_local_executor(tmp_path, local_ray):
    """The command trainer travels to Ray's workers inside the runner's trainer: the same
    figures from both executors."""
    import sys

    method = Path(__file__).parent / "methods" / "sphere_method.py"
    text = (
        "name: ray-command\nvariants:\n  - {id: NG+P, overrides: {}}\n"
        f"  - {{id: ext, method: {{kind: command, run: '{sys.executable} {method} --data {{data}} "
        "--out {out}', format: nerf}}\n"
        "scenes: [{name: sphere, overrides: {image.width: 32, image.height: 32, cameras.views: 8, "
        "cameras.test_views: 2, gt.mesh_resolution: 64, gt.points: 10000}}]\nseeds: [0]\n"
        "metrics: [chamfer]\n"
    )
    (tmp_path / "m.yaml").write_text(text)
    got = {}
    for executor in ("local", "ray"):
        out = tmp_path / executor
        run_matrix(tmp_path / "m.yaml", out, trainer=StubTrainer(), progress=False,
                   report=False, executor=executor)  # fmt: skip
        with Store(out / "results.sqlite", readonly=True) as st:
            got[executor] = {
                r.variant: (r.status, r.metrics.get("chamfer")) for r in st.runs().values()
            }
    assert got["ray"] == got["local"] and got["ray"]["ext"][0] == "ok"
