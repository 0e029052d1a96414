"""A regression check against a baseline store: `ablate --matrix M --baseline DIR`.

For a change to the method, rerun a matrix into a new folder and compare it with the results of
the code before the change. Runs are matched by (variant id, scene key, seed), not by run id:
a change of defaults changes the ids, and those are the changes to check. Per variant, scene
and metric of the matrix, over the seeds where both runs are ok:

    worse = (new − base) / |base| · 100 %   (the sign flipped for metrics where higher is better)

A metric *regressed* when worse > tolerance (in percent), *improved* when worse < −tolerance.
A run that is ok in the baseline and not ok now (failed, diverged, timeout) is a *failed* row.
Cost figures are not compared: timings drift on shared machines (bench/ measures them side by
side).
`ablate` exits 1 when there is a regressed or failed row, so a CI job can run it.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path

from ablations.store import STORE_NAME, RunRecord, Store
from ablations.trainer import RunSpec
from eval.metadata import COST_METRICS, metric_info, metric_value

__all__ = ["Change", "load_baseline", "compare_to_baseline", "format_changes", "BAD_VERDICTS"]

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
    worse_pct: float | None  # > 0: worse than the baseline
    verdict: str  # regressed | failed | improved | same
    reason: str = ""  # a failed row: the new run's status and reason


def load_baseline(path: str | Path) -> dict[Key, RunRecord]:
    """The baseline's runs by (variant, scene key, seed), from a folder holding results.sqlite
    or the file itself; the latest finished one where several match. ValueError (exit 2) when
    it is missing."""
    p = Path(path)
    db = p / STORE_NAME if p.is_dir() else p
    if not db.is_file():
        raise ValueError(f"--baseline {path}: no {STORE_NAME} there (give an ablate output folder)")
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
            worse = None
            if base_mean != 0:
                worse = (new_mean - base_mean) / abs(base_mean) * 100.0
                worse = -worse if metric_info(name).higher_is_better else worse
            verdict = "same"
            if worse is not None and worse > tolerance_pct:
                verdict = "regressed"
            elif worse is not None and worse < -tolerance_pct:
                verdict = "improved"
            seeds = tuple(s for s, _, _ in vals)
            out.append(Change(variant, scene, name, seeds, base_mean, new_mean, worse, verdict))
    return failed + out


def format_changes(changes: list[Change], baseline: str | Path, tolerance_pct: float) -> str:
    """Markdown: the verdict counts, then one table row per change (regressions first)."""
    counts = {v: sum(c.verdict == v for c in changes) for v in (*BAD_VERDICTS, "improved", "same")}
    head = ", ".join(f"{k} {n}" for k, n in counts.items())
    out = [
        "# Against the baseline",
        "",
        f"Baseline: `{baseline}`; tolerance ±{tolerance_pct:g} % of the baseline mean; {head}.",
        "Worse: (new − baseline) / |baseline|, sign flipped where higher is better; the means",
        "are over the seeds where both runs are ok.",
        "",
    ]
    if not changes:
        return "\n".join(out + ["No run has a baseline to compare with.", ""])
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
            cells = [c.verdict, c.variant, c.scene_key, c.metric, seeds,
                     format(c.base, fmt), format(c.new, fmt), worse]  # fmt: skip
        out.append("| " + " | ".join(x.replace("|", "\\|") for x in cells) + " |")
    return "\n".join(out) + "\n"
