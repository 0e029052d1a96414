"""Charts (matplotlib, Agg, PNG + SVG): accuracy against training time with the Pareto front
(a variant with an MVS prior also at training + prior build time, hollow marker),
accuracy against parameter count, spread over seeds, training curves from log.jsonl.

One subplot per scene (metrics are not comparable across scenes). Files are deterministic for
the same store (SVG ids salted, no dates), so --report-only reproduces them byte for byte.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from ablations.matrix import Matrix  # noqa: E402
from ablations.report.tables import Result, column_title, mean_std, metric_value  # noqa: E402
from eval.metadata import metric_info  # noqa: E402

__all__ = ["Chart", "pareto_front", "read_curve", "make_charts"]


@dataclass(frozen=True)
class Chart:
    title: str
    stem: str  # path without suffix, relative to the output folder; .png and .svg exist


def pareto_front(xs: Sequence[float], ys: Sequence[float]) -> list[int]:
    """Indices of the non-dominated points when both x and y are better lower, sorted by x.

    i is dominated when some j has x_j ≤ x_i and y_j ≤ y_i with one strict; e.g.
    xs=[1, 2, 3], ys=[3, 1, 2] -> [0, 1] (point 2 is dominated by point 1).
    """
    front = []
    for i, (xi, yi) in enumerate(zip(xs, ys)):
        dominated = any((xj <= xi and yj <= yi) and (xj < xi or yj < yi) for xj, yj in zip(xs, ys))
        if not dominated:
            front.append(i)
    return sorted(front, key=lambda i: (xs[i], ys[i]))


def read_curve(path: Path) -> dict[str, list[float]]:
    """{"step", "loss", "psnr"} lists from a log.jsonl; loss is `loss`, `losses.total` or the
    sum of `losses`. Lines that are not JSON objects are skipped (a run may have been cut)."""
    out: dict[str, list[float]] = {"step": [], "loss": [], "psnr": []}
    if not path.is_file():
        return out
    for line in path.read_text().splitlines():
        try:
            rec = json.loads(line)
        except json.JSONDecodeError:
            continue
        if not isinstance(rec, dict) or not isinstance(rec.get("step"), (int, float)):
            continue
        if "curve" in rec:  # a geometry-against-time point, not a loss record
            continue
        loss = rec.get("loss")
        losses = rec.get("losses")
        if not isinstance(loss, (int, float)) and isinstance(losses, dict):
            loss = losses.get(
                "total", sum(v for v in losses.values() if isinstance(v, (int, float)))
            )
        out["step"].append(float(rec["step"]))
        out["loss"].append(float(loss) if isinstance(loss, (int, float)) else math.nan)
        psnr = rec.get("psnr")
        out["psnr"].append(float(psnr) if isinstance(psnr, (int, float)) else math.nan)
    return out


def _save(fig: Any, out_dir: Path, stem: str) -> None:
    (out_dir / stem).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out_dir / f"{stem}.png", dpi=100)
    fig.savefig(out_dir / f"{stem}.svg", metadata={"Date": None})
    plt.close(fig)


def _grid(n: int, w: float = 4.0, h: float = 3.2) -> tuple[Any, list[Any]]:
    cols = min(n, 4)
    rows = math.ceil(n / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(w * cols, h * rows), squeeze=False)
    flat = list(axes.flat)
    for ax in flat[n:]:
        ax.set_visible(False)
    return fig, flat[:n]


def _no_runs(ax: Any) -> None:
    """A panel of a scene with nothing to plot says so (a partial matrix), instead of empty axes."""
    ax.text(0.5, 0.5, "no finished runs", ha="center", va="center", transform=ax.transAxes)
    ax.set_xticks([])
    ax.set_yticks([])


def _colors(m: Matrix) -> dict[str, Any]:
    cmap = plt.get_cmap("tab10")
    return {v.id: cmap(i % 10) for i, v in enumerate(m.variants)}


class _Point(NamedTuple):
    variant: str
    x: float  # mean over the ok seeds
    y: float
    y_std: float
    x_total: float  # mean of x + extra (x where no extra is recorded)


def _points(
    results: Sequence[Result],
    m: Matrix,
    scene_key: str,
    xname: str,
    yname: str,
    extra: str | None = None,
) -> list[_Point]:
    """(variant, mean x, mean y, std y, mean x + extra) over the ok runs of one scene that have
    both values; `extra` (e.g. prior_s, a cost paid once per scene) counts 0 where unrecorded."""
    pts = []
    for v in m.variants:
        rs = [r for r in results if r.variant == v.id and r.scene_key == scene_key]
        rows = [
            (metric_value(r, xname), metric_value(r, yname), extra and metric_value(r, extra))
            for r in rs
            if r.status == "ok"
        ]
        rows = [(x, y, e or 0.0) for x, y, e in rows if x is not None and y is not None]
        if rows:
            xs, ys = mean_std([p[0] for p in rows]), mean_std([p[1] for p in rows])
            total = mean_std([p[0] + p[2] for p in rows])
            pts.append(_Point(v.id, xs.mean, ys.mean, ys.std or 0.0, total.mean))
    return pts


def _tradeoff(
    results: Sequence[Result],
    m: Matrix,
    xname: str,
    out_dir: Path,
    stem: str,
    extra: str | None = None,
) -> bool:
    """Accuracy against `xname` per scene. With `extra` (the time chart: prior_s), a variant
    that records it gets a second, hollow marker at x + extra joined to the first, and the
    Pareto front is taken over x + extra: what one reconstruction of a new scene costs."""
    info = metric_info(m.charts.metric)
    sign = 1.0 if not info.higher_is_better else -1.0
    fig, axes = _grid(len(m.scenes))
    drawn = None  # the first panel with points carries the legend
    for ax, s in zip(axes, m.scenes):
        pts = _points(results, m, s.key, xname, info.name, extra)
        for vid, x, y, e, total in pts:
            c = _colors(m)[vid]
            ax.errorbar([x], [y], yerr=[e], fmt="o", color=c, label=vid, capsize=3)
            ax.annotate(vid, (x, y), textcoords="offset points", xytext=(4, 4), fontsize=8)
            if total > x:
                ax.plot([x, total], [y, y], ":", color=c, lw=1)
                ax.plot([total], [y], "o", mfc="none", color=c)
        if not pts:
            _no_runs(ax)
        else:
            drawn = drawn or ax
            front = pareto_front([p.x_total for p in pts], [sign * p.y for p in pts])
            ax.step(
                [pts[i].x_total for i in front],
                [pts[i].y for i in front],
                "k--",
                where="post",
                lw=1,
                alpha=0.6,
                label="Pareto front",
            )
            xs = [p.x for p in pts] + [p.x_total for p in pts]
            if min(xs) > 0 and max(xs) / min(xs) > 20:
                ax.set_xscale("log")
        ax.set_title(s.label)
        xlabel = column_title(metric_info(xname))
        if extra and any(p.x_total > p.x for p in pts):
            xlabel += f"; hollow: + {metric_info(extra).label.lower()} build"
        ax.set_xlabel(xlabel)
        ax.set_ylabel(column_title(info))
        ax.grid(alpha=0.3)
    if drawn:
        drawn.legend(fontsize=7)
        fig.tight_layout()
        _save(fig, out_dir, stem)
    else:
        plt.close(fig)
    return drawn is not None


def _seeds(results: Sequence[Result], m: Matrix, out_dir: Path, stem: str) -> bool:
    info = metric_info(m.charts.metric)
    fig, axes = _grid(len(m.scenes), w=max(4.0, 0.9 * len(m.variants)))
    drawn = False
    for ax, s in zip(axes, m.scenes):
        data = []
        for v in m.variants:
            rs = [
                r
                for r in results
                if r.variant == v.id and r.scene_key == s.key and r.status == "ok"
            ]
            data.append([y for y in (metric_value(r, info.name) for r in rs) if y is not None])
        if not any(data):
            _no_runs(ax)
            ax.set_title(s.label)
            continue
        drawn = True
        ax.boxplot([d if d else [math.nan] for d in data], widths=0.5, showfliers=False)
        for i, (v, d) in enumerate(zip(m.variants, data), start=1):
            offs = (
                [0.0] if len(d) == 1 else [-0.12 + 0.24 * k / (len(d) - 1) for k in range(len(d))]
            )
            ax.scatter([i + o for o in offs], d, color=_colors(m)[v.id], zorder=3, s=14)
        ax.set_xticks(
            range(1, len(m.variants) + 1), [v.id for v in m.variants], rotation=30, fontsize=8
        )
        ax.set_title(s.label)
        ax.set_ylabel(column_title(info))
        ax.grid(alpha=0.3, axis="y")
    if drawn:
        fig.tight_layout()
        _save(fig, out_dir, stem)
    else:
        plt.close(fig)
    return drawn


def _curves(
    runs: Sequence[tuple[Result, Path | None]], m: Matrix, scene: Any, out_dir: Path, stem: str
) -> bool:
    fig, (ax_loss, ax_psnr) = plt.subplots(1, 2, figsize=(9, 3.4))
    drawn = False
    colors = _colors(m)
    for v in m.variants:
        labelled = False
        for r, log in runs:
            if r.variant != v.id or r.scene_key != scene.key or log is None:
                continue
            c = read_curve(log)
            if not c["step"]:
                continue
            drawn = True
            label = None if labelled else v.id
            labelled = True
            ax_loss.plot(c["step"], c["loss"], color=colors[v.id], lw=1, label=label)
            ax_psnr.plot(c["step"], c["psnr"], color=colors[v.id], lw=1, label=label)
    if not drawn:
        plt.close(fig)
        return False
    ax_loss.set_yscale("log")
    ax_loss.set(xlabel="step", ylabel="training loss", title=f"{scene.label}: loss")
    ax_psnr.set(xlabel="step", ylabel="PSNR (dB)", title=f"{scene.label}: training PSNR")
    for ax in (ax_loss, ax_psnr):
        ax.grid(alpha=0.3)
    ax_psnr.legend(fontsize=7)
    fig.tight_layout()
    _save(fig, out_dir, stem)
    return True


def make_charts(
    runs: Sequence[tuple[Result, Path | None]], m: Matrix, out_dir: Path
) -> list[Chart]:
    """Draw the matrix's charts into out_dir/charts/; `runs` pairs each result with its log."""
    plt.rcParams["svg.hashsalt"] = "surfbench"
    results = [r for r, _ in runs]
    charts: list[Chart] = []
    label = metric_info(m.charts.metric).label
    if "time" in m.charts.plots and _tradeoff(
        results, m, "train_s", out_dir, "charts/time", extra="prior_s"
    ):
        charts.append(
            Chart(
                f"{label} against training time, + the prior's build (Pareto front)", "charts/time"
            )
        )
    if "params" in m.charts.plots and _tradeoff(results, m, "params", out_dir, "charts/params"):
        charts.append(Chart(f"{label} against parameter count", "charts/params"))
    if "seeds" in m.charts.plots and _seeds(results, m, out_dir, "charts/seeds"):
        charts.append(Chart(f"{label}: spread over seeds", "charts/seeds"))
    if "curves" in m.charts.plots:
        for s in m.scenes:
            stem = f"charts/curves-{s.key}"
            if _curves(runs, m, s, out_dir, stem):
                charts.append(Chart(f"Training curves: {s.label}", stem))
    return charts
