"""Paired seeds: does a variant beat the reference on the same seed, and by how much?

The main table's Δ compares means over seeds. recon seeds the network's initialisation and the
ray batches from cfg.seed, so a variant and the reference on one seed start from the same
draws (a variant that builds more networks or draws more numbers, MegaSurf's, shares the seed
but not every draw). Per seed s where both ran ok:

    d_s = (v_s − r_s) / |r_s| · 100 %

and the table shows mean ± sample std (ddof = 1) of d_s, and on how many of those seeds the
variant is better (strictly, in the metric's direction). "All scenes" pools the pairs of every
scene. With n = 3 seeds, 3/3 happens by chance 1 time in 8 (a two-sided sign test needs n ≥ 6
for p < 0.05), so read the count beside the Δ and its std, not alone.

The blocks reuse the Block model and writers of tables.py; cells carry their own text.
"""

from __future__ import annotations

from collections.abc import Sequence

from ablations.matrix.model import Matrix
from ablations.report.tables import Block, Result, Row, Stat, _best, mean_std, metric_value
from eval.metadata import MetricInfo, metric_info

__all__ = ["pairs", "paired_blocks", "PAIRED_NOTE"]

PAIRED_NOTE = (
    "Rows: variants against the reference on the same seeds (seeds where both ran ok). "
    "Δ: mean ± std over those seeds of the per-seed relative difference (v − ref) / |ref|; "
    "seeds better: on how many of them the variant beats the reference (of how many). With 3 "
    "seeds 3/3 happens by chance 1 time in 8: read it with the Δ and its std."
)


def pairs(results: Sequence[Result], variant: str, ref: str, scene: str, name: str) -> list:
    """[(seed, variant value, reference value)] for the seeds where both have a finite value
    of `name` in runs with status ok, in seed order."""

    def values(v: str) -> dict[int, float]:
        out = {}
        for r in results:
            if r.variant == v and r.scene_key == scene and r.status == "ok":
                x = metric_value(r, name)
                if x is not None:
                    out[r.seed] = x
        return out

    a, b = values(variant), values(ref)
    return [(s, a[s], b[s]) for s in sorted(a.keys() & b.keys())]


def _figures(ps: Sequence[tuple[int, float, float]], info: MetricInfo) -> tuple[Stat, Stat]:
    """(Δ stat in percent, seeds-better stat) of a list of pairs."""
    diffs = [(v - r) / abs(r) * 100.0 for _, v, r in ps if r != 0]
    d = mean_std(diffs)
    if d.mean is None:
        return Stat(None, None, 0), Stat(None, None, 0)
    text = f"{d.mean:+.1f}" if d.std is None else f"{d.mean:+.1f} ± {d.std:.1f}"
    wins = sum((v > r) if info.higher_is_better else (v < r) for _, v, r in ps if r != 0)
    n = len(diffs)
    return Stat(d.mean, d.std, n, text), Stat(wins / n, None, n, f"{wins}/{n}")


def _columns(names: Sequence[str]) -> tuple[MetricInfo, ...]:
    cols = []
    for name in names:
        info = metric_info(name)
        # fmt: the precision at which tables._best compares cells (their text is their own)
        hib = info.higher_is_better
        cols.append(MetricInfo(f"delta_{name}", hib, f"Δ {info.label}", "%", "+.1f"))
        cols.append(MetricInfo(f"better_{name}", True, f"{info.label}: seeds better", "", ".6f"))
    return tuple(cols)


def paired_blocks(results: Sequence[Result], m: Matrix, names: Sequence[str]) -> list[Block]:
    """One block pooling every scene's pairs (when there are several scenes), then one per scene;
    rows = the variants other than the reference that have runs; [] when no metric is given."""
    if not names:
        return []
    variants = [v for v in m.variants if v.id != m.reference]
    variants = [v for v in variants if any(r.variant == v.id for r in results)]
    scenes = [s for s in m.scenes if any(r.scene_key == s.key for r in results)]
    infos = _columns(names)
    scopes = [(f"All scenes (pairs of {len(scenes)} scenes pooled)", "all", scenes)]
    scopes = (scopes if len(scenes) > 1 else []) + [(s.label, s.key, [s]) for s in scenes]
    blocks = []
    for title, scope, ss in scopes:
        keys = {s.key for s in ss}
        rows = []
        for v in variants:
            stats: list[Stat] = []
            for name in names:
                ps = [p for s in ss for p in pairs(results, v.id, m.reference, s.key, name)]
                stats += _figures(ps, metric_info(name))
            recorded = [
                r for r in results if r.variant == v.id and r.scene_key in keys and r.status
            ]
            fails = sum(r.status != "ok" for r in recorded)
            rows.append(Row(v.id, v.label, tuple(stats), (), fails, len(recorded), False))
        best = tuple(_best(rows, k, info) for k, info in enumerate(infos))
        blocks.append(Block(f"{title}: against {m.reference}", scope, infos, (), tuple(rows), best))
    return blocks
