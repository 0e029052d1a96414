"""`ablate --baseline`: the regression check against an earlier output folder, with the stub
trainer (its chamfer is known in closed form: test_ablations_stub.stub_chamfer)."""

from __future__ import annotations

import pytest
from test_ablations_stub import StubTrainer

from ablations import run_matrix
from ablations.cli import main

STUB = "test_ablations_stub:StubTrainer"
MATRIX = """\
name: b
variants:
  - {id: NG+P, overrides: {}}
  - {id: AG, overrides: {grad.mode: analytic}}
reference: NG+P
scenes: [sphere]
seeds: [0, 1]
metrics: [chamfer, f1, train_s]
charts: {plots: []}  # the CLI builds a report each time: the lightest one (not what is tested)
pictures: {size: 32}
"""


@pytest.fixture(scope="module")
def base(tmp_path_factory):
    root = tmp_path_factory.mktemp("baseline")
    (root / "m.yaml").write_text(MATRIX)
    run_matrix(root / "m.yaml", root / "base", trainer=StubTrainer(), progress=False, report=False)
    return root


def _run(root, tmp_path, text=MATRIX, **kw):
    tmp_path.mkdir(parents=True, exist_ok=True)
    (tmp_path / "m.yaml").write_text(text)
    kw.setdefault("report", False)
    return run_matrix(
        tmp_path / "m.yaml", tmp_path / "new", trainer=StubTrainer(), progress=False,
        baseline=root / "base", **kw,
    )  # fmt: skip


def _rows(summary):
    return {(c.variant, c.metric): c for c in summary.changes}


def test_the_same_code_is_the_same_everywhere(base, tmp_path):
    s = _run(base, tmp_path)
    assert s.regressions == 0 and {c.verdict for c in s.changes} == {"same"}
    # NG+P and AG x chamfer and f1; train_s, a cost figure, is not compared
    assert sorted(_rows(s)) == [
        ("AG", "chamfer"),
        ("AG", "f1"),
        ("NG+P", "chamfer"),
        ("NG+P", "f1"),
    ]
    assert all(c.seeds == (0, 1) and c.worse_pct == 0.0 for c in s.changes)
    assert "regressed 0, failed 0, improved 0, same 4" in s.baseline_report.read_text()


def test_a_worse_default_is_a_regression_and_the_threshold_decides(base, tmp_path):
    # no curvature loss: the stub's chamfer grows by 20 % for every variant and seed
    s = _run(base, tmp_path, sets=["loss.curvature_weight=0"])
    ch, f1 = _rows(s)[("NG+P", "chamfer")], _rows(s)[("NG+P", "f1")]
    # by hand: base (0.01 + 0.0105) / 2 = 0.01025, new (0.012 + 0.0126) / 2 = 0.0123: +20 %
    assert ch.base == pytest.approx(0.01025) and ch.new == pytest.approx(0.0123)
    assert ch.worse_pct == pytest.approx(20.0) and ch.verdict == "regressed"
    # f1 = 1 − 10 chamfer: base 0.8975, new 0.877, worse = (0.8975 − 0.877) / 0.8975 = 2.28 %
    assert f1.worse_pct == pytest.approx(100 * 0.0205 / 0.8975) and f1.verdict == "same"
    assert s.regressions == 2  # chamfer of NG+P and of AG
    strict = _run(base, tmp_path, sets=["loss.curvature_weight=0"], tolerance_pct=1.0)
    assert strict.regressions == 4
    md = s.baseline_report.read_text()
    assert "| regressed | NG+P | sphere | chamfer | 0,1 | 0.0103 | 0.0123 | +20.0% |" in md


def test_improvements_and_runs_that_fail_now(base, tmp_path):
    text = MATRIX.replace("{grad.mode: analytic}", "{stub.fail: true}")
    s = _run(base, tmp_path, text=text, only=["AG"])
    assert [c.verdict for c in s.changes] == ["failed", "failed"] and s.regressions == 2
    assert s.changes[0].reason.startswith("seed 0: failed (RuntimeError")
    # AG's penalty gone (grad.taps does not enter the stub's chamfer): chamfer −33 %
    text = MATRIX.replace("{grad.mode: analytic}", "{grad.taps: 6}")
    s = _run(base, tmp_path / "2", text=text, only=["AG"])
    ch = _rows(s)[("AG", "chamfer")]
    assert ch.verdict == "improved" and ch.worse_pct == pytest.approx(-100 / 3)
    assert s.regressions == 0


def test_cli_exit_codes(base, tmp_path, capsys):
    (tmp_path / "m.yaml").write_text(MATRIX)
    argv = ["--matrix", str(tmp_path / "m.yaml"), "--trainer", STUB, "--no-progress"]
    out = ["--out", str(tmp_path / "new"), "--baseline", str(base / "base")]
    assert main(argv + out) == 0
    assert (
        "against the baseline: regressed 0, failed 0, improved 0, same 4" in capsys.readouterr().out
    )
    assert main(argv + out + ["--set", "loss.curvature_weight=0"]) == 1
    assert main(argv + out + ["--set", "loss.curvature_weight=0", "--tolerance", "25"]) == 0
    missing = ["--out", str(tmp_path / "o2"), "--baseline", str(tmp_path / "nowhere")]
    assert main(argv + missing) == 2
    assert "--baseline" in capsys.readouterr().err and not (tmp_path / "o2").exists()
    assert main(argv + out + ["--tolerance", "-1"]) == 2


def test_a_baseline_that_matches_no_run_fails_and_says_why(base, tmp_path, capsys):
    text = MATRIX.replace("{id: NG+P,", "{id: NEW,").replace("reference: NG+P", "reference: NEW")
    s = _run(base, tmp_path, text=text, only=["NEW"])  # the baseline has no variant NEW
    assert s.changes == [] and s.baseline_empty and s.exit_code == 1
    assert s.baseline_unmatched == 2
    assert "Nothing was compared" in s.baseline_report.read_text()
    argv = ["--matrix", str(tmp_path / "m.yaml"), "--trainer", STUB, "--no-progress", "--out",
            str(tmp_path / "new"), "--baseline", str(base / "base"), "--only", "NEW"]  # fmt: skip
    assert main(argv) == 1
    assert "against the baseline: nothing compared" in capsys.readouterr().out


def _record(spec, metrics):
    from ablations.store import RunRecord

    return RunRecord(
        spec.run_id, "b", spec.variant, spec.label, spec.scene, spec.scene_key, {}, spec.seed,
        "ok", "", metrics, {}, spec.config, {}, {}, None, None, None, 1, None, None, None,
    )  # fmt: skip


def test_a_baseline_of_zero_is_compared_absolutely(tmp_path):
    from ablations.gates.baseline import compare_to_baseline, format_changes, zero_tolerance
    from ablations.matrix.plan import build_plan

    (tmp_path / "m.yaml").write_text(MATRIX)
    specs = build_plan(tmp_path / "m.yaml", StubTrainer(), only=["NG+P"], seeds=[0]).selected
    base = {(s.variant, s.scene_key, s.seed): _record(s, {"f1": 0.0, "psnr": 0.0}) for s in specs}

    def rows(new):
        records = {s.run_id: _record(s, new) for s in specs}
        return {c.metric: c for c in compare_to_baseline(specs, records, base, ["f1", "psnr"], 5)}

    assert zero_tolerance("f1") == 0.0005 and zero_tolerance("psnr") == 0.005
    same = rows({"f1": 0.0004, "psnr": 0.0})  # F1 shows 0.000 in the tables: no change
    assert same["f1"].verdict == "same" and same["f1"].worse_abs == pytest.approx(-0.0004)
    moved = rows({"f1": 0.002, "psnr": -0.01})  # relative change from 0 is undefined
    assert moved["f1"].verdict == "improved" and moved["f1"].worse_pct is None
    assert moved["psnr"].verdict == "regressed" and moved["psnr"].worse_abs == pytest.approx(0.01)
    md = format_changes(list(moved.values()), "b", 5.0)
    assert "| regressed | NG+P | sphere | psnr | 0 | 0.00 | -0.01 | abs +0.01 |" in md
