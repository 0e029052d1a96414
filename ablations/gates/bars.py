"""Bars from a store: `ablate --propose-bars OUT.yaml [--sigmas K]`, and the metrics that can
carry no bar because every run sits at their worst bound (`saturation_warnings`).

A proposed bar sits K seed standard deviations beyond the mean of the ok seeds, in the metric's
bad direction (docs/ablations.md, "Setting bars"); the file says in comments how each bar was
set, for a human to review and commit. `ablate --check` reads it back (ablations/gates/check.py).
"""

from __future__ import annotations

import datetime as dt
import json
import math
import textwrap
from collections import Counter
from collections.abc import Mapping, Sequence
from decimal import ROUND_CEILING, ROUND_FLOOR, Decimal
from pathlib import Path

from ablations.gates.baseline import zero_tolerance
from ablations.gates.check import run_value, stale_reason
from ablations.matrix.plan import Plan
from ablations.store import RunRecord
from eval.metadata import COST_METRICS, metric_info

__all__ = ["propose_bars", "saturation_warnings", "spread_floor", "REL_FLOOR", "COST_REL_FLOOR"]

# Metrics whose worst value is a bound: there a bar has nothing left to detect.
_WORST_AT_ZERO = ("precision", "recall", "f1", "normal_consistency")
# Means of min(d, clamp_dist): bounded above by the clamp. The unclamped acc, comp and chamfer
# have no bound (docs/metrics.md).
_CLAMPED = ("acc_clamped", "comp_clamped", "chamfer_clamped")
REL_FLOOR = 0.02  # the smallest σ a bar assumes, relative to |mean|
COST_REL_FLOOR = 0.5  # timings move with the machine and its load far more than seeds do


def _clamp(rec: RunRecord) -> float | None:
    c = (rec.metrics.get("protocol_params") or {}).get("clamp_dist")
    return float(c) if isinstance(c, (int, float)) else None


def _saturated(name: str, recs: Sequence[RunRecord]) -> str:
    """Why every one of these ok runs leaves a bar on `name` blind, or ""."""
    values = [run_value(r, name) for r in recs]
    if not recs or None in values:
        return ""
    if name in _WORST_AT_ZERO and all(v == 0 for v in values):
        return f"{name} is 0 in every ok run ({len(recs)}): it sits at its bound"
    clamps = [_clamp(r) for r in recs]
    if name in _CLAMPED and all(
        c is not None and math.isclose(v, c, rel_tol=1e-9) for v, c in zip(values, clamps)
    ):
        return (
            f"{name} equals the protocol's distance clamp {clamps[0]:g} in every ok run "
            f"({len(recs)}): every distance is beyond the clamp"
        )
    return ""


def _ok_runs(plan: Plan, records: Mapping[str, RunRecord], scene_key: str, variant: str | None):
    specs = [r for r in plan.runs if r.scene_key == scene_key and variant in (None, r.variant)]
    out = []
    for spec in specs:
        rec = records.get(spec.run_id)
        if rec is not None and rec.status == "ok" and not stale_reason(rec, spec):
            out.append(rec)
    return out


def saturation_warnings(plan: Plan, records: Mapping[str, RunRecord]) -> list[str]:
    """Per scene and metric of the matrix, when every ok run sits at the metric's worst bound
    (F1, precision, recall or normal consistency 0; a clamped acc, comp or chamfer equal to
    the protocol's distance clamp): no bar and no comparison can see a change there."""
    out = []
    for s in plan.matrix.scenes:
        oks = _ok_runs(plan, records, s.key, None)
        for name in plan.matrix.metrics:
            why = _saturated(name, oks)
            if why:
                out.append(
                    f"{s.key}: {why}, so it cannot show a change (give the matrix a budget at "
                    "which a surface forms)"
                )
    return out


def spread_floor(name: str, mean: float) -> float:
    """The smallest σ a bar assumes: REL_FLOOR of |mean| (COST_REL_FLOOR for cost figures),
    and at least half a unit of the metric's last table digit, so that a zero spread (one
    seed, or identical seeds) never puts a bar on the runs' exact figure."""
    rel = COST_REL_FLOOR if name in COST_METRICS else REL_FLOOR
    return max(rel * abs(mean), zero_tolerance(name), 1e-12)


def _round_out(x: float, up: bool) -> float:
    """To 4 significant digits, away from the mean (up for a max, down for a min)."""
    if x == 0:
        return 0.0
    q = Decimal(1).scaleb(math.floor(math.log10(abs(x))) - 3)
    return float(Decimal(repr(x)).quantize(q, rounding=ROUND_CEILING if up else ROUND_FLOOR))


def _bar(name: str, values: list[float], sigmas: float, recs) -> tuple[str, str]:
    """(the YAML limit, the comment) of one metric, or ("", why not) when it gets no bar."""
    n = len(values)
    mean = sum(values) / n
    std = math.sqrt(sum((v - mean) ** 2 for v in values) / (n - 1)) if n > 1 else None
    sigma = max(std or 0.0, spread_floor(name, mean))
    hib = metric_info(name).higher_is_better
    side = "min" if hib else "max"
    limit = _round_out(mean - sigmas * sigma if hib else mean + sigmas * sigma, up=not hib)
    spread = f"std {std:.4g}" if std is not None else "no std (1 seed)"
    floored = " (floored)" if sigma != (std or 0.0) else ""
    note = f"{name} mean {mean:.5g}, {spread}, σ used {sigma:.3g}{floored} -> {side} {limit!r}"
    clamp = _clamp(recs[0]) if recs else None
    if hib and name in _WORST_AT_ZERO and limit <= 0:
        return "", f"{name} mean {mean:.4g}: no bar, mean − {sigmas:g}σ is at or below 0"
    if not hib and name in _CLAMPED and clamp is not None and limit >= clamp:
        return "", f"{name} mean {mean:.4g}: no bar, mean + {sigmas:g}σ reaches the clamp"
    return f"{name}: {{{side}: {limit!r}}}", note


def _header(plan: Plan, store: str, sigmas: float, recs: list[RunRecord], today: str) -> list[str]:
    m = plan.matrix
    revs = Counter(
        f"{r.env.get('git_rev', 'unknown')[:12]}{' dirty' if r.env.get('git_dirty') else ''}"
        for r in recs
    )
    revs_text = ", ".join(f"{k} ({n})" for k, n in sorted(revs.items())) or "none"
    k = f"{sigmas:g}"
    text = (
        f"Bars proposed by `ablate --matrix {m.name} --propose-bars` on {today} from the store "
        f"{store} (matrix {m.name}, sha256 {m.hash}; {len(recs)} ok runs; git revisions of the "
        f"runs: {revs_text}). Rule: per (variant, scene, metric), over the seeds that ran ok, a "
        f"bar sits {k} seed standard deviations beyond the mean in the metric's bad direction "
        f"(max = mean + {k}σ where lower is better, min = mean − {k}σ where higher is better), "
        "rounded outward to 4 significant digits. σ is the sample std (ddof 1), floored at "
        f"{REL_FLOOR * 100:g} % of |mean| (cost figures: {COST_REL_FLOOR * 100:g} %) and at half "
        "a unit of the metric's last table digit, so that a zero spread or a single seed never "
        "puts a bar on a run's exact figure. A metric at its worst bound (F1 0, a distance at the "
        "clamp) gets no bar. Review before committing: a bar is a promise that the method does "
        "at least this well."
    )
    lines = textwrap.wrap(text, 96, break_on_hyphens=False, break_long_words=False)
    return [f"# {line}" for line in lines]


def propose_bars(
    plan: Plan,
    records: Mapping[str, RunRecord],
    sigmas: float,
    store: str | Path,
    today: str | None = None,
) -> str:
    """A threshold file (YAML text with comments) for the matrix's metrics, one bar per
    (variant, scene) that has ok runs; `ablations.gates.check.load_thresholds` reads it back."""
    today = today or dt.date.today().isoformat()
    m = plan.matrix
    if m.stress:
        return propose_holds(plan, records, store, today)
    body: list[str] = []
    all_recs: list[RunRecord] = []
    for s in m.scenes:
        for v in m.variants:
            recs = _ok_runs(plan, records, s.key, v.id)
            if not recs:
                continue
            all_recs += recs
            seeds = ",".join(str(r.seed) for r in sorted(recs, key=lambda r: r.seed))
            limits, notes = [], []
            for name in m.metrics:
                values = [run_value(r, name) for r in recs]
                why = _saturated(name, recs)
                if why or None in values:
                    notes.append(f"{name}: no bar, {why or 'missing in a run'}")
                    continue
                limit, note = _bar(name, values, sigmas, recs)
                limits += [limit] if limit else []
                notes.append(note)
            body.append(f"  # {v.id} on {s.key}, seeds {seeds}:")
            body += [f"  #   {n}" for n in notes]
            if limits:
                body.append(f"  - variant: {json.dumps(v.id)}")
                body += [f"    scene: {json.dumps(s.key)}"] + [f"    {x}" for x in limits]
    lines = _header(plan, str(store), sigmas, all_recs, today)
    lines += [f"matrix: {json.dumps(m.name)}", "aggregate: mean", "provisional: false", "bars:"]
    return "\n".join(lines + (body or ["  []"])) + "\n"


def propose_holds(
    plan: Plan, records: Mapping[str, RunRecord], store: str | Path, today: str
) -> str:
    """A stress matrix's threshold file: per variant and axis, a `holds` bar at the last level
    that every seed resample of the breaking-point rule holds (below the interval's low end);
    none where even the first stressed level breaks some resample."""
    from ablations.report.stress import analyse, format_level, run_results

    m = plan.matrix
    recs = [rec for r in plan.runs if (rec := records.get(r.run_id)) is not None]
    body = []
    for a in analyse(run_results(plan.runs, records), m):
        b = a.breaking
        safe = min(b.low, b.last_run + 1) - 1  # the last level inside every resample's hold
        seen = f"breaks at {format_level(a.axis, b.index)}" if b.index else "holds"
        body.append(f"  # {a.variant} on {a.scene.key}, {a.axis.name}: {seen} "
                    f"(interval {format_level(a.axis, b.low)}–{format_level(a.axis, b.high)}, "
                    f"{b.seeds} seeds)")  # fmt: skip
        if safe < 1:
            body.append("  #   no bar: some resample breaks at the first stressed level")
            continue
        to = a.axis.levels[safe]
        body.append(f"  - {{variant: {json.dumps(a.variant)}, scene: {json.dumps(a.scene.key)}, "
                    f"axis: {json.dumps(a.axis.name)}, to: {json.dumps(to)}}}")  # fmt: skip
    revs = Counter(r.env.get("git_rev", "unknown")[:12] for r in recs)
    text = (
        f"Holds bars proposed by `ablate --matrix {m.name} --propose-bars` on {today} from the "
        f"store {store} (matrix {m.name}, sha256 {m.hash}; {len(recs)} runs; git revisions: "
        f"{', '.join(f'{k} ({n})' for k, n in sorted(revs.items())) or 'none'}). Rule: per "
        "variant and axis, the bar asks the variant to hold the axis to the last level below "
        "the low end of its breaking point's seed-bootstrap interval (docs/stress.md), the "
        "level every resample holds. Review before committing."
    )
    lines = [f"# {x}" for x in textwrap.wrap(text, 96, break_on_hyphens=False)]
    lines += [f"matrix: {json.dumps(m.name)}", "holds:"]
    return "\n".join(lines + (body or ["  []"])) + "\n"
