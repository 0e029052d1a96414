"""A matrix's `budgets`: each of the core's variants at each budget, its schedules scaled by
the trainer, its own run ids; command variants once; clear errors."""

from __future__ import annotations

import textwrap
from pathlib import Path

import pytest

from ablations.matrix.model import MatrixError, parse_matrix
from ablations.matrix.plan import build_plan
from ablations.run.recon_trainer import ReconTrainer
from tests.test_ablations_stub import StubTrainer

MATRIX = """\
name: b
base: {train.steps: 1500}
variants:
  - {id: NG+P, overrides: {}}
  - {id: AG+P, label: analytic, overrides: {grad.mode: analytic}}
  - id: hull
    method: {kind: command, run: "python -m classical hull --data {data} --out {out}",
             format: idr, version: c1}
scenes: [csg-object]
seeds: [0, 1]
metrics: [chamfer]
budgets: [1500, 6000]
"""


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "m.yaml"
    p.write_text(textwrap.dedent(text))
    return p


def test_each_core_variant_runs_at_each_budget(tmp_path):
    m = parse_matrix(_write(tmp_path, MATRIX))
    assert [v.id for v in m.variants] == ["NG+P@1500", "NG+P@6000", "AG+P@1500", "AG+P@6000",
                                          "hull"]  # fmt: skip
    assert [v.budget for v in m.variants] == [1500, 6000, 1500, 6000, None]
    assert m.variant("AG+P@6000").label == "analytic, 6000 steps"
    assert m.variant("AG+P@6000").written_id == "AG+P"
    assert m.reference == "NG+P@1500"


def test_the_plan_scales_each_budget_and_gives_it_its_own_ids(tmp_path):
    plan = build_plan(_write(tmp_path, MATRIX), ReconTrainer())
    by = {(r.variant, r.seed): r for r in plan.runs}
    big = by[("NG+P@6000", 0)].config
    small = by[("NG+P@1500", 0)].config
    assert big["train"]["steps"] == 6000 and small["train"]["steps"] == 1500
    assert big["schedule"]["level_every"] == 4 * small["schedule"]["level_every"]
    assert big["schedule"]["curvature_warmup"] == 4 * small["schedule"]["curvature_warmup"]
    assert big["train"]["log_every"] == small["train"]["log_every"]  # upkeep does not scale
    assert len({r.run_id for r in plan.runs}) == len(plan.runs) == 2 * 5
    # the budget as written is the same run as the config without budgets
    plain = build_plan(_write(tmp_path, MATRIX.replace("budgets: [1500, 6000]\n", "")),
                       ReconTrainer())  # fmt: skip
    ids = {(r.variant, r.seed): r.run_id for r in plain.runs}
    assert ids[("NG+P", 0)] == by[("NG+P@1500", 0)].run_id


def test_only_names_a_variant_at_every_budget(tmp_path):
    plan = build_plan(_write(tmp_path, MATRIX), ReconTrainer(), only=["AG+P"])
    assert {r.variant for r in plan.selected} == {"AG+P@1500", "AG+P@6000"}
    plan = build_plan(_write(tmp_path, MATRIX), ReconTrainer(), only=["AG+P@6000"])
    assert {r.variant for r in plan.selected} == {"AG+P@6000"}


@pytest.mark.parametrize(
    "budgets, says",
    [("[0, 100]", "step counts >= 1"), ("[100, 100]", "repeat"), ("6000", "a list")],
)
def test_bad_budgets_are_matrix_errors(tmp_path, budgets, says):
    text = MATRIX.replace("budgets: [1500, 6000]", f"budgets: {budgets}")
    with pytest.raises(MatrixError, match=says):
        parse_matrix(_write(tmp_path, text))


def test_a_trainer_without_the_hook_says_so(tmp_path):
    text = MATRIX.replace("csg-object", "sphere").split("  - id: hull")[0]
    text += "scenes: [sphere]\nseeds: [0]\nmetrics: [chamfer]\nbudgets: [100, 200]\n"
    with pytest.raises(MatrixError, match="cannot scale a config to a budget"):
        build_plan(_write(tmp_path, text), StubTrainer())


# ---- claims per budget, on a stub whose AG+P overtakes NG+P with the budget ----------------

from ablations import run_matrix  # noqa: E402
from ablations.run.trainer import RunOutcome, RunSpec  # noqa: E402


class BudgetStub(StubTrainer):
    """The stub with budgets: AG+P's chamfer is 1.5× NG+P's at 100 steps and 0.9× at 400."""

    def budget_overrides(self, overrides, steps):
        return {"train.steps": steps}

    def run(self, spec: RunSpec, out_dir: Path) -> RunOutcome:
        out = super().run(spec, out_dir)
        steps = spec.config["train"]["steps"]
        if spec.variant.startswith("AG+P") and steps == 400:
            m = {**out.metrics, "chamfer": out.metrics["chamfer"] * 0.6}  # 0.015 -> 0.009
            return RunOutcome(out.status, out.reason, m, mesh=out.mesh, log=out.log)
        return out


def test_claims_get_a_verdict_per_budget_and_say_where_the_sign_changes(tmp_path):
    text = """\
name: budget-claims
variants:
  - {id: NG+P, overrides: {}}
  - {id: AG+P, overrides: {grad.mode: analytic}}
scenes: [sphere]
seeds: [0, 1, 2]
metrics: [chamfer, f1]
charts: {plots: []}
budgets: [100, 400]
"""
    s = run_matrix(_write(tmp_path, text), tmp_path / "out", trainer=BudgetStub(),
                   progress=False)  # fmt: skip
    assert s.counts == {"ok": 12}
    md = (tmp_path / "out" / "claims.md").read_text()
    row100 = next(x for x in md.splitlines() if x.startswith("| **numerical-gradients** @ 100 "))
    row400 = next(x for x in md.splitlines() if x.startswith("| **numerical-gradients** @ 400 "))
    assert "**reproduced**" in row100 and "+50.0 %" in row100
    assert "**contradicted**" in row400 and "-10.0 %" in row400
    assert "- **numerical-gradients**: the mean Δ changes sign between 100 and 400 steps." in md
    assert "![the claims' Δ against the budget](charts/claims-budget.png)" in md
    assert (tmp_path / "out" / "charts" / "claims-budget.png").is_file()
