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

import html
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import pandas as pd

from ablations.matrix.model import Matrix, TableSpec
from eval.metadata import COST_METRICS, MetricInfo, metric_info
from eval.metadata import metric_value as lookup

__all__ = [
    "Result",
    "Stat",
    "Row",
    "Block",
    "mean_std",
    "metric_value",
    "results_frame",
    "build_blocks",
    "block_frame",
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
    return column_stat(pd.Series(values, dtype=float))


def column_stat(values: pd.Series) -> Stat:
    """The Stat of a column's values, NaN left out (pandas: mean, and std with ddof = 1)."""
    v = values.dropna()
    n = len(v)
    if n == 0:
        return Stat(None, None, 0)
    return Stat(float(v.mean()), float(v.std(ddof=1)) if n > 1 else None, n)


def metric_value(result: Result, name: str) -> float | None:
    """The finite number recorded for `name` (cost figures from the cost JSON), else None."""
    return lookup(result.cost if name in COST_METRICS else result.metrics, name)


def results_frame(results: Sequence[Result], names: Sequence[str]) -> pd.DataFrame:
    """One row per planned run: variant, scene (key), seed, status (None: never ran) and the
    value of each metric of `names` (NaN where not recorded or not finite)."""
    rows = [
        {"variant": r.variant, "scene": r.scene_key, "seed": r.seed, "status": r.status}
        | {n: metric_value(r, n) for n in names}
        for r in results
    ]
    cols = ["variant", "scene", "seed", "status", *names]
    return pd.DataFrame(rows, columns=cols).astype({n: float for n in names})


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
    df = results_frame(results, spec.metrics)
    variants = [v for v in m.variants if v.id in set(df["variant"])]
    scenes = [s for s in m.scenes if s.key in set(df["scene"])]
    ok = {k: g for k, g in df[df["status"] == "ok"].groupby(["scene", "variant"])}
    recorded = df[df["status"].notna()]
    runs = recorded.groupby(["scene", "variant"]).size()
    fails = recorded[recorded["status"] != "ok"].groupby(["scene", "variant"]).size()
    empty = df.iloc[0:0]
    per_scene: dict[str, list] = {}
    for s in scenes:
        rows = []
        for v in variants:
            key = (s.key, v.id)
            stats = [column_stat(ok.get(key, empty)[x]) for x in spec.metrics]
            rows.append((v, stats, int(fails.get(key, 0)), int(runs.get(key, 0))))
        per_scene[s.key] = rows
    blocks = []
    if len(scenes) > 1:
        avg = []
        for i, v in enumerate(variants):
            stats = [
                _average([per_scene[s.key][i][1][k] for s in scenes])
                for k in range(len(spec.metrics))
            ]
            n_fail = sum(per_scene[s.key][i][2] for s in scenes)
            avg.append((v, stats, n_fail, sum(per_scene[s.key][i][3] for s in scenes)))
        blocks.append(_block(f"All scenes (mean over {len(scenes)} scenes)", "all", avg, m, spec))
    for s in scenes:
        blocks.append(_block(s.label, s.key, per_scene[s.key], m, spec))
    return blocks


def column_title(info: MetricInfo) -> str:
    unit = f" ({info.unit})" if info.unit and info.unit != "scene units" else ""
    return f"{info.label}{unit} {info.arrow}"


def _cell(stat: Stat, info: MetricInfo) -> str:
    if stat.text is not None:
        return stat.text
    if stat.mean is None:
        return NONE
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


def block_frame(block: Block) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The block as displayed: a DataFrame of cell texts (columns = the header) and a boolean
    DataFrame of the same shape marking the cells shown in bold."""
    header = _header(block)
    texts, bold = [], []
    for i, row in enumerate(block.rows):
        cells, deltas, fail = _cells(block, i)
        texts.append([row.label, *(t for t, _ in cells), *deltas, fail])
        bold.append([False, *(b for _, b in cells), *([False] * len(deltas)), False])
    return pd.DataFrame(texts, columns=header), pd.DataFrame(bold, columns=header, dtype=bool)


def _decorated(
    block: Block, escape: Callable[[str], str], strong: Callable[[str], str]
) -> pd.DataFrame:
    """block_frame's texts escaped for a format, the bold cells wrapped by `strong`."""
    texts, bold = block_frame(block)
    out = texts.map(escape)
    out = out.where(~bold, out.map(strong))
    out.columns = [escape(c) for c in out.columns]
    return out


def to_markdown(blocks: Sequence[Block], title: str, note: str) -> str:
    """GitHub Markdown. pandas' own DataFrame.to_markdown needs `tabulate`, which the project
    does not depend on, so the pipe rows are joined from the block's DataFrame here."""
    out = [f"## {title}", "", note, ""]
    for b in blocks:
        df = _decorated(b, lambda t: t.replace("|", "\\|"), lambda t: f"**{t}**")
        out += [f"### {b.title}", "", "| " + " | ".join(df.columns) + " |"]
        out.append("|:---|" + "---:|" * (len(df.columns) - 1))
        out += ["| " + " | ".join(row) + " |" for row in df.itertuples(index=False)]
        out.append("")
    return "\n".join(out)


_TEX = {
    "&": r"\&", "%": r"\%", "$": r"\$", "#": r"\#", "_": r"\_", "{": r"\{", "}": r"\}",
    "~": r"\textasciitilde{}", "^": r"\textasciicircum{}", "\\": r"\textbackslash{}",
}  # fmt: skip


def _tex(s: str) -> str:
    s = "".join(_TEX.get(c, c) for c in s)
    s = s.replace("±", r"$\pm$").replace("↑", r"$\uparrow$").replace("↓", r"$\downarrow$")
    s = s.replace("≤", r"$\le$").replace("→", r"$\rightarrow$")
    return s.replace("Δ", r"$\Delta$").replace(NONE, "---")


def to_latex(blocks: Sequence[Block], title: str) -> str:
    """One booktabs table per block, written by pandas' Styler.to_latex."""
    out = [f"% {title} (generated by ablations; \\usepackage{{booktabs}})"]
    for b in blocks:
        df = _decorated(b, _tex, lambda t: rf"\textbf{{{t}}}")
        tex = df.style.hide(axis="index").to_latex(
            hrules=True, column_format="l" + "r" * (len(df.columns) - 1), position="t",
            position_float="centering", caption=f"{_tex(title)}: {_tex(b.title)}",
        )  # fmt: skip
        out += [tex.rstrip(), ""]
    return "\n".join(out)


def to_csv(blocks: Sequence[Block]) -> str:
    """Long format, full precision: one line per (scope, variant)."""
    if not blocks:
        return ""
    b0 = blocks[0]
    rows = []
    for b in blocks:
        for row in b.rows:
            line: dict[str, Any] = {
                "scope": b.scope, "variant": row.variant, "label": row.label,
                "runs": row.runs, "fails": row.fails,
            }  # fmt: skip
            for info, st in zip(b0.metrics, row.stats):
                line |= {f"{info.name}_mean": st.mean, f"{info.name}_std": st.std}
                line[f"{info.name}_n"] = st.n
            for info, d in zip(b0.delta, row.deltas):
                line[f"delta_{info.name}_pct"] = None if row.is_reference else d
            rows.append(line)
    return pd.DataFrame(rows).to_csv(index=False, lineterminator="\n")


def to_html(block: Block) -> str:
    df = _decorated(block, html.escape, lambda t: f"<strong>{t}</strong>")
    return df.to_html(index=False, escape=False, border=0, classes="results")
