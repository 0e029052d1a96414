"""`ablate --check`: threshold files (parsing, wildcards, aggregates, ratios, failures), bars
proposed from a store, and the CI matrix (smoke) held to its bars with the real trainer — and
failing them when the core gets worse (a test-only trainer that flips the eikonal term's sign).
"""

from __future__ import annotations

import shutil
import sqlite3
from pathlib import Path
from typing import Any
from unittest import mock

import pytest
from test_ablations_stub import StubTrainer

from ablations import run_matrix
from ablations.cli import main
from ablations.gates.check import load_thresholds
from ablations.matrix.plan import build_plan
from ablations.run.recon_trainer import ReconTrainer

THRESHOLDS = Path(__file__).parent / "thresholds"


class NegatedEikonalTrainer(ReconTrainer):
    """The recon trainer with L_eik's sign flipped inside the worker: a core that got worse.
    Its runs carry a context entry, so they never pass for the plain trainer's."""

    def context(self, resolved: dict[str, Any]) -> dict[str, Any]:
        return {**super().context(resolved), "test_bug": "negated eikonal"}

    def run(self, spec, out_dir):
        import recon.losses
        import recon.objective

        real = recon.losses.eikonal_loss

        def negated(grad):
            return -real(grad)

        # recon.objective imported the function by name: patch the name the loss calls too
        with mock.patch.object(recon.losses, "eikonal_loss", negated):
            with mock.patch.object(recon.objective, "eikonal_loss", negated):
                return super().run(spec, out_dir)


STUB = "test_ablations_stub:StubTrainer"
MATRIX = """\
name: c
variants:
  - {id: NG+P, overrides: {}}
  - {id: AG, overrides: {grad.mode: analytic}}
  - {id: MS, overrides: {prior.enabled: true}}
  - {id: MS-frozen, overrides: {prior.enabled: true, prior.freeze_proposal: true}}
  - {id: FAIL, overrides: {stub.fail: true}}
reference: NG+P
scenes: [sphere, bowl]
seeds: [0, 1]
metrics: [chamfer, f1, train_s]
charts: {plots: []}
"""


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    """The stub's runs of MATRIX on sphere (bowl never ran): chamfer 0.01 · (1 + 0.5 analytic)
    · (1 + 0.05 seed), f1 = 1 − 10 chamfer; FAIL fails."""
    root = tmp_path_factory.mktemp("check")
    (root / "m.yaml").write_text(MATRIX)
    run_matrix(root / "m.yaml", root / "out", trainer=StubTrainer(), scenes=["sphere"],
               progress=False, report=False)  # fmt: skip
    return root


def _check(root: Path, text: str, **kw):
    (root / "bars.yaml").write_text(text)
    return run_matrix(root / "m.yaml", root / "out", trainer=StubTrainer(), progress=False,
                      report=False, report_only=True, check=root / "bars.yaml", **kw)  # fmt: skip


def _rows(summary) -> dict:
    return {(b.where, b.subject, b.scene_key, b.metric, b.side): b for b in summary.bars}


def test_bars_mean_and_worst_by_hand(store):
    s = _check(
        store,
        """\
bars:
  - {variant: NG+P, scene: sphere, chamfer: {max: 0.0103}, f1: {min: 0.898}}
  - {variant: NG+P, scene: sphere, aggregate: worst, chamfer: {max: 0.0103}}
  - {variant: "*", scene: sphere, f1: {min: 0.8, max: 1}}
""",
    )
    rows = _rows(s)
    # NG+P: chamfer 0.01 and 0.0105 -> mean 0.01025 (passes 0.0103), worst 0.0105 (fails)
    mean = rows[("bars[0]", "NG+P", "sphere", "chamfer", "max")]
    assert mean.figure == pytest.approx(0.01025) and mean.verdict == "pass"
    assert mean.margin == pytest.approx(0.00005) and mean.seeds == (0, 1)
    worst = rows[("bars[1]", "NG+P", "sphere", "chamfer", "max")]
    assert worst.figure == pytest.approx(0.0105) and worst.verdict == "fail"
    assert worst.reason == "chamfer beyond the bar"
    # f1 = 1 − 10 chamfer: 0.9 and 0.895 -> mean 0.8975 < 0.898
    f1 = rows[("bars[0]", "NG+P", "sphere", "f1", "min")]
    assert f1.figure == pytest.approx(0.8975) and f1.verdict == "fail"
    assert f1.margin == pytest.approx(-0.0005)
    # the wildcard covers every variant on sphere; AG's f1: 0.85, 0.8425
    ag = rows[("bars[2]", "AG", "sphere", "f1", "min")]
    assert ag.figure == pytest.approx(0.84625) and ag.verdict == "pass"
    fail = rows[("bars[2]", "FAIL", "sphere", "f1", "min")]
    assert fail.verdict == "fail" and fail.figure is None
    assert fail.reason.startswith("seed 0: failed (RuntimeError: stub failure on FAIL)")
    assert {b.subject for b in s.bars if b.where == "bars[2]"} == {
        "NG+P", "AG", "MS", "MS-frozen", "FAIL"}  # fmt: skip
    assert s.exit_code == 1 and s.failed_bars == 4  # worst, f1, FAIL's min and max


def test_ratio_bars_and_missing_runs(store):
    s = _check(
        store,
        """\
aggregate: worst
ratios:
  - {ratio: AG / NG+P, scene: sphere, chamfer: {max: 1.4}}
  - {ratio: AG / NG+P, scene: sphere, aggregate: mean, chamfer: {max: 1.6}}
bars:
  - {variant: "MS*", scene: bowl, chamfer: {max: 1}}
""",
    )
    rows = _rows(s)
    # AG's chamfer is 1.5 × NG+P's on every seed: the worst per-seed ratio and mean/mean
    tight = rows[("ratios[0]", "AG / NG+P", "sphere", "chamfer", "max")]
    assert tight.figure == pytest.approx(1.5) and tight.verdict == "fail"
    loose = rows[("ratios[1]", "AG / NG+P", "sphere", "chamfer", "max")]
    assert loose.figure == pytest.approx(1.5) and loose.verdict == "pass"
    assert loose.aggregate == "mean" and tight.aggregate == "worst"
    # bowl never ran: a missing run fails its bar, with the reason
    for vid in ("MS", "MS-frozen"):
        b = rows[("bars[0]", vid, "bowl", "chamfer", "max")]
        assert b.verdict == "fail" and b.reason == "seed 0: not run; seed 1: not run"
    assert s.failed_bars == 3


def test_bars_outside_the_selection_are_not_selected_and_check_md(store):
    s = _check(store, """\
description: Held by hand.
bars:
  - {variant: "*", scene: sphere, chamfer: {max: 0.02}, note: from the stub}
""", only=["NG+P", "AG"])  # fmt: skip
    verdicts = {b.subject: b.verdict for b in s.bars}
    assert verdicts == {"NG+P": "pass", "AG": "pass", "MS": "not selected",
                        "MS-frozen": "not selected", "FAIL": "not selected"}  # fmt: skip
    assert s.exit_code == 0
    md = s.check_report.read_text()
    assert "5 limits: failed 0, passed 2, not selected 3" in md and "Held by hand." in md
    # NG+P: mean 0.01025 against 0.02: room 0.00975, 48.8 % of the bar
    row = "| pass | NG+P chamfer on sphere ≤ 0.0200 (mean) | 0.0103 | +0.00975 (+48.8 %) | 0,1 |"
    assert row in md and "from the stub" in md


def test_a_malformed_file_lists_every_problem_once_with_a_did_you_mean(store, capsys):
    text = """\
matrix: other
agregate: mean
bars:
  - {variant: NG-P, scene: sphre, chmafer: {max: 0.01}}
  - {variant: NG+P, chamfer: {maxx: 0.01}}
  - {variant: "XX*", f1: {}}
  - {variant: AG, f1: {min: 0.9, max: 0.5}, psnr: {min: "high"}}
ratios:
  - {ratio: AG NG+P, chamfer: {max: 1}}
"""
    (store / "bad.yaml").write_text(text)
    argv = ["--matrix", str(store / "m.yaml"), "--out", str(store / "out"), "--trainer", STUB,
            "--report-only", "--no-progress", "--check", str(store / "bad.yaml")]  # fmt: skip
    assert main(argv) == 2
    err = capsys.readouterr().err.splitlines()
    f = f"ablate: error: {store / 'bad.yaml'}"
    assert err == [
        f"{f}: bars[0].chmafer: unknown key 'chmafer'. "
        "Did you mean 'chamfer', 'visible.chamfer', 'chamfer_clamped'?",
        f"{f}: bars[1].chamfer.maxx: unknown key 'maxx'. Did you mean 'max'?",
        f"{f}: bars[2].f1: give max, min or both",
        f"{f}: bars[3].f1: min 0.9 is above max 0.5",
        f"{f}: bars[3].psnr.min: Input should be a valid number",
        f"{f}: agregate: unknown key 'agregate'. Did you mean 'aggregate'?",
    ]
    # the names are checked once the structure holds
    (store / "bad.yaml").write_text("""\
matrix: other
bars:
  - {variant: NG-P, scene: sphre, chamfer: {max: 0.01}}
  - {variant: "XX*", f1: {min: 0.5}}
ratios:
  - {ratio: AG NG+P, chamfer: {max: 1}}
  - {ratio: AG / NG, chamfer: {max: 1}}
""")
    assert main(argv) == 2
    err = capsys.readouterr().err.splitlines()
    assert err == [
        f"{f}: matrix: the bars are for matrix 'other', not 'c'",
        f"{f}: bars[0].variant: unknown variant 'NG-P'. Did you mean 'NG+P'?",
        f"{f}: bars[0].scene: unknown scene 'sphre'. Did you mean 'sphere'?",
        f"{f}: bars[1].variant: matches no variant 'XX*'.",
        f"{f}: ratios[0].ratio: 'AG NG+P': write it as 'A / B' (two variant ids)",
        f"{f}: ratios[1].ratio: unknown variant 'NG'. Did you mean 'NG+P', 'AG'?",
    ]
    (store / "bad.yaml").write_text("bars: [\n")
    assert main(argv) == 2
    (line,) = capsys.readouterr().err.splitlines()
    assert line.startswith(f"{f}: not valid YAML")


def test_cli_check_exit_codes(store, capsys):
    argv = ["--matrix", str(store / "m.yaml"), "--out", str(store / "out"), "--trainer", STUB,
            "--report-only", "--no-progress", "--only", "NG+P", "--check"]  # fmt: skip
    (store / "ok.yaml").write_text('bars: [{variant: "*", scene: sphere, chamfer: {max: 0.011}}]\n')
    assert main([*argv, str(store / "ok.yaml")]) == 0
    assert "check: fail 0, pass 1, not selected 4" in capsys.readouterr().out
    assert (store / "out" / "check.md").is_file()
    (store / "no.yaml").write_text("bars: [{variant: NG+P, scene: sphere, f1: {min: 0.95}}]\n")
    assert main([*argv, str(store / "no.yaml")]) == 1
    out = capsys.readouterr().out
    assert "check: FAIL NG+P f1 on sphere ≥ 0.950 (mean): f1 beyond the bar" in out
    assert main([*argv, str(store / "nowhere.yaml")]) == 2
    assert "--check" in capsys.readouterr().err
    assert main([*argv[:-1], "--dry-run", "--propose-bars", str(store / "p.yaml")]) == 2
    assert "leave out --dry-run" in capsys.readouterr().err


def test_proposed_bars_follow_the_rule_and_read_back(store):
    out = store / "proposed.yaml"
    s = run_matrix(store / "m.yaml", store / "out", trainer=StubTrainer(), progress=False,
                   report=False, report_only=True, propose=out, sigmas=3)  # fmt: skip
    text = out.read_text()
    # NG+P chamfer 0.01, 0.0105: mean 0.01025, std 0.00035355 (above the floor 2 % = 0.000205)
    # -> max 0.01025 + 3 × 0.00035355 = 0.0113107, rounded up to 4 digits: 0.01132
    assert "chamfer: {max: 0.01132}" in text
    # f1 0.9, 0.895: std 0.0035355 is under the floor 2 % × 0.8975 = 0.01795
    # -> min 0.8975 − 3 × 0.01795 = 0.84365, rounded down: 0.8436
    assert "f1: {min: 0.8436}" in text and "σ used 0.018 (floored)" in text
    # train_s, a cost figure: 1.0 on every seed, floored at 50 %: max 1 + 3 × 0.5 = 2.5
    assert "train_s: {max: 2.5}" in text
    head = " ".join(x[2:] for x in text.splitlines() if x.startswith("# "))
    assert "3 seed standard deviations" in head and f"from the store {store / 'out'}" in head
    assert "FAIL on sphere" not in text and "bowl" not in text  # no ok run, no bar
    # the file reads back, and its own store holds every bar
    assert s.proposed == out
    tf = load_thresholds(out, build_plan(store / "m.yaml", StubTrainer()))
    assert {b.variant for b in tf.bars} == {"NG+P", "AG", "MS", "MS-frozen"}
    again = _check(store, text, scenes=["sphere"])
    assert again.bars and {b.verdict for b in again.bars} == {"pass"}


def test_a_single_seed_bar_is_never_the_runs_exact_figure():
    from ablations.gates.bars import spread_floor

    # chamfer 0.0171 alone: σ = 2 % of it -> max 0.0171 + 3 × 0.000342 = 0.018126 -> 0.01813
    assert spread_floor("chamfer", 0.0171) == pytest.approx(0.000342)
    assert spread_floor("f1", 0.0) == 0.0005  # half a unit of F1's last table digit
    assert spread_floor("train_s", 40.0) == 20.0


def test_metrics_at_their_bound_are_warned_about_and_get_no_bar(tmp_path):
    text = MATRIX.replace("{stub.fail: true}", "{stub.no_surface: true}")
    text = text.replace(
        "metrics: [chamfer, f1, train_s]", "metrics: [chamfer, chamfer_clamped, f1, train_s]"
    )
    (tmp_path / "m.yaml").write_text(text)
    s = run_matrix(tmp_path / "m.yaml", tmp_path / "out", trainer=StubTrainer(), progress=False,
                   report=False, only=["FAIL", "NG+P"], scenes=["sphere"],
                   propose=tmp_path / "p.yaml")  # fmt: skip
    assert s.warnings == []  # NG+P's runs formed a surface: the scene is not saturated
    s = run_matrix(tmp_path / "m.yaml", tmp_path / "o2", trainer=StubTrainer(), progress=False,
                   report=False, only=["FAIL"], scenes=["sphere"],
                   propose=tmp_path / "p.yaml")  # fmt: skip
    # the clamped chamfer is bounded by the clamp, the unclamped one is not
    assert s.warnings == [
        "sphere: chamfer_clamped equals the protocol's distance clamp 0.1 in every ok run (2): "
        "every distance is beyond the clamp, so it cannot show a change (give the matrix a "
        "budget at which a surface forms)",
        "sphere: f1 is 0 in every ok run (2): it sits at its bound, so it cannot show a change "
        "(give the matrix a budget at which a surface forms)",
    ]
    text = (tmp_path / "p.yaml").read_text()
    assert "chamfer_clamped: no bar, chamfer_clamped equals the protocol's distance clamp" in text
    assert "chamfer: {max: 0.53}" in text  # 0.5 + 3 × 2 % of it: above the clamp, and a bar
    assert "f1: {min" not in text and "train_s: {max: 2.5}" in text


PAPER_STORE = Path(__file__).parent.parent / "reports" / "paper" / "results.sqlite"


@pytest.fixture
def as_the_stores_were_made(monkeypatch):
    """The committed stores' core runs were made on the PyTorch paths with torch's foreach
    AdamW, which their run ids say: they are read with the kernels off and `--set
    optim.fused=false` (docs/encoding.md, "Run identity"); runs made on the kernels since (the
    paper store's classical baselines) are shown for them (docs/ablations.md,
    "Implementations")."""
    import kernels

    monkeypatch.setenv("SURFBENCH_KERNELS", "off")
    monkeypatch.setattr(kernels, "_loaded", {})
    monkeypatch.setattr(kernels, "_failed", {})
    return ["optim.fused=false"]


def test_the_committed_paper_store_holds_its_bars(tmp_path, as_the_stores_were_made):
    """`ablate --matrix paper --report-only --check tests/thresholds/paper.yaml` on a copy of the
    committed store, without rebuilding the report (report=False): seconds, not minutes."""
    shutil.copy(PAPER_STORE, tmp_path / "results.sqlite")
    s = run_matrix("paper", tmp_path, report_only=True, report=False, progress=False,
                   check=THRESHOLDS / "paper.yaml", sets=as_the_stores_were_made)  # fmt: skip
    assert s.bars and s.failed_bars == 0 and s.exit_code == 0, [
        (b.subject, b.scene_key, b.metric, b.reason) for b in s.bars if b.verdict == "fail"
    ]
    # every run of today's plan is in the store, on one implementation or the other (a change
    # to the run ids shows here: the classical runs are on the kernels, the core's are not, so
    # 24 are due under their own ids), and every variant has bars
    assert sum(s.counts.values()) == len(s.plan) == 132 and s.left == 24
    assert {r.spec.variant for r in s.plan} == {b.subject for b in s.bars if "/" not in b.subject}
    assert {b.subject for b in s.bars if "/" in b.subject} == {"MS / NG+P"}


def test_the_quick_bars_name_the_quick_matrix():
    """tests/thresholds/quick.yaml reads against the bundled quick matrix: every variant, scene
    and metric it names is the matrix's (a renamed variant or scene fails here, not in a user's
    check)."""
    from ablations.run.recon_trainer import ReconTrainer

    tf = load_thresholds(THRESHOLDS / "quick.yaml", build_plan("quick", ReconTrainer()))
    assert {b.variant for b in tf.bars} == {"NG+P", "NG", "AG+P", "NG+P-curv"}


@pytest.mark.scan  # the capacity matrix has the bunny, whose scene reads the scan
def test_the_capacity_bars_are_autos_targets_on_the_object_scenes():
    """tests/thresholds/capacity.yaml holds model.size=auto to its targets (docs/capacity.md)
    on the five object scenes, as ratios to the default model."""
    from ablations.run.recon_trainer import ReconTrainer

    tf = load_thresholds(THRESHOLDS / "capacity.yaml", build_plan("capacity", ReconTrainer()))
    assert not tf.bars and {r.ratio for r in tf.ratios} == {"auto / default"}
    assert [r.scene for r in tf.ratios] == [
        "csg-object", "thin-rods", "bowl", "textureless-planes", "bunny",
    ]  # fmt: skip
    want = {"params": 0.30, "chamfer": 1.05, "train_s": 1.0}
    assert all({m: lim.max for m, lim in r.limits.items()} == want for r in tf.ratios)


CAPACITY_STORE = Path(__file__).parent.parent / "reports" / "capacity" / "results.sqlite"


@pytest.mark.scan  # the capacity matrix has the bunny, whose scene reads the scan
def test_the_committed_capacity_store_fails_the_bars_docs_explain(
    tmp_path, as_the_stores_were_made
):
    """`--check tests/thresholds/capacity.yaml` on a copy of the committed capacity store: every
    run of the matrix is in it, and the bars that fail are the four that docs/capacity.md
    explains ("What the ladder shows"): a change of them must change the docs."""
    shutil.copy(CAPACITY_STORE, tmp_path / "results.sqlite")
    s = run_matrix("capacity", tmp_path, report_only=True, report=False, progress=False,
                   check=THRESHOLDS / "capacity.yaml", sets=as_the_stores_were_made)  # fmt: skip
    missing = [(r.spec.variant, r.spec.scene_key, r.spec.seed) for r in s.plan if r.will_run]
    assert missing == [] and len(s.plan) == 72, missing
    failed = {(b.scene_key, b.metric) for b in s.bars if b.verdict == "fail"}
    assert failed == {
        ("csg-object", "chamfer"), ("csg-object", "train_s"), ("thin-rods", "chamfer"),
        ("textureless-planes", "params"),
    }  # fmt: skip
    assert len(s.bars) == 15 and s.exit_code == 1


STRESS_STORE = Path(__file__).parent.parent / "reports" / "stress" / "results.sqlite"


def test_the_committed_stress_store_holds_its_bars(tmp_path):
    """`ablate --matrix stress --report-only --check tests/thresholds/stress.yaml` on a copy of
    the committed store (made with the kernels, as a fresh clone runs): every run of the plan
    is in it, and every variant and axis with a bar holds it."""
    shutil.copy(STRESS_STORE, tmp_path / "results.sqlite")
    s = run_matrix("stress", tmp_path, report_only=True, report=False, progress=False,
                   check=THRESHOLDS / "stress.yaml")  # fmt: skip
    assert len(s.plan) == 225 and s.counts == {"ok": 219, "failed": 6}
    assert s.bars and s.failed_bars == 0 and len(s.bars) == 29, [
        (b.subject, b.metric, b.reason) for b in s.bars if b.verdict == "fail"
    ]


@pytest.mark.parametrize(
    "store", [PAPER_STORE, CAPACITY_STORE, STRESS_STORE], ids=["paper", "capacity", "stress"]
)
def test_a_committed_store_names_no_folder_of_the_clone_that_wrote_it(store):
    """Run folders, meshes, logs and matrix files are named relative to the store or the
    repository, so that a committed store reads the same in every clone."""
    with sqlite3.connect(store) as db:
        paths = [p for (p,) in db.execute("SELECT path FROM matrices")]
        paths += [p for row in db.execute("SELECT run_dir, mesh, log FROM runs") for p in row if p]
    assert paths and not [p for p in paths if Path(p).is_absolute()]
