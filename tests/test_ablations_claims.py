"""The claims table: every verdict from a store built by hand (metrics chosen per seed, the
intervals worked out below), the bench's claims from committed JSON, and claims.md in the report."""

from __future__ import annotations

import json

import pytest
from test_ablations_stub import StubTrainer

from ablations import run_matrix
from ablations.matrix.plan import build_plan
from ablations.report.claims import (
    CONTRADICTED,
    INCONCLUSIVE,
    NO_DATA,
    REPRODUCED,
    claim_rows,
    claims_markdown,
    claims_page,
    t_interval,
    verdict,
)
from ablations.run.trainer import RunOutcome
from ablations.store import Store

MATRIX = """\
name: claims
variants:
  - {id: NG+P, overrides: {}}
  - {id: AG+P, overrides: {grad.mode: analytic}}
  - {id: NG, overrides: {schedule.progressive: false}}
  - {id: NG+P-curv, overrides: {loss.curvature_weight: 0}}
  - {id: NG+P-warmup, overrides: {schedule.curvature_warmup: 0}}
  - {id: MS, overrides: {prior.enabled: true}}
  - {id: MS-frozen, overrides: {prior.enabled: true, prior.freeze_proposal: true}}
reference: NG+P
scenes: [sphere, bowl]
seeds: [0, 1, 2]
metrics: [chamfer, f1]
charts: {plots: []}
"""
REF = {"chamfer": {"sphere": [0.010, 0.011, 0.012], "bowl": [0.02] * 3}, "f1": 0.5,
       "normal_consistency": 0.8, "overall50": 0.01}  # fmt: skip
# per variant and metric: {scene: per-seed factor on the reference's figure}
FACTORS = {
    "AG+P": {"chamfer": {"sphere": [1.10, 1.12, 1.14], "bowl": [1.10, 1.12, 1.14]},
             "f1": {"sphere": [1.1, 1.2, 1.3], "bowl": [1.0, 1.0, 1.0]}},
    "NG": {"chamfer": {"sphere": [0.90, 0.92, 0.94], "bowl": [0.90, 0.92, 0.94]}},
    "NG+P-curv": {"normal_consistency": {"sphere": [0.9, None, None]}},
    "NG+P-warmup": {"chamfer": {"sphere": [0.5, 0.5, 0.5], "bowl": [1.05, 1.05, 1.05]}},
    "MS": {"overall50": {"sphere": [0.8, 0.9, 0.85]}},
}  # fmt: skip


def _ref(metric, scene, seed):
    v = REF[metric]
    return v[scene][seed] if isinstance(v, dict) else v


@pytest.fixture()
def store(tmp_path):
    """NG+P on every scene and seed; the others where FACTORS say (None: not recorded);
    MS-frozen only under other run ids (a 2-thread plan)."""
    (tmp_path / "m.yaml").write_text(MATRIX)
    plan = build_plan(tmp_path / "m.yaml", StubTrainer())
    with Store(tmp_path / "out" / "results.sqlite") as st:
        for spec in plan.runs:
            metrics = {m: _ref(m, spec.scene, spec.seed) for m in REF}
            if spec.variant != "NG+P":
                per = FACTORS.get(spec.variant, {})
                metrics = {}
                for m, scenes in per.items():
                    f = scenes.get(spec.scene, [None] * 3)[spec.seed]
                    if f is not None:
                        metrics[m] = _ref(m, spec.scene, spec.seed) * f
                if not metrics:
                    continue
            st.record_run(spec, RunOutcome("ok", "", metrics, env={"threads": 1}), "claims")
        other = build_plan(tmp_path / "m.yaml", StubTrainer(), threads=2, only=["MS-frozen"])
        for spec in other.selected:
            st.record_run(spec, RunOutcome("ok", "", {"chamfer": 0.01}), "claims")
    return tmp_path, plan


def test_the_t_interval_and_the_rule_by_hand():
    # [10, 12, 14]: mean 12, s = 2, t(0.975, 2) = 4.302653 -> ± 4.302653 · 2 / √3 = ± 4.96828
    iv = t_interval([10.0, 12.0, 14.0])
    assert (iv.n, iv.mean) == (3, 12.0)
    assert iv.lo == pytest.approx(7.03172, abs=1e-5) and iv.hi == pytest.approx(16.96828, abs=1e-5)
    assert verdict(iv, +1) == REPRODUCED and verdict(iv, -1) == CONTRADICTED
    wide = t_interval([10.0, 20.0, 30.0])  # s = 10: ± 24.84, the interval holds 0
    assert wide.lo == pytest.approx(-4.8414, abs=1e-4) and verdict(wide, +1) == INCONCLUSIVE
    assert verdict(t_interval([5.0]), +1) == INCONCLUSIVE  # one pair: no interval
    assert verdict(t_interval([]), +1) == NO_DATA
    assert verdict(t_interval([0.0, 0.0, 0.0]), +1) == INCONCLUSIVE  # [0, 0] does not exclude 0


def test_every_verdict_comes_from_the_store(store):
    root, plan = store
    with Store(root / "out" / "results.sqlite") as st:
        ids = {s.run_id for s in plan.runs}
        records = {k: r for k, r in st.runs().items() if k in ids}
    rows = {r.key: r for r in claim_rows(plan, records, elsewhere={"MS-frozen": 6})}
    # AG+P's chamfer +10, +12, +14 % on both scenes: pooled mean 12, s = √(16/5), n = 6,
    # t(0.975, 5) = 2.570582 -> ± 1.87727
    ng = rows["numerical-gradients"]
    assert ng.verdict == REPRODUCED and ng.tested_on == ("sphere", "bowl")
    assert ng.interval.lo == pytest.approx(12 - 1.87727, abs=1e-4) and ng.interval.n == 6
    assert [v for _, _, v in ng.per_scene] == [REPRODUCED, REPRODUCED]
    assert ng.ours == "AG+P / NG+P: 1.120" and "1500" not in ng.budget
    assert ng.budget == "100 steps × 512 rays, the scenes' own image size, 3 seeds"
    # F1 claimed lower; +10, +20, +30 % on sphere and 0 on bowl: the interval holds 0
    f1 = rows["numerical-gradients-f1"]
    assert f1.verdict == INCONCLUSIVE and [v for _, _, v in f1.per_scene] == [INCONCLUSIVE] * 2
    # NG's chamfer is 6-10 % lower, the paper says higher
    assert rows["coarse-to-fine"].verdict == CONTRADICTED
    # one pair only
    curv = rows["curvature-loss"]
    assert curv.verdict == INCONCLUSIVE and curv.interval.n == 1
    # tested on bowl only (+5 % each seed; sphere's -50 % does not count)
    warm = rows["curvature-warmup"]
    assert warm.verdict == REPRODUCED and warm.tested_on == ("bowl",)
    assert (warm.interval.lo, warm.interval.hi) == pytest.approx((5.0, 5.0))
    # MS's Overall50 -20, -10, -15 %: s = 5, ± 12.42 -> [-27.4, -2.6]
    prior = rows["mvs-prior"]
    assert prior.verdict == REPRODUCED and prior.interval.hi == pytest.approx(-2.579, abs=1e-3)
    assert "0.1145 / 0.1221" in prior.paper_figure
    frozen = rows["frozen-proposal"]
    assert frozen.verdict == NO_DATA and "6 of MS-frozen" in frozen.note
    # MS-nocc is not in the matrix
    assert rows["nocc"].verdict == NO_DATA and rows["nocc"].note == "MS-nocc not in this matrix"
    assert rows["mvs-speed"].verdict == NO_DATA and "python -m bench prior_mvs" in rows[
        "mvs-speed"].note  # fmt: skip
    md = claims_markdown(list(rows.values()))
    line = next(x for x in md.splitlines() if x.startswith("| **coarse-to-fine**"))
    assert "**contradicted**" in line and "-8.0 % [" in line


def _bench(root, name, light_s, full_s, o50=(0.0056, 0.0055), o95=(0.0153, 0.0147)):
    rows = {
        "light": {"patchmatch_s": light_s, "overall50": o50[0], "overall95": o95[0]},
        "full": {"patchmatch_s": full_s, "overall50": 0.0055, "overall95": 0.0155},
        "full_fused": {"patchmatch_s": full_s, "overall50": o50[1], "overall95": o95[1]},
    }
    figures = {"scene": "csg-object", "views": 24, "sweeps": 4, "threads": 2, "rows": rows}
    (root / "out" / "bench").mkdir(parents=True, exist_ok=True)
    (root / "out" / "bench" / name).write_text(json.dumps(figures))


def test_the_bench_claims_come_from_the_committed_bench_figures(store):
    root, plan = store

    def rows():
        with Store(root / "out" / "results.sqlite") as st:
            text = claims_page(plan, st, root / "out")
        got = {}
        for key in ("mvs-speed", "mvs-comparable"):
            line = next(x for x in text.splitlines() if x.startswith(f"| **{key}**"))
            got[key] = line.split(" | ")[4].strip("*")
        return got, text

    _bench(root, "prior_mvs-a.json", 70.0, 111.0)  # 1.59x; light / fused 1.018 and 1.041
    got, text = rows()
    assert got == {"mvs-speed": CONTRADICTED, "mvs-comparable": REPRODUCED}
    assert "Ours: 1.59." in text and "Ours: 1.018 / 1.041." in text
    _bench(root, "prior_mvs-b.json", 100.0, 450.0, o95=(0.0200, 0.0150))  # 4.5x; 1.333
    got, _ = rows()
    assert got == {"mvs-speed": INCONCLUSIVE, "mvs-comparable": INCONCLUSIVE}
    (root / "out" / "bench" / "prior_mvs-a.json").unlink()
    got, _ = rows()
    assert got == {"mvs-speed": REPRODUCED, "mvs-comparable": CONTRADICTED}


def test_the_report_writes_claims_md_when_the_matrix_has_a_claim(tmp_path):
    text = MATRIX.replace("seeds: [0, 1, 2]", "seeds: [0, 1]")
    (tmp_path / "m.yaml").write_text(text)
    run_matrix(tmp_path / "m.yaml", tmp_path / "out", trainer=StubTrainer(), progress=False,
               only=["NG+P", "AG+P"], scenes=["sphere"])  # fmt: skip
    md = (tmp_path / "out" / "claims.md").read_text()
    # the stub: AG+P's chamfer is 1.5 × NG+P's on every seed -> +50 % [50, 50]
    assert "| **numerical-gradients** |" in md and "+50.0 % [+50.0, +50.0] (2)" in md
    # the same rows are a section of index.html (with its anchor in the contents) and index.md
    page = (tmp_path / "out" / "index.html").read_text()
    assert '<section id="claims">' in page and 'href="#claims"' in page
    assert "<td>numerical-gradients</td>" in page and "+50.0 % [+50.0, +50.0] (2)" in page
    assert "+50.0 % [+50.0, +50.0] (2)" in (tmp_path / "out" / "index.md").read_text()
    # a matrix without a claim's pair of variants (smoke: NG+P and AG) gets no claims.md
    (tmp_path / "s.yaml").write_text(
        "name: s\nvariants:\n  - {id: NG+P, overrides: {}}\n"
        "  - {id: AG, overrides: {grad.mode: analytic, schedule.progressive: false}}\n"
        "scenes: [sphere]\nseeds: [0]\nmetrics: [chamfer]\ncharts: {plots: []}\n"
    )
    run_matrix(tmp_path / "s.yaml", tmp_path / "o2", trainer=StubTrainer(), progress=False)
    assert (tmp_path / "o2" / "index.md").is_file() and not (tmp_path / "o2" / "claims.md").exists()
    assert '<section id="claims">' not in (tmp_path / "o2" / "index.html").read_text()


def test_each_claim_says_how_far_its_test_is_from_the_papers_regime(store):
    root, plan = store
    with Store(root / "out" / "results.sqlite") as st:
        ids = {s.run_id for s in plan.runs}
        records = {k: r for k, r in st.runs().items() if k in ids}
    rows = {r.key: r for r in claim_rows(plan, records)}
    ng = rows["numerical-gradients"]  # the stub's 100 steps against 500,000
    assert ng.paper_regime == "500,000 steps, object scenes, 49–1107 views, 1600 × 1200 (DTU)"
    assert ng.tested_regime == ("100 (1/5,000 of the paper's) steps, object scenes, 48 views, "
                                "128 × 128")  # fmt: skip
    assert ng.outside == "a budget of 1/5,000 of the paper's; 48 views or fewer against the " \
        "paper's 49+"  # fmt: skip
    prior = rows["mvs-prior"]  # MegaSurf's airborne claim tested on objects
    assert prior.outside == ("a budget of 1/2,000 of the paper's; object scenes, not airborne "
                             "ones; 48 views or fewer against the paper's 738+")  # fmt: skip
    assert rows["core-vs-tsdf"].paper_regime == ""  # the baseline claim has no paper regime
    md = claims_markdown(list(rows.values()))
    line = next(x for x in md.splitlines() if x.startswith("| **mvs-prior**"))
    assert line.rstrip("|").rstrip().endswith("738+")
    assert "Outside the paper's regime: a budget of 1/5,000" in md


def test_a_regime_of_both_kinds_says_which_leave_the_papers():
    from ablations.report.regime import PAPER_REGIMES, TestedRegime, departures

    ms = PAPER_REGIMES["MegaSurf"]
    both = TestedRegime((), ("airborne", "object"), (1000,), ())
    assert departures(ms, both) == "object scenes beside airborne ones"
    assert departures(ms, TestedRegime((), ("object",), (1000,), ())) == (
        "object scenes, not airborne ones"
    )
    assert departures(ms, TestedRegime((), ("airborne",), (1000,), ())) == ""
