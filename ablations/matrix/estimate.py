"""The plan's cost estimate (`ablate --dry-run`): each run's seconds from the finished runs of
the store (docs/ablations.md, the paragraph on `--dry-run`).

A recorded run costs what it cost (`run_seconds`); a run never recorded is estimated from the
finished runs of its variant and scene, scaled to its steps, else from its variant's seconds per
step on other scenes, else from every finished run's, and the listing marks how each estimate was
found.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from ablations.gates.check import stale_reason
from ablations.matrix.plan import Plan
from ablations.run.trainer import RunSpec
from ablations.store import Store

__all__ = ["PlanRow", "est_notes", "est_text", "estimates", "fmt_s", "run_seconds"]


@dataclass(frozen=True)
class PlanRow:
    spec: RunSpec
    status: str | None  # status in the store, None when never run
    will_run: bool
    est_s: float | None  # estimated seconds (from finished runs), None when unknown
    steps: int | None  # train.steps of the resolved config, when it has one
    basis: str = ""  # how est_s was found (`_estimate`)
    differs: tuple[str, ...] = ()  # config keys besides train.steps that differ from that basis
    stale: str = ""  # why a stored row with this id does not count as this run


def _steps(spec: RunSpec) -> int | None:
    steps = (spec.config.get("train") or {}).get("steps")
    return int(steps) if isinstance(steps, int) else None


def run_seconds(rec: Any) -> float | None:
    """What a run costs to redo: train + extraction + evaluation (geometry and held-out
    rendering) seconds from its cost figures (train_s adds up over resumes), else its wall
    time. wall_s alone understates a run that resumed from a checkpoint (it counts only the
    last invocation); the prior's build (prior_s) is left out: the cache builds it once per
    scene."""
    parts = [rec.cost.get(k) for k in ("train_s", "extract_s", "geometry_s", "eval_s")]
    if isinstance(parts[0], (int, float)) and parts[0] > 0:
        return float(sum(p for p in parts if isinstance(p, (int, float))))
    return rec.wall_s or None


_FIXED = ("extract_s", "geometry_s", "eval_s")  # per-run costs that do not grow with steps


def _number(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and x > 0


def _cost_parts(rec: Any) -> tuple[float, float, int] | None:
    """(seconds that grow with steps, seconds that do not, steps) of a finished run: train_s
    and extraction + evaluation, or the wall time alone for a trainer without cost figures."""
    steps = (rec.config.get("train") or {}).get("steps")
    if not isinstance(steps, int) or steps <= 0:
        return None
    if _number(rec.cost.get("train_s")):
        fixed = sum(rec.cost[k] for k in _FIXED if _number(rec.cost.get(k)))
        return float(rec.cost["train_s"]), float(fixed), steps
    return (float(rec.wall_s), 0.0, steps) if _number(rec.wall_s) else None


def _flat(d: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    out = {}
    for k, v in d.items():
        if isinstance(v, Mapping):
            out.update(_flat(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def _differs(a: Mapping[str, Any], b: Mapping[str, Any]) -> set[str]:
    """Config keys (dotted) whose values differ, besides the seed and train.steps. A key only
    one of them has is a knob added since the older run was made: not a difference."""
    fa, fb = _flat(a), _flat(b)
    keys = (fa.keys() & fb.keys()) - {"seed", "train.steps"}
    return {k for k in keys if fa[k] != fb[k]}


def _per_step(runs: list, steps: int, fixed_from: list) -> float | None:
    """Seconds of a `steps`-step run at `runs`' mean training seconds per step, plus the mean
    extraction and evaluation seconds of `fixed_from` (of `runs` where it has none)."""
    rates = [p for p in map(_cost_parts, runs) if p is not None]
    if not rates:
        return None
    fixed = [p[1] for p in map(_cost_parts, fixed_from) if p is not None]
    fixed = fixed or [f for _, f, _ in rates]
    return sum(t / n for t, _, n in rates) / len(rates) * steps + sum(fixed) / len(fixed)


def _estimate(
    spec: RunSpec, same: list, kin: list, scene: list, everyone: list
) -> tuple[float | None, str, tuple]:
    """A run never recorded: from the finished runs of its variant and scene (`same`), each
    scaled to this run's steps (train seconds × steps / their steps, plus their extraction and
    evaluation seconds); else from its variant's seconds per training step on other scenes
    (`kin`: a model's size sets its step time more than the scene does), with the extraction
    and evaluation seconds of the scene's finished runs (`scene`: the image size sets those);
    else from every finished run's seconds per step. Returns (seconds, basis, config keys that
    also differ and that the scaling cannot account for)."""
    steps = _steps(spec)
    parts = [(r, _cost_parts(r)) for r in same]
    parts = [(r, p) for r, p in parts if p is not None]
    if parts and steps:
        ests = [train / n * steps + fixed for _, (train, fixed, n) in parts]
        keys = set().union(*(_differs(spec.config, r.config) for r, _ in parts))
        scaled = any(n != steps for _, (_, _, n) in parts)
        basis = "same config" if not keys and not scaled else "scaled by steps"
        return sum(ests) / len(ests), basis, tuple(sorted(keys))
    if same:  # no step count to scale by
        secs = [run_seconds(r) for r in same]
        secs = [x for x in secs if x]
        if secs:
            return sum(secs) / len(secs), "same variant and scene, unscaled", ()
    if steps:
        est = _per_step(kin, steps, scene)
        if est is not None:
            return est, "other scenes", ("the scene",)
        est = _per_step(everyone, steps, scene)
        if est is not None:
            return est, "other variants", ("the variant",)
    return None, "", ()


def estimates(plan: Plan, store: Store | None, force: bool) -> list[PlanRow]:
    """Each selected run: whether it runs now, and its estimated cost (its own record, else
    `_estimate`). A stored row made at another thread count than planned is stale: rerun."""
    records = store.runs() if store is not None else {}
    ok = [r for r in records.values() if r.status == "ok" and run_seconds(r)]
    rows = []
    for spec in plan.selected:
        rec = records.get(spec.run_id)
        stale = stale_reason(rec, spec) if rec is not None else ""
        est, basis, differs = (
            (run_seconds(rec), "recorded", ()) if rec and not stale else (None, "", ())
        )
        if est is None:
            kin = [r for r in ok if r.variant == spec.variant]
            scene = [r for r in ok if r.scene_key == spec.scene_key]
            same = [r for r in kin if r.scene_key == spec.scene_key]
            est, basis, differs = _estimate(spec, same, kin, scene, ok)
        will = force or rec is None or not rec.finished_ok or bool(stale)
        status = rec.status if rec else None
        rows.append(PlanRow(spec, status, will, est, _steps(spec), basis, differs, stale))
    return rows


def fmt_s(s: float | None) -> str:
    if s is None:
        return "?"
    if s < 120:
        return f"{s:.0f} s"
    return f"{s / 60:.1f} min" if s < 7200 else f"{s / 3600:.1f} h"


_MARK = {
    "scaled by steps": "~",
    "other scenes": "≈",
    "other variants": "≈",
    "same variant and scene, unscaled": "?",
}


def est_text(r: PlanRow) -> str:
    if r.est_s is None:
        return f"{r.steps} steps" if r.steps else "?"
    mark = "≈" if r.differs and r.basis == "scaled by steps" else _MARK.get(r.basis, "")
    return f"{mark}{fmt_s(r.est_s)}"


def est_notes(todo: list[PlanRow]) -> list[str]:
    """What the marks of the estimate column mean, for the marks that occur."""
    marks = {est_text(r)[0] for r in todo if r.est_s is not None}
    keys = sorted({k for r in todo if r.basis == "scaled by steps" for k in r.differs})
    notes = []
    if "~" in marks:
        notes.append("~ scaled from finished runs of the same variant and scene at other steps")
    if keys:
        shown = ", ".join(keys[:4]) + (f" and {len(keys) - 4} more" if len(keys) > 4 else "")
        notes.append(
            f"≈ scaled by steps only: {shown} also differ from those runs, and the estimate "
            "cannot say what that does to the cost"
        )
    if any(r.basis == "other scenes" for r in todo):
        notes.append(
            "≈ no finished run of the variant on the scene: its seconds per step on other "
            "scenes, the scene's extraction and evaluation seconds"
        )
    if any(r.basis == "other variants" for r in todo):
        notes.append("≈ no finished run of the variant: other variants' seconds per step")
    if "?" in marks:
        notes.append("? the trainer's config has no train.steps to scale by")
    stale = sum(bool(r.stale) for r in todo)
    if stale:
        notes.append(f"{stale} stored rows were made at another torch thread count: rerun (*)")
    return notes
