"""Every scheduled quantity of a run, from one pure function `step_state(cfg, step)`.

docs/design.md, "Formulas": `start_levels` hash levels are active at step 0 and one more every
`level_every` steps; eps = eps_cells x the cell size of the finest active level (the resolutions
are recon.levels.grid_resolutions, so eps always matches HashGrid.cell_size); the curvature
weight warms up linearly, w_curv(step) = w_curv * min(1, step / warmup). Each variant flag changes
exactly one input: `schedule.progressive` only the level count (hence eps), `curvature_warmup` only
the curvature weight, so a leave-one-out ablation changes one thing (docs/design.md,
"Configuration": turning off coarse-to-fine in Neuralangelo's code also changes its curvature
schedule). The optional eps decay of the curvature weight (Neuralangelo's code) couples the two on
purpose and is off by default.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from recon.config import Config
from recon.levels import grid_resolutions

__all__ = ["StepState", "step_state", "lr_scale", "cos_anneal"]


@dataclass(frozen=True)
class StepState:
    """The scheduled values at one step (fixed fields, whatever the flags)."""

    active_levels: int  # hash levels switched on
    eps: float  # numerical-gradient step in normalised encoding units ([0, 1]^3)
    eps_cells: float  # eps / cell size of the finest active level
    curvature_weight: float  # w_curv(step)
    lr_scale: float  # multiplier of every base learning rate
    stage: int  # training stage: 1, or 2 after prior.stage1_steps when prior.enabled (MegaSurf)
    cos_anneal: float  # NeuS cos-annealing ratio in [0, 1]


def active_levels(cfg: Config, step: int) -> int:
    """start_levels at step 0, one more every level_every steps; all levels when not progressive."""
    levels = cfg.encoding.levels
    if not cfg.schedule.progressive:
        return levels
    return min(levels, cfg.schedule.start_levels + max(step, 0) // cfg.schedule.level_every)


def lr_scale(cfg: Config, step: int) -> float:
    """Linear warm-up to 1 over lr_warmup steps, then cosine / exponential decay to lr_final.

    cosine: s = f + (1 - f) (1 + cos(pi p)) / 2; exponential: s = f^p, with p the fraction of
    the post-warm-up steps done and f = lr_final.
    """
    sc = cfg.schedule
    if sc.lr_warmup > 0 and step < sc.lr_warmup:
        return (step + 1) / sc.lr_warmup
    span = max(cfg.train.steps - sc.lr_warmup, 1)
    p = min(max(step - sc.lr_warmup, 0) / span, 1.0)
    if sc.lr_decay == "cosine":
        return sc.lr_final + (1.0 - sc.lr_final) * 0.5 * (1.0 + math.cos(math.pi * p))
    if sc.lr_decay == "exponential":
        return sc.lr_final**p
    return 1.0


def cos_anneal(cfg: Config, step: int) -> float:
    """NeuS: the cos estimate is annealed from the 'always half-visible' one to the true cos."""
    end = cfg.render.anneal_end
    return 1.0 if end <= 0 else min(1.0, step / end)


def curvature_weight(cfg: Config, step: int, eps: float, eps0: float) -> float:
    """w_curv(step) = w_curv * min(1, step / warmup) (* eps / eps0 when curvature_eps_decay)."""
    w = cfg.loss.curvature_weight
    warm = cfg.schedule.curvature_warmup
    if warm > 0:
        w *= min(1.0, step / warm)
    if cfg.schedule.curvature_eps_decay:
        w *= eps / eps0
    return w


def stage(cfg: Config, step: int) -> int:
    """MegaSurf: stage 1 (proposal + geometry on the prior) for prior.stage1_steps steps, then
    stage 2 (everything, with colour). Without the prior there is one stage: 1."""
    if cfg.prior.enabled and step >= cfg.prior.stage1_steps:
        return 2
    return 1


def step_state(cfg: Config, step: int) -> StepState:
    """All scheduled values at `step` (pure: depends on cfg and step only)."""
    enc = cfg.encoding
    res = grid_resolutions(enc.levels, enc.base_resolution, enc.finest_resolution)
    n_active = active_levels(cfg, step)
    eps = cfg.grad.eps_cells / res[n_active - 1]
    eps0 = cfg.grad.eps_cells / res[active_levels(cfg, 0) - 1]
    return StepState(
        active_levels=n_active,
        eps=eps,
        eps_cells=cfg.grad.eps_cells,
        curvature_weight=curvature_weight(cfg, step, eps, eps0),
        lr_scale=lr_scale(cfg, step),
        stage=stage(cfg, step),
        cos_anneal=cos_anneal(cfg, step),
    )
