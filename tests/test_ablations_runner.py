"""The runner with the stub trainer: resume, --force, failures, divergence, timeouts, workers,
the lock, and the SQLite store."""

from __future__ import annotations

import json
import os
import time
from collections import Counter
from dataclasses import replace
from pathlib import Path
from typing import Any

import pytest
from test_ablations_stub import StubTrainer

from ablations import LockedError, run_matrix
from ablations.cli import main
from ablations.matrix.model import resolve_matrix_path
from ablations.matrix.plan import build_plan
from ablations.run.env import REPO_ROOT
from ablations.run.executors import threads_per_worker
from ablations.run.folder import execute_run, partial_dir
from ablations.run.runner import _locked, matrix_path_label
from ablations.run.trainer import RunOutcome
from ablations.store import Store

MATRIX = """\
name: r
variants:
  - {id: NG+P, overrides: {}}
  - {id: AG, overrides: {grad.mode: analytic}}
  - {id: FAIL, overrides: {stub.fail: true}}
  - {id: DIV, overrides: {stub.diverge: true}}
reference: NG+P
scenes: [sphere]
seeds: [0, 1]
metrics: [chamfer]
"""


@pytest.fixture()
def calls(tmp_path, monkeypatch):
    """The stub logs "start/done <id>" here (a worker starts with the parent's environment)."""
    path = tmp_path / "calls.log"
    monkeypatch.setenv("SURFBENCH_STUB_CALLS", str(path))

    def read() -> Counter:
        if not path.exists():
            return Counter()
        return Counter(ln for ln in path.read_text().splitlines() if ln.startswith("start"))

    return read


def run(tmp_path: Path, text: str = MATRIX, **kw):
    tmp_path.mkdir(parents=True, exist_ok=True)
    m = tmp_path / "m.yaml"
    m.write_text(text)
    kw.setdefault("report", False)
    return run_matrix(m, tmp_path / "out", trainer=StubTrainer(), progress=False, **kw)


def test_failures_and_divergence_are_recorded_and_the_rest_finishes(tmp_path, calls):
    s = run(tmp_path)
    assert s.ran == 8 and s.counts == {"ok": 4, "failed": 2, "diverged": 2}
    with Store(tmp_path / "out" / "results.sqlite") as store:
        rows = store.runs()
        assert store.integrity_ok()
    failed = [r for r in rows.values() if r.status == "failed"]
    assert {r.reason for r in failed} == {"RuntimeError: stub failure on FAIL"}
    tb = tmp_path / "out" / failed[0].run_dir / "traceback.txt"
    assert "raise RuntimeError" in tb.read_text()
    ok = next(r for r in rows.values() if r.status == "ok" and r.variant == "NG+P")
    assert ok.metrics["chamfer"] == pytest.approx(0.01 * (1 + 0.05 * ok.seed))
    assert ok.cost["train_s"] == 1.0 and "cost" not in ok.metrics
    assert ok.env["git_rev"] and ok.env["python"] and ok.env["device"] == "cpu"
    assert len(ok.env["loadavg_start"]) == len(ok.env["loadavg_end"]) == 3  # 1, 5, 15 min
    assert ok.mesh == "mesh.ply" and ok.log == "log.jsonl" and ok.wall_s > 0
    folder = tmp_path / "out" / ok.run_dir
    assert json.loads((folder / "run.json").read_text())["outcome"]["status"] == "ok"
    assert not list((tmp_path / "out" / "runs").glob(".partial-*"))


def _late_stub() -> StubTrainer:
    time.sleep(3.0)
    return SlowToStartTrainer()


class SlowToStartTrainer(StubTrainer):
    """The stub, 3 s late into every worker: a worker unpickles its trainer as it starts, where
    the real trainer's imports take their time."""

    def __reduce__(self):
        return (_late_stub, ())


def _run_late(tmp_path: Path):
    m = tmp_path / "m.yaml"
    m.write_text(MATRIX.replace("scenes:", "timeout_s: 2\nscenes:"))
    return run_matrix(m, tmp_path / "out", trainer=SlowToStartTrainer(), progress=False,
                      report=False, only=["NG+P"], workers=2)  # fmt: skip


def test_a_workers_start_is_not_its_first_runs_time(tmp_path, calls):
    # each fresh worker takes 3 s to start; the runs themselves are far under the 2 s timeout
    s = _run_late(tmp_path)
    assert s.counts == {"ok": 2}
    with Store(tmp_path / "out" / "results.sqlite") as store:
        assert all(r.wall_s < 2 for r in store.runs().values())


def test_a_worker_that_never_starts_its_run_is_killed(tmp_path, calls, monkeypatch):
    import ablations.run.executors

    monkeypatch.setattr(ablations.run.executors, "WORKER_START_S", 0.5)
    s = _run_late(tmp_path)  # 3 s to start, 0.5 s + the 2 s timeout allowed
    assert s.counts == {"failed": 2} and not calls()
    with Store(tmp_path / "out" / "results.sqlite") as store:
        reasons = {r.reason for r in store.runs().values()}
    assert reasons == {"the worker did not start the run within 0.5 s"}


def test_a_worker_takes_the_parents_environment_and_folder_of_the_moment(tmp_path, monkeypatch):
    """Workers are forked by a fork server made with the first one; each still starts with the
    parent's environment variables and working folder as they are when it is made."""
    for k in (0, 1):
        here = tmp_path / f"cwd{k}"
        here.mkdir()
        monkeypatch.chdir(here)
        monkeypatch.setenv("SURFBENCH_STUB_CALLS", f"calls{k}.log")  # relative: the worker's cwd
        assert run(tmp_path / f"m{k}", only=["NG+P"]).counts == {"ok": 2}
        assert (here / f"calls{k}.log").read_text().count("start") == 2


def test_workers_spawn_unless_told_to_fork_and_the_record_says_which(tmp_path, calls, monkeypatch):
    from ablations.errors import UsageError
    from ablations.run.executors import WORKER_START_ENV, worker_start_method

    monkeypatch.delenv(WORKER_START_ENV, raising=False)
    assert worker_start_method() == "spawn"  # the default: it trains faster (the docstring)
    s = run(tmp_path / "spawned", only=["NG+P"])
    with Store(tmp_path / "spawned" / "out" / "results.sqlite") as store:
        assert {r.env["worker_start"] for r in store.runs().values()} == {"spawn"}
    assert s.counts == {"ok": 2}
    monkeypatch.setenv(WORKER_START_ENV, "fork")
    with pytest.raises(UsageError, match=r"SURFBENCH_WORKER_START='fork': expected one of spawn"):
        worker_start_method()


def test_rerun_skips_finished_retries_failed_and_force_reruns_all(tmp_path, calls):
    run(tmp_path)
    assert sum(calls().values()) == 8
    s = run(tmp_path)
    # ok and diverged are finished; the two failed runs are retried (and fail again)
    assert (s.ran, s.skipped) == (2, 6) and sum(calls().values()) == 10
    s = run(tmp_path, force=True)
    assert (s.ran, s.skipped) == (8, 0) and sum(calls().values()) == 18
    with Store(tmp_path / "out" / "results.sqlite") as store:
        attempts = Counter(r.attempts for r in store.runs().values())
    assert attempts == {2: 6, 3: 2}


def test_narrowed_rerun_runs_only_the_selection(tmp_path, calls):
    s = run(tmp_path, only=["AG"], seeds=[1])
    assert s.ran == 1 and s.counts == {"ok": 1}
    s = run(tmp_path, only=["AG", "NG+P"])
    assert (s.ran, s.skipped) == (3, 1)


def test_timeout_kills_the_worker_and_the_next_runs_finish(tmp_path, calls):
    text = MATRIX.replace("{stub.fail: true}", "{stub.sleep_s: 60}").replace(
        "scenes:", "timeout_s: 3\nscenes:"
    )  # a run's clock starts in its worker: a replacement's start (imports) is not counted
    text = text.replace("  - {id: DIV, overrides: {stub.diverge: true}}\n", "")
    s = run(tmp_path, text, only=["FAIL", "NG+P"])
    assert s.counts == {"timeout": 2, "ok": 2}
    with Store(tmp_path / "out" / "results.sqlite") as store:
        rows = [r for r in store.runs().values() if r.status == "timeout"]
    assert all("timed out after 3 s" in r.reason for r in rows)
    assert all(3 <= r.wall_s < 30 for r in rows)


def test_two_workers_give_the_same_results(tmp_path, calls):
    one = run(tmp_path / "a")
    two = run(tmp_path / "b", workers=2)
    assert one.counts == two.counts
    with (
        Store(tmp_path / "a/out/results.sqlite") as a,
        Store(tmp_path / "b/out/results.sqlite") as b,
    ):
        ra, rb = a.runs(), b.runs()
    assert ra.keys() == rb.keys()
    assert all(ra[k].metrics == rb[k].metrics and ra[k].status == rb[k].status for k in ra)
    # one torch thread per run by default, however many workers (recorded with the run)
    assert {r.env["threads"] for r in [*ra.values(), *rb.values()]} == {1}


def test_threads_auto_splits_the_cores_and_changes_the_ids(tmp_path, calls):
    one = run(tmp_path / "a", only=["NG+P"])
    auto = run(tmp_path / "b", only=["NG+P"], threads="auto")
    n = threads_per_worker(1)
    assert auto.threads == n
    with Store(tmp_path / "b/out/results.sqlite") as b:
        rows = b.runs()
    assert {r.env["threads"] for r in rows.values()} == {n}
    ids_one = {r.spec.run_id for r in one.plan}
    assert (set(rows) == ids_one) == (n == 1)  # another thread count is another run


def test_a_run_id_holds_what_changes_the_result_outside_the_config(tmp_path, monkeypatch):
    import test_ablations_stub as stub_module

    from ablations.matrix.plan import run_id
    from schema import config_hash

    text = MATRIX.replace("{stub.fail: true}", "{prior.enabled: true}")
    (tmp_path / "m.yaml").write_text(text)
    plan = build_plan(tmp_path / "m.yaml", StubTrainer())
    ng = next(s for s in plan.runs if s.variant == "NG+P" and s.seed == 0)
    # the default (1 thread, no trainer context) keeps the id it had before threads joined it
    extra = {"scene": "sphere", "scene_overrides": {}, "seed": 0}
    assert ng.run_id == config_hash(ng.config, extra) == run_id(ng.config, "sphere", {}, 0)
    assert ng.context == {"threads": 1}
    two = build_plan(tmp_path / "m.yaml", StubTrainer(), threads=2)
    assert not {s.run_id for s in two.runs} & {s.run_id for s in plan.runs}
    # a MegaSurf-like run carries its prior's version; a new version is a new run
    ms = [s for s in plan.runs if s.variant == "FAIL"]
    assert all(s.context == {"threads": 1, "prior_version": 1} for s in ms)
    monkeypatch.setattr(stub_module, "STUB_PRIOR_VERSION", 2)
    again = build_plan(tmp_path / "m.yaml", StubTrainer())
    assert [s.run_id for s in again.runs if s.variant == "NG+P"] == [
        s.run_id for s in plan.runs if s.variant == "NG+P"
    ]
    assert not {s.run_id for s in again.runs if s.variant == "FAIL"} & {s.run_id for s in ms}


def test_the_record_and_run_json_carry_the_provenance_outside_the_id(tmp_path, calls):
    text = MATRIX.replace("{stub.fail: true}", "{prior.enabled: true}")
    run(tmp_path, text, only=["FAIL"], seeds=[0])
    with Store(tmp_path / "out" / "results.sqlite") as store:
        (rec,) = store.runs().values()
    assert rec.env["git_rev"] and "git_dirty" in rec.env  # the code, recorded, not hashed
    assert rec.env["threads"] == 1 and rec.env["prior_version"] == 1
    info = json.loads((tmp_path / "out" / rec.run_dir / "run.json").read_text())
    assert info["spec"]["context"] == {"threads": 1, "prior_version": 1}
    assert info["outcome"]["env"]["git_rev"] == rec.env["git_rev"]


def test_a_row_made_at_another_thread_count_is_rerun_not_reused(tmp_path, calls):
    from ablations.matrix.estimate import estimates as plan_estimates

    run(tmp_path, only=["NG+P"], seeds=[0])
    plan = build_plan(tmp_path / "m.yaml", StubTrainer(), only=["NG+P"], seeds=[0])
    spec = plan.selected[0]
    with Store(tmp_path / "out" / "results.sqlite") as store:
        # a row from before the thread count joined the id: 1-thread id, 2-thread run
        rec = store.get(spec.run_id)
        store.record_run(spec, RunOutcome("ok", "", {"cost": rec.cost}, env={"threads": 2}), "r")
        (row,) = plan_estimates(plan, store, force=False)
    assert row.will_run and row.stale == "recorded at 2 torch threads, planned at 1"
    s = run(tmp_path, only=["NG+P"], seeds=[0])
    assert s.ran == 1


@pytest.mark.skipif(not hasattr(os, "sched_setaffinity"), reason="no affinity call on this OS")
def test_threads_per_worker_counts_only_the_cores_of_the_affinity_mask():
    before = os.sched_getaffinity(0)
    try:
        os.sched_setaffinity(0, {min(before)})
        assert threads_per_worker(1) == 1
    finally:
        os.sched_setaffinity(0, before)
    assert threads_per_worker(1) == max(1, len(before))


def test_threads_per_worker_splits_the_cores_evenly():
    assert threads_per_worker(1, cpus=2) == 2
    assert threads_per_worker(2, cpus=2) == 1
    assert threads_per_worker(3, cpus=2) == 1  # never zero
    assert threads_per_worker(2, cpus=16) == 8
    assert threads_per_worker(3, cpus=16) == 5


def test_a_second_writer_is_refused(tmp_path):
    with _locked(tmp_path / "out"):
        with pytest.raises(LockedError, match="another `ablate` is writing"):
            run(tmp_path)


def test_execute_run_commits_the_folder_and_reuses_a_partial_one(tmp_path):
    plan = build_plan("smoke", StubTrainer())
    spec = plan.runs[0]
    root = tmp_path / "runs"
    stale = partial_dir(root, spec.run_id)
    stale.mkdir(parents=True)
    (stale / "checkpoint.pt").write_text("from a killed attempt")
    out = execute_run(StubTrainer(), spec, root, {"git_rev": "x"})
    assert out.status == "ok" and out.run_dir == f"runs/{spec.run_id}"
    assert out.env["git_rev"] == "x"
    assert (root / spec.run_id / "checkpoint.pt").exists()  # the attempt started in it
    assert not stale.exists()
    again = execute_run(StubTrainer(), spec, root, {})  # replaces the committed folder
    assert again.status == "ok" and not (root / spec.run_id / "checkpoint.pt").exists()


class _BadStatus(StubTrainer):
    def run(self, spec, out_dir):
        return RunOutcome("weird")  # type: ignore[arg-type]


def test_an_unknown_status_from_a_trainer_is_a_failure(tmp_path):
    spec = build_plan("smoke", StubTrainer()).runs[0]
    out = execute_run(_BadStatus(), spec, tmp_path, {})
    assert out.status == "failed" and "weird" in out.reason


def test_store_upserts_and_filters(tmp_path):
    spec = build_plan("smoke", StubTrainer()).runs[0]
    with Store(tmp_path / "s.sqlite") as store:
        assert store.get(spec.run_id) is None and store.runs() == {}
        store.record_run(spec, RunOutcome("failed", "boom"), "smoke")
        store.record_run(spec, RunOutcome("ok", "", {"chamfer": 1.0, "cost": {"x": 2}}), "smoke")
        rec = store.get(spec.run_id)
        assert (rec.status, rec.attempts, rec.metrics, rec.cost) == (
            "ok",
            2,
            {"chamfer": 1.0},
            {"x": 2},
        )
        assert rec.finished_ok and list(store.runs(["nope"])) == []
        sid = store.start_session("smoke", "h", {})
        store.touch_session(sid, 1)
        assert store.total_wall_s("smoke") >= 0 and store.total_wall_s("other") == 0
    with Store(tmp_path / "s.sqlite", readonly=True) as ro:
        assert ro.get(spec.run_id).status == "ok"


def test_cli_prints_where_the_report_is(tmp_path, capsys, calls):
    m = tmp_path / "m.yaml"
    m.write_text(MATRIX)
    args = ["--matrix", str(m), "--trainer", "test_ablations_stub:StubTrainer", "--no-progress"]
    assert main([*args, "--out", str(tmp_path / "o"), "--only", "NG+P"]) == 0
    out = capsys.readouterr().out
    assert "ran 2, skipped 0" in out and f"report: {tmp_path / 'o' / 'index.html'}" in out
    assert main([*args, "--out", str(tmp_path / "o"), "--dry-run"]) == 0
    plan = capsys.readouterr().out
    assert plan.count(" ok ") == 2 and "8 runs selected, 2 finished, 6 to run" in plan
    # estimates now come from the finished runs' seconds per step, not the bare step count
    assert " steps" not in plan and "estimated time: ~" in plan
    # a selection that is all finished says so, not that no run has finished yet
    assert main([*args, "--out", str(tmp_path / "o"), "--dry-run", "--only", "NG+P"]) == 0
    plan = capsys.readouterr().out
    assert "2 runs selected, 2 finished, 0 to run" in plan and "nothing to run" in plan


def test_run_seconds_prefers_the_cost_figures_to_the_wall_time():
    from types import SimpleNamespace as R

    from ablations.matrix.estimate import run_seconds

    # resumed run: wall_s counts only the last invocation, train_s adds up over resumes
    costs = {"train_s": 800.0, "extract_s": 30.0, "geometry_s": 15.0, "eval_s": 100.0}
    assert run_seconds(R(cost=costs, wall_s=136.0)) == 945.0
    assert run_seconds(R(cost={"train_s": 5.0, "eval_s": None}, wall_s=9.0)) == 5.0
    assert run_seconds(R(cost={}, wall_s=50.0)) == 50.0  # a trainer without cost figures
    assert run_seconds(R(cost={"train_s": 0.0}, wall_s=None)) is None


def test_dry_run_estimates_from_the_stub_costs(tmp_path, calls):
    from ablations.matrix.estimate import estimates as plan_estimates

    run(tmp_path, only=["NG+P"])
    plan = build_plan(tmp_path / "m.yaml", StubTrainer())
    with Store(tmp_path / "out" / "results.sqlite", readonly=True) as store:
        rows = {(r.spec.variant, r.spec.seed): r.est_s for r in plan_estimates(plan, store, False)}
    # finished NG+P runs: their own train 1.0 + extraction 0.1 (the stub records no eval_s)
    assert rows[("NG+P", 0)] == pytest.approx(1.1)
    # AG never ran: seconds per step of the finished runs times its steps (the same schedule)
    assert rows[("AG", 1)] == pytest.approx(1.1)


def test_an_unseen_pair_takes_its_variants_step_time_and_its_scenes_fixed_costs():
    """A capacity rung that ran on one scene: its seconds per step come from there, the new
    scene's extraction and evaluation seconds from the runs on that scene (hand-computed)."""
    from types import SimpleNamespace as R

    from ablations.matrix.estimate import _estimate

    def rec(train_s, steps, fixed):
        return R(cost={"train_s": train_s, "extract_s": fixed}, config={"train": {"steps": steps}},
                 wall_s=None)  # fmt: skip

    spec = R(config={"train": {"steps": 1000}})
    xl_bowl = [rec(900.0, 1500, 20.0), rec(600.0, 500, 40.0)]  # 0.6 and 1.2 s per step
    city = [rec(300.0, 1500, 200.0)]  # another rung on the new scene: fixed 200 s
    est, basis, differs = _estimate(spec, [], xl_bowl, city, [*xl_bowl, *city])
    assert est == pytest.approx(0.9 * 1000 + 200.0) and basis == "other scenes"
    assert differs == ("the scene",)
    # nothing on the scene yet: the variant's own fixed seconds
    assert _estimate(spec, [], xl_bowl, [], xl_bowl)[0] == pytest.approx(900.0 + 30.0)
    # the variant never ran: every finished run's seconds per step (0.6, 1.2, 0.2)
    est, basis, _ = _estimate(spec, [], [], city, [*xl_bowl, *city])
    assert est == pytest.approx(2.0 / 3 * 1000 + 200.0) and basis == "other variants"


MEMORY = """\
name: mem
variants:
  - {id: BIG, overrides: {stub.alloc_mb: 300}}
  - {id: SMALL, overrides: {}}
scenes: [sphere]
seeds: [0]
metrics: [chamfer]
"""


@pytest.mark.skipif(not Path("/proc/self/clear_refs").exists(), reason="Linux /proc only")
def test_peak_memory_is_the_runs_own_in_a_reused_worker(tmp_path, calls):
    run(tmp_path, MEMORY)  # one worker process runs BIG, then SMALL
    with Store(tmp_path / "out" / "results.sqlite") as store:
        cost = {r.variant: r.cost for r in store.runs().values()}
    assert cost["BIG"]["peak_mem_source"] == cost["SMALL"]["peak_mem_source"] == "VmHWM"
    assert cost["BIG"]["peak_mem_mb"] > 300
    # ru_maxrss would still say BIG's 300 MB and more for SMALL
    assert cost["SMALL"]["peak_mem_mb"] < cost["BIG"]["peak_mem_mb"] - 250


@pytest.mark.skipif(not Path("/proc/self/statm").exists(), reason="Linux /proc only")
def test_peak_memory_falls_back_to_sampling_where_the_reset_is_refused(monkeypatch):
    from ablations.run import peak_memory

    monkeypatch.setattr(peak_memory, "_reset_high_water_mark", lambda: False)
    meter = peak_memory.PeakMemory(interval_s=0.001).start()
    block = bytearray(200 * 2**20)
    block[::4096] = b"x" * len(block[::4096])
    time.sleep(0.05)  # the sampler's period is 1 ms
    rss_mb = peak_memory.statm_rss_kib() / 1024
    del block
    peak = meter.stop()
    assert meter.source == "sampled" and peak >= rss_mb > 200


def test_dry_run_scales_the_estimate_by_the_steps(tmp_path, calls, capsys):
    from ablations.matrix.estimate import estimates as plan_estimates

    run(tmp_path, only=["NG+P"])  # the stub: 100 steps, train 1.0 s, extraction 0.1 s
    m = tmp_path / "m.yaml"

    def estimates(*sets):
        plan = build_plan(m, StubTrainer(), sets=list(sets), only=["NG+P", "AG"], seeds=[0])
        with Store(tmp_path / "out" / "results.sqlite", readonly=True) as store:
            return {r.spec.variant: r for r in plan_estimates(plan, store, False)}

    rows = estimates("train.steps=1000")
    # NG+P's own runs at 100 steps, scaled: 1.0 s × 1000 / 100 + 0.1 s (extraction does not grow)
    assert rows["NG+P"].est_s == pytest.approx(10.1)
    assert (rows["NG+P"].basis, rows["NG+P"].differs) == ("scaled by steps", ())
    # AG never ran: the other variants' seconds per step
    assert rows["AG"].est_s == pytest.approx(10.1) and rows["AG"].basis == "other variants"
    assert estimates("train.steps=10")["NG+P"].est_s == pytest.approx(0.2)
    # a change the scaling cannot account for is named
    rows = estimates("train.steps=1000", "train.rays_per_batch=1024")
    assert rows["NG+P"].differs == ("train.rays_per_batch",)
    args = ["--matrix", str(m), "--out", str(tmp_path / "out"), "--trainer",
            "test_ablations_stub:StubTrainer", "--dry-run", "--only", "NG+P"]  # fmt: skip
    assert main([*args, "--set", "train.steps=1000"]) == 0
    text = capsys.readouterr().out
    assert text.count("~10 s") == 2 and "~ scaled from finished runs" in text
    assert "estimated time: ~20 s" in text
    assert main([*args, "--set", "train.steps=1000", "train.rays_per_batch=1024"]) == 0
    text = capsys.readouterr().out
    assert "≈10 s" in text and "train.rays_per_batch also differ" in text
    # with workers, the wall time as well: two 10 s runs side by side
    assert main([*args, "--set", "train.steps=1000", "--workers", "2"]) == 0
    assert "estimated time: ~20 s of runs, ~10 s with 2 workers" in capsys.readouterr().out


def test_the_makespan_puts_the_longest_runs_first_on_the_freest_worker():
    from ablations.run.runner import makespan

    assert makespan([3, 2, 2, 1], 2) == 4  # 3 + 1 and 2 + 2
    assert makespan([5, 1, 1], 3) == 5 and makespan([1, 1, 1], 1) == 3
    assert makespan([], 2) == 0


def test_user_errors_exit_2_in_one_line_and_bugs_keep_their_traceback(tmp_path, capsys):
    m = tmp_path / "m.yaml"
    m.write_text(MATRIX)
    args = ["--matrix", str(m), "--trainer", "test_ablations_stub:StubTrainer", "--no-progress"]
    (tmp_path / "file").write_text("")
    assert main([*args, "--out", str(tmp_path / "file" / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"ablate: error: --out {tmp_path / 'file'}")
    assert main([*args, "--out", str(tmp_path / "o"), "--workers", "0"]) == 2
    assert capsys.readouterr().err.count("\n") == 1
    with pytest.raises(SystemExit) as e:  # argparse: usage and one message line
        main([*args, "--threads", "0"])
    assert e.value.code == 2
    # a bug inside the harness is not a user error: it shows its traceback
    with pytest.raises(RuntimeError, match="a bug"):
        main(["--matrix", str(m), "--trainer", "test_ablations_runner:BuggyTrainer",
              "--out", str(tmp_path / "b")])  # fmt: skip


class BuggyTrainer(StubTrainer):
    def known_scenes(self):
        raise RuntimeError("a bug in the trainer adapter")


def test_a_closed_output_pipe_exits_2_with_one_line(tmp_path):
    import subprocess
    import sys

    m = tmp_path / "m.yaml"
    m.write_text(MATRIX)
    path = os.pathsep.join([str(Path(__file__).parent), os.environ.get("PYTHONPATH", "")])
    env = {**os.environ, "PYTHONPATH": path}
    cmd = [sys.executable, "-m", "ablations", "--matrix", str(m), "--out", str(tmp_path / "o"),
           "--trainer", "test_ablations_stub:StubTrainer", "--dry-run"]  # fmt: skip
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    proc.stdout.close()  # the reader leaves before ablate writes its plan (`| head -0`)
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=60) == 2
    assert err.splitlines() == [
        "ablate: error: the output was closed before ablate finished writing it (broken pipe)"
    ]


def test_a_matrix_file_is_named_by_its_place_in_the_repository_else_as_given(tmp_path):
    assert matrix_path_label(resolve_matrix_path("quick")) == "ablations/matrices/quick.yaml"
    assert matrix_path_label(REPO_ROOT / "ablations" / ".." / "README.md") == "README.md"
    outside = tmp_path / "m.yaml"
    assert matrix_path_label(outside) == str(outside)


class _OnKernels(StubTrainer):
    """The stub as if its runs were computed on the compiled kernels (ReconTrainer's context
    where they load)."""

    def context(self, resolved: dict[str, Any]) -> dict[str, Any]:
        return {**super().context(resolved), "kernels": "compiled"}


TWO = "".join(ln for ln in MATRIX.splitlines(keepends=True) if "stub." not in ln)


def test_a_run_recorded_on_the_other_implementation_is_shown_but_not_resumed(tmp_path, calls):
    """Runs recorded on the kernels, planned on the PyTorch paths: their ids differ (a resume
    reruns them), the report shows them for the planned runs and says so."""
    from ablations.matrix.plan import other_implementation, run_id

    m = tmp_path / "m.yaml"
    m.write_text(TWO)
    out = tmp_path / "out"
    first = run_matrix(m, out, trainer=_OnKernels(), progress=False, report=False)
    assert first.ran == 4
    plan = build_plan(m, StubTrainer())
    spec = plan.runs[0]
    other = other_implementation(spec.context)
    assert other == {**spec.context, "kernels": "compiled"}
    alias = run_id(spec.config, spec.scene, spec.scene_overrides, spec.seed, other)
    assert spec.alias_ids == (alias,)
    assert other_implementation(other_implementation(spec.context)) == spec.context
    with Store(out / "results.sqlite") as store:
        assert not store.runs([s.run_id for s in plan.runs])
        shown = store.planned(plan.runs)
    assert set(shown) == {s.run_id for s in plan.runs}
    assert all(shown[s.run_id].id == s.alias_ids[0] for s in plan.runs)
    # a resume on the PyTorch paths runs them: a record on the kernels is not this run
    dry = run_matrix(m, out, trainer=StubTrainer(), progress=False, dry_run=True, report=False)
    assert sum(r.will_run for r in dry.plan) == 4
    # the report shows them and names the implementation they were recorded on
    built = run_matrix(m, out, trainer=StubTrainer(), progress=False, report_only=True)
    assert built.counts == {"ok": 4}
    page = (out / "index.md").read_text()
    assert "4 planned on the PyTorch paths, recorded on the compiled kernels" in page
    # a run recorded under its planned id wins over the other implementation's
    again = run_matrix(m, out, trainer=StubTrainer(), progress=False, report=False)
    assert again.ran == 4
    with Store(out / "results.sqlite") as store:
        shown = store.planned(plan.runs)
    assert all(shown[s.run_id].id == s.run_id for s in plan.runs)


def test_the_recon_trainer_writes_a_missing_gt_mesh_from_the_gt_cache(tmp_path):
    """A report rebuilt from a committed store, whose GT meshes are not kept, gets the mesh the
    runs measured against: the one `render` attaches to the scene's dataset."""
    import numpy as np
    import trimesh

    import synthetic
    from ablations.run.recon_trainer import ReconTrainer
    from ablations.run.trainer import RunSpec

    overrides = {"image.width": 8, "image.height": 8, "cameras.views": 2,
                 "cameras.test_views": 0, "gt.mesh_resolution": 32}  # fmt: skip
    spec = RunSpec("x", "NG+P", "NG+P", "sphere", "sphere", overrides, 0, {}, {},
                   gt_path=tmp_path / "gt" / "sphere.ply")  # fmt: skip
    ReconTrainer().write_gt(spec)
    got = trimesh.load(spec.gt_path, process=False)
    want = synthetic.render(synthetic.load_scene("sphere", overrides)).gt_mesh
    np.testing.assert_allclose(got.vertices, want.vertices, rtol=0, atol=1e-6)
    assert np.array_equal(got.faces, want.faces)
    before = spec.gt_path.stat().st_mtime_ns
    ReconTrainer().write_gt(spec)  # there already: left as it is
    assert spec.gt_path.stat().st_mtime_ns == before
    ReconTrainer().write_gt(replace(spec, data={"path": "x"}, gt_path=tmp_path / "d.ply"))
    assert not (tmp_path / "d.ply").exists()  # a dataset entry's GT is its own files
