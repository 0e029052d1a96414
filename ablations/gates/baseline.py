"""A regression check against a baseline store: `ablate --matrix M --baseline DIR`.

For a change to the method, rerun a matrix into a new folder and compare it with the results of
the code before the change. Runs are matched by (variant id, scene key, seed), not by run id:
a change of defaults changes the ids, and those are the changes to check. Per variant, scene
and metric of the matrix, over the seeds where both runs are ok:

    worse = (new − base) / |base| · 100 %   (the sign flipped for metrics where higher is better)

A metric *regressed* when worse > tolerance (in percent), *improved* when worse < −tolerance.
A baseline mean of 0 has no relative change (0 could never regress): there the change is
absolute, worse = new − base (sign flipped where higher is better), and the tolerance is half a
unit of the last digit the tables show for the metric (F1 0.0005, chamfer 0.00005).
A run that is ok in the baseline and not ok now (failed, diverged, timeout) is a *failed* row.
Cost figures are not compared: timings drift on shared machines (bench/ measures them side by
side).
`ablate` exits 1 when there is a regressed or failed row, or when no selected run matched an ok
baseline run (nothing was compared), so a CI job can run it.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path

from ablations.errors import UsageError
from ablations.run.trainer import RunSpec
from ablations.store import STORE_NAME, RunRecord, Store
from eval.metadata import COST_METRICS, metric_info, metric_value

__all__ = [
    "Change",
    "load_baseline",
    "compare_to_baseline",
    "unmatched_runs",
    "format_changes",
    "zero_tolerance",
    "BAD_VERDICTS",
]

BAD_VERDICTS = ("regressed", "failed")
Key = tuple[str, str, int]  # variant id, scene key, seed


@dataclass(frozen=True)
class Change:
    variant: str
    scene_key: str
    metric: str  # a metric name, or "status" for a failed row
    seeds: tuple[int, ...]  # the seeds compared
    base: float | None  # mean over those seeds
    new: float | None
    worse_pct: float | None  # > 0: worse than the baseline (None at a baseline of 0)
    verdict: str  # regressed | failed | improved | same
    reason: str = ""  # a failed row: the new run's status and reason
    worse_abs: float | None = None  # at a baseline of 0: new − base, > 0 worse


def load_baseline(path: str | Path) -> dict[Key, RunRecord]:
    """The baseline's runs by (variant, scene key, seed), from a folder holding results.sqlite
    or the file itself; the latest finished one where several match. ValueError (exit 2) when
    it is missing."""
    p = Path(path)
    db = p / STORE_NAME if p.is_dir() else p
    if not db.is_file():
        raise UsageError(f"--baseline {path}: no {STORE_NAME} there (give an ablate output folder)")
    with Store(db, readonly=True) as store:
        rows = sorted(store.runs().values(), key=lambda r: r.finished or 0.0)
    return {(r.variant, r.scene_key, r.seed): r for r in rows}


def _value(rec: RunRecord, name: str) -> float | None:
    return metric_value(rec.cost if name in COST_METRICS else rec.metrics, name)


def compare_to_baseline(
    specs: Iterable[RunSpec],
    records: Mapping[str, RunRecord],
    baseline: Mapping[Key, RunRecord],
    metrics: Iterable[str],
    tolerance_pct: float,
) -> list[Change]:
    """One row per (variant, scene, metric) with seeds to compare, and one per failed run; in
    the order of the specs. Runs not recorded now, or without a baseline, add nothing."""
    groups: dict[tuple[str, str], list[tuple[RunRecord, RunRecord]]] = {}
    failed = []
    for spec in specs:
        new = records.get(spec.run_id)
        base = baseline.get((spec.variant, spec.scene_key, spec.seed))
        if new is None or base is None or base.status != "ok":
            continue
        if new.status != "ok":
            reason = f"seed {spec.seed}: {new.status}" + (f" ({new.reason})" if new.reason else "")
            failed.append(Change(spec.variant, spec.scene_key, "status", (spec.seed,),
                                 None, None, None, "failed", reason))  # fmt: skip
            continue
        groups.setdefault((spec.variant, spec.scene_key), []).append((new, base))
    out = []
    names = [m for m in metrics if m not in COST_METRICS]  # timings drift: bench/ measures them
    for (variant, scene), pairs in groups.items():
        for name in names:
            vals = [(n.seed, _value(n, name), _value(b, name)) for n, b in pairs]
            vals = [(s, a, b) for s, a, b in vals if a is not None and b is not None]
            if not vals:
                continue
            new_mean = sum(a for _, a, _ in vals) / len(vals)
            base_mean = sum(b for _, _, b in vals) / len(vals)
            sign = -1.0 if metric_info(name).higher_is_better else 1.0
            seeds = tuple(s for s, _, _ in vals)
            if base_mean != 0:
                worse = sign * (new_mean - base_mean) / abs(base_mean) * 100.0
                verdict = _verdict(worse, tolerance_pct)
                out.append(Change(variant, scene, name, seeds, base_mean, new_mean, worse, verdict))
            else:  # no relative change from 0: compare absolutely
                worse_abs = sign * (new_mean - base_mean)
                verdict = _verdict(worse_abs, zero_tolerance(name))
                out.append(Change(variant, scene, name, seeds, base_mean, new_mean, None,
                                  verdict, worse_abs=worse_abs))  # fmt: skip
    return failed + out


def _verdict(worse: float, tolerance: float) -> str:
    if worse > tolerance:
        return "regressed"
    return "improved" if worse < -tolerance else "same"


def zero_tolerance(name: str) -> float:
    """The absolute tolerance at a baseline of 0: half a unit of the last digit the tables show
    for the metric (".3f": 0.0005); 0 for a format without a fixed number of decimals."""
    m = re.fullmatch(r"[+]?\.(\d+)f", metric_info(name).fmt)
    return 0.5 * 10.0 ** -int(m.group(1)) if m else 0.0


def unmatched_runs(specs: Iterable[RunSpec], baseline: Mapping[Key, RunRecord]) -> int:
    """Selected runs without an ok baseline run of the same variant, scene and seed."""
    keys = ((s.variant, s.scene_key, s.seed) for s in specs)
    return sum(k not in baseline or baseline[k].status != "ok" for k in keys)


def format_changes(
    changes: list[Change], baseline: str | Path, tolerance_pct: float, unmatched: int = 0
) -> str:
    """Markdown: the verdict counts, then one table row per change (regressions first)."""
    counts = {v: sum(c.verdict == v for c in changes) for v in (*BAD_VERDICTS, "improved", "same")}
    head = ", ".join(f"{k} {n}" for k, n in counts.items())
    out = [
        "# Against the baseline",
        "",
        f"Baseline: `{baseline}`; tolerance ±{tolerance_pct:g} % of the baseline mean; {head}; "
        f"{unmatched} selected runs without an ok baseline run.",
        "Worse: (new − baseline) / |baseline|, sign flipped where higher is better; the means",
        "are over the seeds where both runs are ok. At a baseline of 0 the change is absolute",
        "(`abs`), with half a unit of the metric's last table digit as the tolerance.",
        "",
    ]
    if not changes:
        why = (
            "Nothing was compared: no selected run matches an ok run of the baseline by "
            "(variant, scene key, seed). `ablate` exits 1."
        )
        return "\n".join(out + [why, ""])
    out += ["| verdict | variant | scene | metric | seeds | baseline | new | worse |"]
    out += ["|:---|:---|:---|:---|---:|---:|---:|---:|"]
    order = {v: i for i, v in enumerate((*BAD_VERDICTS, "improved", "same"))}
    for c in sorted(changes, key=lambda c: order[c.verdict]):
        seeds = ",".join(map(str, c.seeds))
        if c.verdict == "failed":
            cells = [c.verdict, c.variant, c.scene_key, "status", seeds, "ok", c.reason, "—"]
        else:
            fmt = metric_info(c.metric).fmt
            worse = "—" if c.worse_pct is None else f"{c.worse_pct:+.1f}%"
            if c.worse_abs is not None:
                worse = f"abs {c.worse_abs:+{fmt.lstrip('+')}}"
            cells = [c.verdict, c.variant, c.scene_key, c.metric, seeds,
                     format(c.base, fmt), format(c.new, fmt), worse]  # fmt: skip
        out.append("| " + " | ".join(x.replace("|", "\\|") for x in cells) + " |")
    return "\n".join(out) + "\n"
