"""The capacity table (a matrix table of `kind: capacity`): how small a model still does.

Per scene, each variant's mean over its ok seeds of the table's first metric (the accuracy
metric, e.g. chamfer) and of its cost figures (params first among them, then e.g. train_s and
peak_mem_mb). Its distance from the best variant of the scene is worse = (m − best) / |best| ·
100 %, the sign flipped where higher is better. A variant *counts* when worse ≤ `within_pct`;
the *smallest* is the counting variant with the fewest mean parameters (ties: the better
metric, then matrix order).

The first block has one row per scene: its smallest counting variant, with the best variant
named beside it. Then one block per scene: every variant with both figures, fewest parameters
first, the counting ones marked. Blocks reuse the Block model and writers of tables.py.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import pandas as pd

from ablations.matrix.model import Matrix, TableSpec
from ablations.report.tables import Block, Result, Row, Stat, _best, mean_std, metric_value
from eval.metadata import MetricInfo, metric_info

__all__ = ["Entry", "capacity_entries", "capacity_blocks", "capacity_csv", "capacity_note"]


@dataclass(frozen=True)
class Entry:
    """One variant on one scene: its figures over the ok seeds and where it stands."""

    variant: str
    label: str
    stats: tuple[Stat, ...]  # per column of the table (the metric, then the cost figures)
    worse_pct: float  # from the scene's best, positive = worse
    counts: bool  # within within_pct of the best
    fails: int
    runs: int


def _worse(mean: float, best: float, higher_is_better: bool) -> float:
    """(mean − best) / |best| · 100, positive when worse; e.g. chamfer 0.021 vs 0.020: +5.0."""
    if best == 0:
        return 0.0 if mean == best else float("inf")
    d = (mean - best) / abs(best) * 100.0
    return -d if higher_is_better else d


def capacity_entries(
    results: Sequence[Result], m: Matrix, spec: TableSpec, scene_key: str
) -> list[Entry]:
    """The variants of one scene with a value of both the metric and params, fewest parameters
    first (ties: the better metric, then matrix order)."""
    info = metric_info(spec.metrics[0])
    k_params = spec.metrics.index("params")
    rows = []
    for order, v in enumerate(m.variants):
        rs = [r for r in results if r.variant == v.id and r.scene_key == scene_key]
        recorded = [r for r in rs if r.status is not None]
        ok = [r for r in recorded if r.status == "ok"]
        stats = tuple(
            mean_std([x for x in (metric_value(r, name) for r in ok) if x is not None])
            for name in spec.metrics
        )
        if stats[0].mean is None or stats[k_params].mean is None:
            continue
        fails = sum(r.status != "ok" for r in recorded)
        rows.append((order, v, stats, fails, len(recorded)))
    if not rows:
        return []
    pick = max if info.higher_is_better else min
    best = pick(st[0].mean for _, _, st, _, _ in rows)
    sign = -1.0 if info.higher_is_better else 1.0
    rows.sort(key=lambda r: (r[2][k_params].mean, sign * r[2][0].mean, r[0]))
    out = []
    for _, v, stats, fails, runs in rows:
        worse = _worse(stats[0].mean, best, info.higher_is_better)
        out.append(Entry(v.id, v.label, stats, worse, worse <= spec.within_pct, fails, runs))
    return out


def _columns(spec: TableSpec) -> tuple[MetricInfo, ...]:
    infos = [metric_info(x) for x in spec.metrics]
    vs_best = MetricInfo("worse_pct", False, "vs best", "%", "+.1f")
    return (infos[0], vs_best, *infos[1:])


def _row(e: Entry, label: str) -> Row:
    stats = (e.stats[0], Stat(e.worse_pct, None, e.stats[0].n), *e.stats[1:])
    return Row(e.variant, label, stats, (), e.fails, e.runs, False)


def capacity_blocks(results: Sequence[Result], m: Matrix, spec: TableSpec) -> list[Block]:
    """The summary block (one row per scene) and one block per scene (see the module doc)."""
    cols = _columns(spec)
    within = f"within {spec.within_pct:g} %"
    summary, per_scene = [], []
    for s in m.scenes:
        entries = capacity_entries(results, m, spec, s.key)
        if not entries:
            continue
        smallest = next(e for e in entries if e.counts)
        best = min(entries, key=lambda e: (e.worse_pct, e.stats[spec.metrics.index("params")].mean))
        summary.append(_row(smallest, f"{s.label}: {smallest.label} (best: {best.label})"))
        rows = []
        for e in entries:
            mark = (
                f" (smallest {within})" if e is smallest else (f" ({within})" if e.counts else "")
            )
            rows.append(_row(e, e.label + mark))
        bold = tuple(_best(rows, k, info) for k, info in enumerate(cols))
        title = f"{s.label}: every variant, fewest parameters first"
        per_scene.append(Block(title, s.key, cols, (), tuple(rows), bold))
    if not summary:
        return []
    metric = metric_info(spec.metrics[0]).label.lower()
    head = Block(
        f"Per scene: the smallest model {within} of the best {metric}", "all", cols, (),
        tuple(summary), tuple(frozenset() for _ in cols),
    )  # fmt: skip
    return [head, *per_scene]


def capacity_note(spec: TableSpec) -> str:
    label = metric_info(spec.metrics[0]).label
    return (
        f"Means over the seeds that ran ok. vs best: how much worse than the scene's best "
        f"variant its {label} is ((m − best) / |best|, sign flipped where higher is better); a "
        f"variant counts within {spec.within_pct:g} %, and the smallest is the counting one "
        "with the fewest parameters. First block: each scene's smallest (its best named "
        "beside it); then every variant per scene, fewest parameters first, best in bold. "
        "fail: runs not ok / runs recorded."
    )


def capacity_csv(results: Sequence[Result], m: Matrix, spec: TableSpec) -> str:
    """Long format, full precision: one line per (scene, variant) with both figures."""
    rows = []
    for s in m.scenes:
        entries = capacity_entries(results, m, spec, s.key)
        smallest = next((e for e in entries if e.counts), None)
        for e in entries:
            line = {"scope": s.key, "variant": e.variant, "label": e.label}
            line |= {"worse_pct": e.worse_pct, "counts": e.counts, "smallest": e is smallest}
            for name, st in zip(spec.metrics, e.stats):
                line |= {f"{name}_mean": st.mean, f"{name}_std": st.std, f"{name}_n": st.n}
            line |= {"runs": e.runs, "fails": e.fails}
            rows.append(line)
    return pd.DataFrame(rows).to_csv(index=False, lineterminator="\n")
