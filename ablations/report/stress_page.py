"""The report of a stress matrix: where each variant breaks, how often it fails, the metrics
along each axis and the surface at the breaking level (docs/stress.md).

It replaces the per-scene report for a matrix with `stress` axes: index.md (the "where it
breaks" table in its first screen), index.html (the same Markdown, rendered), tables/stress-*.
{md,csv}, charts/stress-*.{png,svg} and pictures/stress/*.png.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from ablations.matrix.model import Matrix, SceneEntry
from ablations.matrix.plan import Plan
from ablations.report.stress import (
    BOOTSTRAP,
    BREAK_FACTOR,
    F1_FACTOR,
    FAIL_FACTOR,
    AxisResult,
    analyse,
    failure,
    format_level,
    level_stats,
    run_results,
)
from ablations.report.tables import metric_value
from ablations.store import Store

__all__ = ["build_stress_report", "RULES", "breaks_markdown"]

Say = Callable[[str], None]
CHART_METRICS = ("chamfer", "f1", "psnr")

RULES = (
    f"**Breaking point**: the first level of an axis where a variant's mean chamfer over its "
    f"seeds exceeds {BREAK_FACTOR:g}× its clean mean, or where one of its runs failed, diverged, "
    f"timed out or left no surface. [a–b]: the 2.5–97.5 % percentiles of the same rule over "
    f"{BOOTSTRAP} resamples of the seeds (drawn with replacement, a seed's runs kept together); "
    f"'holds' reads beyond the last level. **Failure**: a run that did not finish ok, left no "
    f"surface, or whose chamfer exceeds {FAIL_FACTOR:g}× its variant's clean mean. Each level "
    f"is one axis alone from the clean scene; the held-out views and the GT are the clean ones."
)


def _md_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> list[str]:
    def esc(c: str) -> str:
        return str(c).replace("|", "\\|")

    out = ["| " + " | ".join(map(esc, header)) + " |", "|" + "---|" * len(header)]
    return out + ["| " + " | ".join(map(esc, r)) + " |" for r in rows]


def breaks_markdown(found: list[AxisResult], m: Matrix, f1: bool = False) -> list[str]:
    """Per clean scene: variants × axes, each cell the breaking level [interval] (of the F1
    walk with `f1`; empty when no run has an F1)."""
    if f1 and not any(a.breaking_f1 for a in found):
        return []
    out = []
    for clean in m.clean_scenes():
        rows = []
        for v in m.variants:
            cells = [
                next(a for a in found if a.scene == clean and a.variant == v.id and a.axis == ax)
                for ax in m.stress
            ]
            rows.append([v.label] + [c.cell(c.breaking_f1 if f1 else None) for c in cells])
        header = ["variant"] + [
            f"{ax.name} ({format_level(ax, 0)} → {format_level(ax, len(ax.levels) - 1)})"
            for ax in m.stress
        ]
        out += [f"**{clean.label}**", ""] + _md_table(header, rows) + [""]
    return out


def _failure_markdown(found: list[AxisResult], m: Matrix) -> list[str]:
    out = []
    for clean in m.clean_scenes():
        for ax in m.stress:
            rows = [
                [a.variant] + [f"{f}/{n}" if n else "–" for f, n in a.failures]
                for a in found
                if a.scene == clean and a.axis == ax
            ]
            header = ["variant"] + [format_level(ax, i) for i in range(len(ax.levels))]
            out += [f"**{clean.label}, {ax.name}**", ""] + _md_table(header, rows) + [""]
    return out


def _level_cell(a: AxisResult, i: int, metric: str) -> str:
    st = level_stats(a.levels[i], metric)
    if st is None:
        return "–"
    mean, lo, hi, n = st
    return f"{mean:.4g} [{lo:.4g}–{hi:.4g}]" + (f" (n={n})" if n != a.breaking.seeds else "")


def _csv(found: list[AxisResult]) -> str:
    rows = []
    for a in found:
        clean = a.levels[0].values()
        clean_mean = float(np.mean(list(clean.values()))) if clean else None
        for i, lv in enumerate(a.levels):
            for seed, r in sorted(lv.runs.items()):
                rows.append({
                    "scene": a.scene.key, "stress_axis": a.axis.name,
                    "level": format_level(a.axis, i), "level_index": i, "variant": a.variant,
                    "seed": seed, "status": r.status,
                    **{k: metric_value(r, k) for k in CHART_METRICS},
                    "failure": failure(r, clean_mean) or "",
                })  # fmt: skip
    return pd.DataFrame(rows).to_csv(index=False)


def _chart(found: list[AxisResult], m: Matrix, clean: SceneEntry, ax_i: int, out_dir: Path) -> str:
    """charts/stress-<scene>-<axis>: each metric against the level, mean and seed band."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ablations.report.charts import _save, _style

    axis = m.stress[ax_i]
    metrics = [k for k in CHART_METRICS if k in m.metrics]
    style = _style(m)
    fig, axes = plt.subplots(1, len(metrics), figsize=(4.2 * len(metrics), 3.4), squeeze=False)
    xs = np.arange(len(axis.levels))
    for a in (r for r in found if r.scene == clean and r.axis == axis):
        st = style[a.variant]
        for k, ax in zip(metrics, axes[0]):
            stats = [level_stats(lv, k) for lv in a.levels]
            have = [i for i, s in enumerate(stats) if s is not None]
            if not have:
                continue
            mean = [stats[i][0] for i in have]
            ax.plot(xs[have], mean, marker=st["marker"], color=st["color"], label=a.variant)
            ax.fill_between(
                xs[have], [stats[i][1] for i in have], [stats[i][2] for i in have],
                color=st["color"], alpha=0.15, linewidth=0,
            )  # fmt: skip
            if k == "chamfer" and a.breaking.index not in (None, 0):
                b = a.breaking.index
                ax.axvline(b, color=st["color"], linestyle=":", linewidth=1)
    for k, ax in zip(metrics, axes[0]):
        ax.set_xticks(xs, [format_level(axis, i) for i in xs])
        ax.set_xlabel(axis.name)
        ax.set_title(k + (" (log)" if k == "chamfer" else ""), fontsize=9)
        if k == "chamfer":
            ax.set_yscale("log")
        ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=7)
    fig.suptitle(f"{clean.label}: {axis.name}", fontsize=10)
    fig.tight_layout()
    stem = f"charts/stress-{clean.key}-{axis.name.replace('.', '_')}"
    _save(fig, out_dir, stem)
    return stem


def build_stress_report(
    plan: Plan, store: Store, out_dir: Path, say: Say | None = None, pictures: bool = True
) -> Path:
    """Write the stress report into `out_dir`; return index.html's path."""
    import markdown

    from ablations.report.build import (
        INDEX_HTML,
        INDEX_MD,
        _first_screen,
        _provenance,
        _run_rows,
        write_atomic,
    )
    from ablations.report.stress_pictures import breaking_pictures

    say = say or (lambda _msg: None)
    m = plan.matrix
    records = store.planned(plan.runs)
    results = run_results(plan.runs, records)
    found = analyse(results, m)
    say(f"stress: {len(found)} variant × axis × scene results from {len(records)} runs")
    md = [f"# Stress report: {m.name}", ""] + ([m.description, ""] if m.description else [])
    md += [f"- {line}" for line in _first_screen(plan, records)] + [""]
    md += ["## Where it breaks", ""] + breaks_markdown(found, m) + [RULES, ""]
    by_f1 = breaks_markdown(found, m, f1=True)
    if by_f1:
        md += ["## Where F1 halves", ""] + by_f1 + [F1_RULE, ""]
    md += ["## Failure rate (failed runs / runs)", ""] + _failure_markdown(found, m)
    write_atomic(out_dir / "tables" / "stress.csv", _csv(found))
    pics = breaking_pictures(plan, records, out_dir, found, say) if pictures else {}
    for clean in m.clean_scenes():
        for i, axis in enumerate(m.stress):
            say(f"chart: {clean.label}, {axis.name}")
            stem = _chart(found, m, clean, i, out_dir)
            md += [f"## {clean.label}: {axis.name}", "", f"![{axis.name}]({stem}.png)", ""]
            rows = [
                [a.variant] + [_level_cell(a, j, "chamfer") for j in range(len(axis.levels))]
                for a in found
                if a.scene == clean and a.axis == axis
            ]
            header = ["chamfer: mean [min–max]"] + [
                format_level(axis, j) for j in range(len(axis.levels))
            ]
            md += _md_table(header, rows) + [""]
            for png, caption in pics.get((clean.key, axis.name), []):
                md += ([f"![{caption}]({png})", ""] if png else []) + [caption, ""]
    md += ["## Provenance", ""] + [f"- {k}: {v}" for k, v in _provenance(plan, records, store)]
    md += ["", "## Runs", "", "Per-run figures: [tables/stress.csv](tables/stress.csv).", ""]
    run_rows = [[r[c] for c in ("variant", "scene", "seed", "status", "wall", "reason")]
                for r in _run_rows(plan, records)]  # fmt: skip
    md += _md_table(["variant", "scene", "seed", "status", "wall", "reason"], run_rows)
    text = "\n".join(md) + "\n"
    write_atomic(out_dir / INDEX_MD, text)
    body = markdown.markdown(text, extensions=["tables"])
    write_atomic(out_dir / INDEX_HTML, _HTML.format(title=f"Stress report: {m.name}", body=body))
    return out_dir / INDEX_HTML


F1_RULE = (
    f"The same walk on F1 at the primary τ: the first level whose mean F1 falls below 1/"
    f"{F1_FACTOR:g} of the clean mean, or where a run failed; the interval as above. F1 counts "
    "the points within τ, so it falls long before chamfer, which averages every distance, doubles."
)

_HTML = """<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>{title}</title>
<style>
body {{ font-family: system-ui, sans-serif; margin: 1em auto; max-width: 1360px; color: #222;
       padding: 0 12px; line-height: 1.35; }}
table {{ border-collapse: collapse; margin: 0.5em 0 1em; font-size: 0.9em; }}
th, td {{ border: 1px solid #ccc; padding: 2px 6px; text-align: left; }}
th {{ background: #f2f2f2; }} img {{ max-width: 100%; }}
h2 {{ border-bottom: 2px solid #ccc; margin-top: 2em; }}
</style></head><body>
{body}
</body></html>
"""
