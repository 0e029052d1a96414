"""A training budget and the schedules that scale with it (docs/recon.md, "Budgets").

Neuralangelo sets its schedules as fractions of `max_iter`: the coarse-to-fine step, the
curvature weight's warm-up, the learning-rate warm-up; its learning-rate decay and the shrinking
numerical-gradient step (ε follows the active level) run over the whole budget. A run at another
budget scales every schedule length of its config by steps / train.steps, so that each phase
keeps its share of the run. The decay (`schedule.lr_decay`, to `lr_final` at the last step) is
already relative to the run's length. Upkeep intervals (grid refresh, logs, checkpoints, curve
points) and the occupancy grid's start, which is about how soon a first surface forms, do not
scale.
"""

from __future__ import annotations

from typing import Any

from recon.config import Config

__all__ = ["BUDGET_KEYS", "budget_overrides"]

# schedule lengths, in steps, that are a share of the run (each one a config key)
BUDGET_KEYS = (
    "schedule.level_every",
    "schedule.curvature_warmup",
    "schedule.lr_warmup",
    "render.anneal_end",
    "prior.stage1_steps",
)


def _get(cfg: Any, key: str) -> Any:
    for part in key.split("."):
        cfg = getattr(cfg, part)
    return cfg


def budget_overrides(cfg: Config, steps: int) -> dict[str, Any]:
    """The overrides that train `cfg` for `steps` steps with its schedules scaled by
    steps / cfg.train.steps (rounded to whole steps; a positive length stays ≥ 1, 0 stays 0)."""
    if steps < 1:
        raise ValueError(f"a budget is a number of steps >= 1, got {steps}")
    factor = steps / cfg.train.steps
    out: dict[str, Any] = {"train.steps": steps}
    for key in BUDGET_KEYS:
        value = _get(cfg, key)
        out[key] = 0 if value == 0 else max(1, round(value * factor))
    return out
