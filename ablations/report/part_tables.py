"""Per-part tables ("where does it break?"): for each synthetic scene, rows = variants,
columns = the scene's parts (every CSG leaf, eval/part_metrics.py), cells = mean ± std over seeds
of the part's completeness (mean GT → prediction distance) and of its F1 at 0.01.

The columns differ from scene to scene, so the blocks are built here rather than from a matrix
TableSpec; they reuse the Block model and the Markdown / LaTeX / HTML writers of tables.py. Runs
without per-part figures (imported data, failed runs, `eval.parts=false`) add nothing.
"""

from __future__ import annotations

from collections.abc import Sequence

import pandas as pd

from ablations.matrix.model import Matrix
from ablations.report.tables import Block, Result, Row, Stat, _best, mean_std
from eval.metadata import MetricInfo

__all__ = ["PART_FIGURES", "part_blocks", "parts_csv"]

# (key in metrics.json parts, higher is better, what the block shows)
PART_FIGURES = (
    ("comp", False, "completeness per part (mean GT → prediction distance)"),
    ("f1", True, "F1 at 0.01 per part"),
    ("visible_fraction", True, "share of each part's GT seen by ≥ k training cameras"),
)


def _parts(r: Result) -> dict:
    p = r.metrics.get("parts") if r.status == "ok" else None
    return p if isinstance(p, dict) else {}


def _stat(results: Sequence[Result], part: str, key: str) -> Stat:
    vals = [_parts(r).get(part, {}).get(key) for r in results]
    return mean_std([float(v) for v in vals if isinstance(v, (int, float))])


def part_blocks(results: Sequence[Result], m: Matrix) -> list[Block]:
    """Two blocks per scene that has per-part figures: completeness and F1 per part."""
    blocks = []
    for s in m.scenes:
        rs = [r for r in results if r.scene_key == s.key]
        names = list(dict.fromkeys(n for r in rs for n in _parts(r)))
        if not names:
            continue
        variants = [v for v in m.variants if any(r.variant == v.id for r in rs)]
        for key, hib, what in PART_FIGURES:
            infos = tuple(
                MetricInfo(n, hib, n, "", ".4f" if key == "comp" else ".3f") for n in names
            )
            rows = []
            for v in variants:
                vr = [r for r in rs if r.variant == v.id]
                recorded = [r for r in vr if r.status is not None]
                fails = sum(r.status != "ok" for r in recorded)
                stats = tuple(_stat(vr, n, key) for n in names)
                rows.append(
                    Row(v.id, v.label, stats, (), fails, len(recorded), v.id == m.reference)
                )
            if not any(st.n for row in rows for st in row.stats):
                continue  # runs from before the figure existed (visible_fraction) add no block
            best = tuple(_best(rows, k, info) for k, info in enumerate(infos))
            blocks.append(Block(f"{s.label}: {what}", s.key, infos, (), tuple(rows), best))
    return blocks


def parts_csv(blocks: Sequence[Block]) -> str:
    """Long format, full precision: one line per (scene, figure, variant, part)."""

    def figure(b: Block) -> str:
        return next(k for k, _, what in PART_FIGURES if b.title.endswith(what))

    rows = [
        {"scope": b.scope, "figure": figure(b), "variant": row.variant, "part": info.name,
         "mean": st.mean, "std": st.std, "n": st.n, "runs": row.runs, "fails": row.fails}
        for b in blocks
        for row in b.rows
        for info, st in zip(b.metrics, row.stats)
    ]  # fmt: skip
    cols = ["scope", "figure", "variant", "part", "mean", "std", "n", "runs", "fails"]
    return pd.DataFrame(rows, columns=cols).to_csv(index=False, lineterminator="\n")
