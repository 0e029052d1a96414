"""Geometry against training time: each run's chamfer curve, its median over seeds with the
seeds' min–max band, the Pareto front over every (variant, time) point, and the "time to reach
chamfer X" table.

A run's curve is its metrics.json `curve` (entries {step, train_s, chamfer, …} at log-spaced
training times; an entry with "status": "failed" and null metrics, taken before a surface
existed, has no value) followed by its final figure at cost.train_s (unless the last entry
already is at the final step). A run that records no curve is its final point alone, so the
table and the chart also work on stores made before curves were recorded.

Aggregation over seeds is by entry index (the seeds of a variant share the logging schedule):
at each index, x = the median of the seeds' train_s, y = the median value, band = min–max.

Time to reach X (docs/ablations.md): per run, the train_s of the first curve point whose value
is ≤ X (no interpolation between the log-spaced points, so it is an upper bound); per variant
and scene, the median over its seeds with unreached seeds counted as infinitely slow (the lower
middle one for an even count), so the cell reads "a typical seed gets there in t". A cell whose
median is unreached is "— " and the reason: diverged, failed, not run, or not reached in N s
(N = the longest training time of its ok seeds), and how many seeds did reach it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import pandas as pd

from ablations.matrix.model import Matrix
from ablations.report.tables import NONE, Block, Result, Row, Stat, _best, metric_value
from eval.metadata import MetricInfo

__all__ = [
    "CURVE_METRIC",
    "DEFAULT_QUANTILES",
    "CurvePoint",
    "Band",
    "Reach",
    "run_curve",
    "band",
    "time_to_reach",
    "reach_cell",
    "reach_median",
    "targets",
    "time_to_blocks",
    "time_to_csv",
    "has_curves",
]

CURVE_METRIC = "chamfer"  # the metric of the time-to-reach targets (matrix `time_to`)
# Default targets: the reference's chamfer at the end of its curve over its seeds at these
# quantiles (its worst, median and best seed): "how long until a variant is as good as the
# reference gets", in the curve's own definition (`targets`).
DEFAULT_QUANTILES = (1.0, 0.5, 0.0)


class CurvePoint(NamedTuple):
    step: int | None
    train_s: float
    value: float | None  # None: no surface yet (a failed entry) or no finite value


@dataclass(frozen=True)
class Band:
    """One variant's curve on one scene, aggregated over its ok seeds (lists by entry index)."""

    variant: str
    t: list[float]  # median train_s
    median: list[float]
    lo: list[float]  # min over seeds
    hi: list[float]  # max over seeds
    seeds: int


class Reach(NamedTuple):
    seconds: float | None  # None: not reached
    reason: str  # "" when reached, else why not


def _finite(v: object) -> float | None:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        return None
    return float(v)


def run_curve(r: Result, metric: str = CURVE_METRIC) -> list[CurvePoint]:
    """The run's (step, train_s, value) points in training order; [] for a run that is not ok."""
    if r.status != "ok":
        return []
    pts = []
    curve = r.metrics.get("curve")
    for e in curve if isinstance(curve, list) else []:
        t = _finite(e.get("train_s")) if isinstance(e, dict) else None
        if t is None:
            continue
        value = None if e.get("status") == "failed" else _finite(e.get(metric))
        step = e.get("step") if isinstance(e.get("step"), int) else None
        pts.append(CurvePoint(step, t, value))
    final_t, final_v = metric_value(r, "train_s"), metric_value(r, metric)
    steps = r.cost.get("steps") if isinstance(r.cost.get("steps"), int) else None
    last = pts[-1] if pts else None
    at_end = last is not None and (
        (steps is not None and last.step == steps)
        or (final_t is not None and last.train_s >= final_t)
    )
    if final_t is not None and final_v is not None and not at_end:
        pts.append(CurvePoint(steps, final_t, final_v))
    return pts


def has_curves(results: Sequence[Result]) -> bool:
    """Whether any run records a metrics.json curve (else the chart shows final points only)."""
    return any(isinstance(r.metrics.get("curve"), list) and r.metrics["curve"] for r in results)


def band(results: Sequence[Result], variant: str, metric: str = CURVE_METRIC) -> Band | None:
    """Median and min–max over the ok seeds of `variant`, entry by entry; None without points."""
    curves = [run_curve(r, metric) for r in results if r.variant == variant]
    curves = [c for c in curves if c]
    if not curves:
        return None
    t, med, lo, hi = [], [], [], []
    for i in range(max(len(c) for c in curves)):
        at = [c[i] for c in curves if i < len(c) and c[i].value is not None]
        if not at:
            continue
        vals = [p.value for p in at]
        t.append(float(np.median([p.train_s for p in at])))
        med.append(float(np.median(vals)))
        lo.append(min(vals))
        hi.append(max(vals))
    return Band(variant, t, med, lo, hi, len(curves)) if t else None


def time_to_reach(r: Result, target: float, metric: str = CURVE_METRIC) -> Reach:
    """Seconds of training until the run's curve first gets to ≤ `target` (lower is better)."""
    if r.status is None:
        return Reach(None, "not run")
    if r.status != "ok":
        return Reach(None, r.status)  # diverged, failed, timeout
    pts = run_curve(r, metric)
    for p in pts:
        if p.value is not None and p.value <= target:
            return Reach(p.train_s, "")
    longest = max((p.train_s for p in pts), default=0.0)
    return Reach(None, f"not reached in {longest:.0f} s")


def reach_cell(runs: Sequence[Result], target: float, metric: str = CURVE_METRIC) -> str:
    """The table's text for one variant on one scene (see the module docstring)."""
    reaches = [time_to_reach(r, target, metric) for r in runs]
    if not reaches:
        return f"{NONE} (not run)"
    times = sorted(x.seconds if x.seconds is not None else math.inf for x in reaches)
    median = times[(len(times) - 1) // 2]
    reached = [t for t in times if math.isfinite(t)]
    return _cell_text(median, reached, len(times), reaches)


def _cell_text(median: float, reached: list[float], n: int, reaches: Sequence[Reach]) -> str:
    if math.isfinite(median):
        text = f"{median:.0f} s"
        if len(reached) > 1 and reached[0] != reached[-1]:
            text += f" [{reached[0]:.0f}–{reached[-1]:.0f}]"
        if len(reached) < n:
            text += f" ({len(reached)}/{n} seeds)"
        return text
    some = f"; {len(reached)}/{n} seeds did" if reached else ""
    return f"{NONE} {_why_not(reaches)}{some}"


def reach_median(runs: Sequence[Result], target: float, metric: str = CURVE_METRIC) -> float | None:
    """The median seconds of `reach_cell` (None when the median seed does not reach it)."""
    times = sorted(
        x.seconds if x.seconds is not None else math.inf
        for x in (time_to_reach(r, target, metric) for r in runs)
    )
    if not times or not math.isfinite(times[(len(times) - 1) // 2]):
        return None
    return times[(len(times) - 1) // 2]


def _why_not(reaches: Sequence[Reach]) -> str:
    """The reason the majority of the unreached runs give; "not reached" names the longest."""
    misses = [x.reason for x in reaches if x.seconds is None]
    status = [m for m in misses if not m.startswith("not reached")]
    if len(status) * 2 > len(misses):
        return max(set(status), key=lambda m: (status.count(m), m))
    longest = [float(m.split()[3]) for m in misses if m.startswith("not reached")]
    return f"not reached in {max(longest):.0f} s"


def curve_end(r: Result, metric: str = CURVE_METRIC) -> float | None:
    """The last value of the run's curve: a curve point's figure where the curve reaches the
    final step, else the final figure (`run_curve`); None without one."""
    values = [p.value for p in run_curve(r, metric) if p.value is not None]
    return values[-1] if values else None


def targets(m: Matrix, scene_name: str, scene_key: str, results: Sequence[Result]) -> list[float]:
    """The chamfer targets of one scene: the matrix's `time_to` list for the scene's name, else
    the reference's chamfer at the end of its curve over its ok seeds at DEFAULT_QUANTILES
    (duplicates dropped). Not the final figure: a curve point extracts a coarser mesh and scores
    a GT subsample (recon/curve.py), so its chamfer sits above the final one (paper matrix: by
    0.6–13 % at the last step), and a curve would not reach a target of the other definition,
    not even the reference's own."""
    if scene_name in m.time_to:
        return list(m.time_to[scene_name])
    ends = [
        curve_end(r)
        for r in results
        if r.variant == m.reference and r.scene_key == scene_key and r.status == "ok"
    ]
    ends = [v for v in ends if v is not None]
    if not ends:
        return []
    qs = [float(np.quantile(ends, q)) for q in DEFAULT_QUANTILES]
    return list(dict.fromkeys(qs))


def target_labels(xs: Sequence[float]) -> list[str]:
    """The targets as column labels: 4 significant digits, more where two targets would read
    alike (two seeds' curves can end 1e-6 apart)."""
    for digits in range(4, 18):
        labels = [f"{x:.{digits}g}" for x in xs]
        if len(set(labels)) == len(labels):
            return labels
    return [repr(x) for x in xs]


def time_to_blocks(results: Sequence[Result], m: Matrix) -> list[Block]:
    """One block per scene with targets: rows = variants, columns = targets ("≤ X"), cells =
    `reach_cell`; the fastest median per column in bold."""
    blocks = []
    for s in m.scenes:
        rs = [r for r in results if r.scene_key == s.key]
        xs = targets(m, s.name, s.key, rs)
        if not xs:
            continue
        infos = tuple(
            MetricInfo(f"chamfer<={x!r}", False, f"Chamfer ≤ {label}", "s", ".0f")
            for x, label in zip(xs, target_labels(xs))
        )
        rows = []
        for v in m.variants:
            vr = [r for r in rs if r.variant == v.id]
            if not vr:
                continue
            stats = tuple(Stat(reach_median(vr, x), None, len(vr), reach_cell(vr, x)) for x in xs)
            recorded = [r for r in vr if r.status is not None]
            fails = sum(r.status != "ok" for r in recorded)
            rows.append(Row(v.id, v.label, stats, (), fails, len(recorded), v.id == m.reference))
        best = tuple(_best(rows, k, info) for k, info in enumerate(infos))
        source = (
            "the matrix's time_to"
            if s.name in m.time_to
            else f"{m.reference}'s curve's last chamfer"
        )
        title = f"{s.label}: seconds of training to reach a chamfer (targets: {source})"
        blocks.append(Block(title, s.key, infos, (), tuple(rows), best))
    return blocks


def time_to_csv(blocks: Sequence[Block]) -> str:
    """Long format: one line per (scene, variant, target) with the median seconds and the text."""
    rows = [
        {"scope": b.scope, "variant": row.variant, "target": info.name.split("<=")[1],
         "median_s": st.mean, "seeds": st.n, "text": st.text}
        for b in blocks
        for row in b.rows
        for info, st in zip(b.metrics, row.stats)
    ]  # fmt: skip
    cols = ["scope", "variant", "target", "median_s", "seeds", "text"]
    return pd.DataFrame(rows, columns=cols).to_csv(index=False, lineterminator="\n")
