"""The first screen of the report: per scene, the variants ranked by the charts' metric, each
with mean ± std over its ok seeds, Δ against the reference and a verdict.

The verdict rule (docs/ablations.md): with m ± s the mean and sample std over seeds of the
variant and r ± q the reference's, the variant is *better* (or *worse*, by the metric's
direction) when |m − r| > s + q, i.e. when the two mean ± std intervals do not overlap, and
*within seed spread* otherwise. With fewer than two ok seeds on either side there is no spread to
compare with ("one seed: no spread"); without a value, "no result". E.g. chamfer 0.0155 ± 0.0002
against 0.0185 ± 0.0003: |−0.0030| > 0.0005, better; 0.0188 ± 0.0004 against the same: 0.0003 ≤
0.0007, within seed spread.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from ablations.matrix.model import Matrix, SceneEntry
from ablations.report.tables import Result, Stat, mean_std, metric_value
from eval.metadata import MetricInfo, metric_info

__all__ = ["Verdict", "SceneSummary", "verdict", "scene_summary", "fmt_stat", "headline"]

REFERENCE = "reference"


@dataclass(frozen=True)
class Verdict:
    variant: str
    label: str
    stat: Stat  # the charts' metric over the ok seeds
    f1: Stat
    train_s: Stat
    delta_pct: float | None  # (mean − ref) / |ref| · 100
    verdict: (
        str  # better | worse | within seed spread | one seed: no spread | no result | reference
    )
    fails: int
    runs: int


@dataclass(frozen=True)
class SceneSummary:
    scene: SceneEntry
    metric: MetricInfo
    rows: tuple[Verdict, ...]  # ranked, best first; variants without a value last
    winner: Verdict | None
    reference: Verdict | None


def verdict(v: Stat, ref: Stat, higher_is_better: bool) -> str:
    """better / worse when the mean ± std intervals do not overlap, else within seed spread."""
    if v.mean is None or ref.mean is None:
        return "no result"
    if v.std is None or ref.std is None:
        return "one seed: no spread"
    diff = v.mean - ref.mean
    if abs(diff) <= v.std + ref.std:
        return "within seed spread"
    return "better" if (diff > 0) == higher_is_better else "worse"


def _stat(runs: Sequence[Result], name: str) -> Stat:
    vals = [metric_value(r, name) for r in runs if r.status == "ok"]
    return mean_std([v for v in vals if v is not None])


def scene_summary(results: Sequence[Result], m: Matrix, scene: SceneEntry) -> SceneSummary:
    info = metric_info(m.charts.metric)
    rs = [r for r in results if r.scene_key == scene.key]
    ref_stat = _stat([r for r in rs if r.variant == m.reference], info.name)
    rows = []
    for v in m.variants:
        vr = [r for r in rs if r.variant == v.id]
        if not vr:
            continue
        st = _stat(vr, info.name)
        delta = None
        if st.mean is not None and ref_stat.mean:
            delta = (st.mean - ref_stat.mean) / abs(ref_stat.mean) * 100.0
        is_ref = v.id == m.reference
        recorded = [r for r in vr if r.status is not None]
        rows.append(
            Verdict(
                v.id, v.label, st, _stat(vr, "f1"), _stat(vr, "train_s"),
                None if is_ref else delta,
                REFERENCE if is_ref else verdict(st, ref_stat, info.higher_is_better),
                sum(r.status != "ok" for r in recorded), len(recorded),
            )
        )  # fmt: skip
    sign = -1.0 if info.higher_is_better else 1.0
    ranked = sorted(
        rows, key=lambda x: (x.stat.mean is None, sign * (x.stat.mean or 0.0), x.variant)
    )
    winner = ranked[0] if ranked and ranked[0].stat.mean is not None else None
    ref = next((x for x in rows if x.variant == m.reference), None)
    return SceneSummary(scene, info, tuple(ranked), winner, ref)


def fmt_stat(st: Stat, fmt: str) -> str:
    """ "0.0155 ± 0.0002" (no ± with one value), "—" without a value."""
    if st.mean is None:
        return "—"
    if st.std is None:
        return format(st.mean, fmt)
    return f"{st.mean:{fmt}} ± {st.std:{fmt}}"


def headline(s: SceneSummary) -> str:
    """One sentence: the winner against the reference, with the verdict."""
    w, r, fmt = s.winner, s.reference, s.metric.fmt
    if w is None:
        return "No finished runs yet."
    name = s.metric.label
    if r is not None and w.variant == r.variant:
        return f"Best {name}: {w.label}, the reference ({fmt_stat(w.stat, fmt)})."
    if r is None or w.delta_pct is None:
        return f"Best {name}: {w.label}, {fmt_stat(w.stat, fmt)}; the reference has no result."
    return (
        f"Best {name}: {w.label}, {fmt_stat(w.stat, fmt)}, against the reference {r.label}, "
        f"{fmt_stat(r.stat, fmt)}: {w.delta_pct:+.1f} %, {w.verdict}."
    )
