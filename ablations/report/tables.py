"""Result tables: rows = variants, columns = metrics (mean ± std over seeds), per scene and
averaged over scenes, best bold (direction from eval/metadata.py), Δ against the reference row,
failure counts. Rendered as Markdown, LaTeX, CSV and HTML from one model (`Block`).

Aggregation (docs/ablations.md): only runs with status ok enter the means. Per scene, a cell is
the mean and the sample standard deviation (ddof = 1, shown when there are ≥ 2 values) over
seeds. The all-scenes cell is the mean of the per-scene means (each scene weighs the same; shown
only when every scene has a value) ± the mean of the per-scene standard deviations. Δ = (mean −
mean_ref) / |mean_ref| · 100 %. "fail" = runs not ok / runs recorded.
"""

from __future__ import annotations

import csv
import html
import io
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from ablations.matrix import Matrix, TableSpec
from eval.metadata import COST_METRICS, MetricInfo, metric_info
from eval.metadata import metric_value as lookup

__all__ = [
    "Result",
    "Stat",
    "Row",
    "Block",
    "mean_std",
    "metric_value",
    "build_blocks",
    "to_markdown",
    "to_latex",
    "to_csv",
    "to_html",
    "column_title",
]

NONE = "—"


@dataclass(frozen=True)
class Result:
    """A planned run and its store row (None when it never ran)."""

    variant: str
    scene_key: str
    seed: int
    status: str | None
    metrics: dict[str, Any]
    cost: dict[str, Any]


@dataclass(frozen=True)
class Stat:
    mean: float | None
    std: float | None  # None with fewer than two values
    n: int
    text: str | None = None  # the cell's text when mean ± std in the column's format won't do


@dataclass(frozen=True)
class Row:
    variant: str
    label: str
    stats: tuple[Stat, ...]  # one per metric of the block
    deltas: tuple[float | None, ...]  # one per Δ metric, in percent
    fails: int
    runs: int
    is_reference: bool


@dataclass(frozen=True)
class Block:
    title: str
    scope: str  # a scene key, or "all"
    metrics: tuple[MetricInfo, ...]
    delta: tuple[MetricInfo, ...]
    rows: tuple[Row, ...]
    best: tuple[frozenset[int], ...]  # per metric: the rows shown in bold


def mean_std(values: Sequence[float]) -> Stat:
    """Mean and sample std: s = sqrt(Σ (x − x̄)² / (n − 1)); e.g. [1, 3] -> (2, 1.414…, 2)."""
    n = len(values)
    if n == 0:
        return Stat(None, None, 0)
    mean = sum(values) / n
    if n == 1:
        return Stat(mean, None, 1)
    return Stat(mean, math.sqrt(sum((v - mean) ** 2 for v in values) / (n - 1)), n)


def metric_value(result: Result, name: str) -> float | None:
    """The finite number recorded for `name` (cost figures from the cost JSON), else None."""
    return lookup(result.cost if name in COST_METRICS else result.metrics, name)


def _scene_stat(results: Sequence[Result], name: str) -> Stat:
    vals = [metric_value(r, name) for r in results if r.status == "ok"]
    return mean_std([v for v in vals if v is not None])


def _average(stats: Sequence[Stat]) -> Stat:
    if not stats or any(s.mean is None for s in stats):
        return Stat(None, None, sum(s.n for s in stats))
    stds = [s.std for s in stats if s.std is not None]
    std = sum(stds) / len(stds) if stds else None
    return Stat(sum(s.mean for s in stats) / len(stats), std, sum(s.n for s in stats))


def _delta(mean: float | None, ref: float | None) -> float | None:
    if mean is None or ref is None or ref == 0:
        return None
    return (mean - ref) / abs(ref) * 100.0


def _best(rows: Sequence[Row], k: int, info: MetricInfo) -> frozenset[int]:
    """Rows whose displayed value is the best (ties all bold), direction-aware."""
    shown = {
        i: float(format(r.stats[k].mean, info.fmt))
        for i, r in enumerate(rows)
        if r.stats[k].mean is not None
    }
    if not shown:
        return frozenset()
    best = max(shown.values()) if info.higher_is_better else min(shown.values())
    return frozenset(i for i, v in shown.items() if v == best)


def _block(title: str, scope: str, per_variant: list, m: Matrix, spec: TableSpec) -> Block:
    """per_variant: [(variant, [Stat per metric], fails, runs)] in matrix order."""
    metrics = tuple(metric_info(x) for x in spec.metrics)
    delta = tuple(metric_info(x) for x in spec.delta)
    ref = next((stats for v, stats, _, _ in per_variant if v.id == m.reference), None)
    rows = []
    for v, stats, fails, runs in per_variant:
        deltas = []
        for d in spec.delta:
            k = spec.metrics.index(d)
            deltas.append(_delta(stats[k].mean, ref[k].mean if ref else None))
        rows.append(
            Row(v.id, v.label, tuple(stats), tuple(deltas), fails, runs, v.id == m.reference)
        )
    best = tuple(_best(rows, k, info) for k, info in enumerate(metrics))
    return Block(title, scope, metrics, delta, tuple(rows), best)


def build_blocks(results: Sequence[Result], m: Matrix, spec: TableSpec) -> list[Block]:
    """One block averaged over scenes (when there are several), then one per scene."""
    variants = [v for v in m.variants if any(r.variant == v.id for r in results)]
    scenes = [s for s in m.scenes if any(r.scene_key == s.key for r in results)]
    per_scene: dict[str, list] = {}
    for s in scenes:
        rows = []
        for v in variants:
            rs = [r for r in results if r.variant == v.id and r.scene_key == s.key]
            recorded = [r for r in rs if r.status is not None]
            fails = sum(r.status != "ok" for r in recorded)
            rows.append((v, [_scene_stat(rs, x) for x in spec.metrics], fails, len(recorded)))
        per_scene[s.key] = rows
    blocks = []
    if len(scenes) > 1:
        avg = []
        for i, v in enumerate(variants):
            stats = [
                _average([per_scene[s.key][i][1][k] for s in scenes])
                for k in range(len(spec.metrics))
            ]
            fails = sum(per_scene[s.key][i][2] for s in scenes)
            avg.append((v, stats, fails, sum(per_scene[s.key][i][3] for s in scenes)))
        blocks.append(_block(f"All scenes (mean over {len(scenes)} scenes)", "all", avg, m, spec))
    for s in scenes:
        blocks.append(_block(s.label, s.key, per_scene[s.key], m, spec))
    return blocks


def column_title(info: MetricInfo) -> str:
    unit = f" ({info.unit})" if info.unit and info.unit != "scene units" else ""
    return f"{info.label}{unit} {info.arrow}"


def _cell(stat: Stat, info: MetricInfo) -> str:
    if stat.mean is None:
        return NONE
    if stat.text is not None:
        return stat.text
    if stat.std is None:
        return format(stat.mean, info.fmt)
    return f"{stat.mean:{info.fmt}} ± {stat.std:{info.fmt}}"


def _delta_text(row: Row, k: int) -> str:
    if row.is_reference:
        return "ref"
    d = row.deltas[k]
    return NONE if d is None else f"{d:+.1f}%"


def _cells(block: Block, row_index: int) -> tuple[list[tuple[str, bool]], list[str], str]:
    row = block.rows[row_index]
    cells = [
        (_cell(st, info), row_index in block.best[k])
        for k, (st, info) in enumerate(zip(row.stats, block.metrics))
    ]
    return cells, [_delta_text(row, k) for k in range(len(block.delta))], f"{row.fails}/{row.runs}"


def _header(block: Block) -> list[str]:
    return (
        ["Variant"]
        + [column_title(i) for i in block.metrics]
        + [f"Δ {i.label}" for i in block.delta]
        + ["fail"]
    )


def to_markdown(blocks: Sequence[Block], title: str, note: str) -> str:
    out = [f"## {title}", "", note, ""]
    for b in blocks:
        out += [f"### {b.title}", "", "| " + " | ".join(_header(b)) + " |"]
        out.append("|:---|" + "---:|" * (len(_header(b)) - 1))
        for i, row in enumerate(b.rows):
            cells, deltas, fail = _cells(b, i)
            shown = [f"**{t}**" if bold else t for t, bold in cells]
            out.append("| " + " | ".join([row.label, *shown, *deltas, fail]) + " |")
        out.append("")
    return "\n".join(out)


_TEX = {
    "&": r"\&", "%": r"\%", "$": r"\$", "#": r"\#", "_": r"\_", "{": r"\{", "}": r"\}",
    "~": r"\textasciitilde{}", "^": r"\textasciicircum{}", "\\": r"\textbackslash{}",
}  # fmt: skip


def _tex(s: str) -> str:
    s = "".join(_TEX.get(c, c) for c in s)
    s = s.replace("±", r"$\pm$").replace("↑", r"$\uparrow$").replace("↓", r"$\downarrow$")
    return s.replace(NONE, "---")


def to_latex(blocks: Sequence[Block], title: str) -> str:
    out = [f"% {title} (generated by ablations; \\usepackage{{booktabs}})"]
    for b in blocks:
        head = [_tex(h).replace("Δ", r"$\Delta$") for h in _header(b)]
        out += [
            r"\begin{table}[t]",
            r"\centering",
            r"\begin{tabular}{l" + "r" * (len(head) - 1) + "}",
        ]
        out += [r"\toprule", " & ".join(head) + r" \\", r"\midrule"]
        for i, row in enumerate(b.rows):
            cells, deltas, fail = _cells(b, i)
            shown = [rf"\textbf{{{_tex(t)}}}" if bold else _tex(t) for t, bold in cells]
            out.append(" & ".join([_tex(row.label), *shown, *map(_tex, deltas), fail]) + r" \\")
        out += [r"\bottomrule", r"\end{tabular}", rf"\caption{{{_tex(title)}: {_tex(b.title)}}}"]
        out += [r"\end{table}", ""]
    return "\n".join(out)


def _num(x: float | None) -> str:
    return "" if x is None else repr(x)


def to_csv(blocks: Sequence[Block]) -> str:
    """Long format, full precision: one line per (scope, variant)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    if not blocks:
        return ""
    b0 = blocks[0]
    head = ["scope", "variant", "label", "runs", "fails"]
    for info in b0.metrics:
        head += [f"{info.name}_mean", f"{info.name}_std", f"{info.name}_n"]
    head += [f"delta_{info.name}_pct" for info in b0.delta]
    w.writerow(head)
    for b in blocks:
        for row in b.rows:
            line = [b.scope, row.variant, row.label, row.runs, row.fails]
            for st in row.stats:
                line += [_num(st.mean), _num(st.std), st.n]
            line += ["" if row.is_reference else _num(d) for d in row.deltas]
            w.writerow(line)
    return buf.getvalue()


def to_html(block: Block) -> str:
    e = html.escape
    out = ["<table>", "<thead><tr>" + "".join(f"<th>{e(h)}</th>" for h in _header(block))]
    out.append("</tr></thead><tbody>")
    for i, row in enumerate(block.rows):
        cells, deltas, fail = _cells(block, i)
        tds = [f"<td>{'<strong>' + e(t) + '</strong>' if bold else e(t)}</td>" for t, bold in cells]
        tds += [f"<td>{e(d)}</td>" for d in deltas] + [f"<td>{e(fail)}</td>"]
        out.append(f"<tr><th>{e(row.label)}</th>{''.join(tds)}</tr>")
    out.append("</tbody></table>")
    return "\n".join(out)
