"""The claims against the training budget: for each claim tested at several budgets, the pooled
mean Δ and its 95 % interval at each budget (a `budgets` matrix; ablations/report/claims.py)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from ablations.report.claims import ClaimRow

__all__ = ["budget_chart", "STEM"]

STEM = "charts/claims-budget"


def budget_chart(rows: Sequence[ClaimRow], out_dir: Path) -> str | None:
    """charts/claims-budget.{png,svg}: one panel per claim with a Δ at two or more budgets;
    None (and nothing written) without such a claim."""
    by_key: dict[str, list[ClaimRow]] = {}
    for r in rows:
        if r.steps is not None and r.interval is not None and r.interval.mean is not None:
            by_key.setdefault(r.key, []).append(r)
    keys = [k for k, rs in by_key.items() if len(rs) >= 2]
    if not keys:
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ablations.report.charts import _save

    cols = min(3, len(keys))
    n_rows = (len(keys) + cols - 1) // cols
    fig, axes = plt.subplots(n_rows, cols, figsize=(4.2 * cols, 3.2 * n_rows), squeeze=False)
    for ax, key in zip(axes.flat, keys):
        rs = sorted(by_key[key], key=lambda r: r.steps)
        xs = [r.steps for r in rs]
        mean = [r.interval.mean for r in rs]
        lo = [r.interval.mean - r.interval.lo if r.interval.lo is not None else 0 for r in rs]
        hi = [r.interval.hi - r.interval.mean if r.interval.hi is not None else 0 for r in rs]
        ax.errorbar(xs, mean, yerr=[lo, hi], marker="o", capsize=3, color="#1f77b4")
        ax.axhline(0, color="k", linewidth=0.8)
        ax.set_xscale("log")
        ax.set_xticks(xs, [f"{x:,}" for x in xs])
        ax.set_xlabel("training steps")
        ax.set_ylabel("Δ (%)")
        ax.set_title(f"{key}: {rs[0].claimed}", fontsize=8)
        ax.grid(alpha=0.3)
    for ax in list(axes.flat)[len(keys) :]:
        ax.set_visible(False)
    fig.suptitle("Paired Δ against the budget (mean, 95 % t interval)", fontsize=10)
    fig.tight_layout()
    _save(fig, out_dir, STEM)
    return STEM
