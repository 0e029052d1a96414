from __future__ import annotations

import pytest

from recon.config import VARIANTS, make_config
from recon.encoding import HashGrid
from recon.schedule import StepState, step_state
from schema import flatten, to_dict

BASE = {
    "encoding.levels": 6,
    "encoding.base_resolution": 16,
    "encoding.finest_resolution": 512,  # b = 2: resolutions 16, 32, ..., 512
    "schedule.start_levels": 2,
    "schedule.level_every": 100,
    "schedule.curvature_warmup": 200,
    "schedule.lr_warmup": 10,
    "schedule.lr_decay": "cosine",
    "schedule.lr_final": 0.1,
    "loss.curvature_weight": 0.5,
    "train.steps": 1010,
}


@pytest.mark.parametrize(
    "levels, base, finest", [(6, 16, 512), (8, 16, 256), (12, 16, 2048), (16, 16, 2048), (1, 8, 8)]
)
def test_eps_is_a_cell_of_the_hash_grids_finest_active_level(levels, base, finest):
    grid = HashGrid(levels, 1, 10, base, finest, impl="reference")
    cfg = make_config(
        {
            **BASE,
            "encoding.levels": levels,
            "encoding.base_resolution": base,
            "encoding.finest_resolution": finest,
            "schedule.start_levels": 1,
            "grad.eps_cells": 0.5,
        }
    )
    for step in (0, 100, 250, 10_000):
        s = step_state(cfg, step)
        assert s.eps == 0.5 * grid.cell_size(s.active_levels - 1)


def test_step_state_by_hand():
    cfg = make_config(BASE)
    s0 = step_state(cfg, 0)
    assert s0 == StepState(2, 1 / 32, 1.0, 0.0, 0.1, 1, s0.cos_anneal)
    s = step_state(cfg, 150)  # 2 + 150 // 100 = 3 levels, finest active res 64
    assert s.active_levels == 3 and s.eps == pytest.approx(1 / 64)
    assert s.curvature_weight == pytest.approx(0.5 * 150 / 200)
    assert step_state(cfg, 9).lr_scale == pytest.approx(1.0)  # (9 + 1) / 10
    s = step_state(cfg, 510)  # half-way through the decay: 0.1 + 0.9 * (1 + cos(pi/2)) / 2
    assert s.active_levels == 6 and s.eps == pytest.approx(1 / 512)
    assert s.lr_scale == pytest.approx(0.55) and s.curvature_weight == 0.5
    assert step_state(cfg, 1010).lr_scale == pytest.approx(0.1)
    assert step_state(cfg, 10_000).active_levels == 6


def test_not_progressive_means_all_levels_and_the_finest_eps():
    cfg = make_config({**BASE, "schedule.progressive": False, "grad.eps_cells": 0.5})
    for step in (0, 50, 999):
        s = step_state(cfg, step)
        assert s.active_levels == 6 and s.eps == pytest.approx(0.5 / 512) and s.eps_cells == 0.5


def test_lr_decay_kinds():
    cfg = make_config({**BASE, "schedule.lr_decay": "exponential"})
    assert step_state(cfg, 510).lr_scale == pytest.approx(0.1**0.5)
    cfg = make_config({**BASE, "schedule.lr_decay": "none", "schedule.lr_warmup": 0})
    assert step_state(cfg, 0).lr_scale == 1.0 and step_state(cfg, 900).lr_scale == 1.0


def _series(cfg, field):
    return [getattr(step_state(cfg, s), field) for s in range(cfg.train.steps + 1)]


def test_progressive_flag_leaves_the_curvature_schedule_unchanged():
    ngp = make_config({**BASE, **VARIANTS["NG+P"]})
    ng = make_config({**BASE, **VARIANTS["NG"]})
    assert _series(ng, "curvature_weight") == _series(ngp, "curvature_weight")
    assert _series(ng, "lr_scale") == _series(ngp, "lr_scale")
    assert _series(ng, "active_levels") != _series(ngp, "active_levels")


def test_warmup_flag_leaves_levels_eps_and_lr_unchanged():
    ngp = make_config({**BASE, **VARIANTS["NG+P"]})
    nw = make_config({**BASE, **VARIANTS["NG+P-warmup"]})
    for field in ("active_levels", "eps", "lr_scale", "stage"):
        assert _series(nw, field) == _series(ngp, field)
    assert _series(nw, "curvature_weight") != _series(ngp, "curvature_weight")
    assert all(w == 0.5 for w in _series(nw, "curvature_weight"))


def test_each_variant_changes_the_inputs_it_names():
    default = flatten(to_dict(make_config(BASE)))
    for name, overrides in VARIANTS.items():
        cfg = flatten(to_dict(make_config({**BASE, **overrides})))
        changed = {key for key, value in cfg.items() if value != default[key]}
        assert changed == set(overrides), name


def test_eps_decay_couples_curvature_to_eps_by_design():
    cfg = make_config({**BASE, "schedule.curvature_eps_decay": True})
    s = step_state(cfg, 250)  # 4 levels: eps = 1/128, eps(0) = 1/32 -> factor 1/4
    assert s.curvature_weight == pytest.approx(0.5 * 0.25)


def test_cos_anneal():
    cfg = make_config({**BASE, "render.anneal_end": 100})
    assert [step_state(cfg, s).cos_anneal for s in (0, 50, 100, 500)] == [0.0, 0.5, 1.0, 1.0]
    assert step_state(make_config({"render.anneal_end": 0}), 0).cos_anneal == 1.0
