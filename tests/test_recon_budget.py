"""Budgets: every schedule length scales with the steps, by hand."""

from __future__ import annotations

import pytest

from recon.budget import BUDGET_KEYS, budget_overrides
from recon.config import make_config
from recon.schedule import active_levels, cos_anneal, curvature_weight, stage, step_state


def test_the_schedule_lengths_scale_with_the_budget():
    cfg = make_config({"prior.enabled": True, "sampling.mode": "proposal"})
    assert cfg.train.steps == 1500
    got = budget_overrides(cfg, 6000)
    assert got == {
        "train.steps": 6000,
        "schedule.level_every": 600,  # 150 × 4
        "schedule.curvature_warmup": 1200,  # 300 × 4
        "schedule.lr_warmup": 200,  # 50 × 4
        "render.anneal_end": 2000,  # 500 × 4
        "prior.stage1_steps": 1200,  # 300 × 4
    }
    assert set(got) == {"train.steps", *BUDGET_KEYS}


def test_a_smaller_budget_rounds_and_keeps_zero_and_one():
    cfg = make_config({"schedule.curvature_warmup": 0, "schedule.lr_warmup": 1})
    got = budget_overrides(cfg, 100)  # factor 1/15
    assert got["schedule.level_every"] == 10  # 150 / 15
    assert got["schedule.curvature_warmup"] == 0  # off stays off
    assert got["schedule.lr_warmup"] == 1  # 1/15 rounds to 0, kept at 1
    assert got["render.anneal_end"] == 33  # 500 / 15 = 33.3


def test_each_phase_keeps_its_share_of_the_run():
    base = make_config({"prior.enabled": True, "sampling.mode": "proposal"})
    big = make_config({"prior.enabled": True, "sampling.mode": "proposal",
                       **budget_overrides(base, 6000)})  # fmt: skip
    for frac in (0.0, 0.05, 0.1, 0.2, 0.4, 0.7, 1.0):
        s0, s1 = round(frac * 1500), round(frac * 6000)
        assert active_levels(base, s0) == active_levels(big, s1)
        assert stage(base, s0) == stage(big, s1)
        a, b = step_state(base, s0), step_state(big, s1)
        assert a.eps == pytest.approx(b.eps)
        if frac > 0:  # the warm-up's first step is 1 / lr_warmup
            assert a.lr_scale == pytest.approx(b.lr_scale, abs=1e-3)
        assert cos_anneal(base, s0) == pytest.approx(cos_anneal(big, s1))
    eps0 = step_state(base, 0).eps
    assert curvature_weight(base, 150, eps0, eps0) == pytest.approx(
        curvature_weight(big, 600, eps0, eps0)
    )


def test_a_budget_below_one_step_is_refused():
    with pytest.raises(ValueError, match="budget"):
        budget_overrides(make_config({}), 0)
