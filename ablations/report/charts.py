"""Charts (matplotlib, Agg, PNG + SVG), one figure per scene (metrics are not comparable across
scenes), each legible at its natural width: the page shows every PNG unscaled, two to a row.

- geometry against time: every variant's chamfer curve (median seed as a line, the seeds'
  min–max as a band; ablations/report/curves.py) and the Pareto front over all of them;
- accuracy against training time (one point per variant, mean ± std over seeds; a variant that
  records prior_s, MegaSurf's MVS prior, gets a second, hollow marker at training + prior build
  time, and the front is taken over that total), and against the parameter count beside the
  training time (the capacity chart, each axis with its own Pareto front);
- the spread over seeds (box + points);
- training curves from log.jsonl: one axis per loss term (MegaSurf's terms are other losses than
  Neuralangelo's, so no two terms ever share an axis) and one for the training PSNR.

Variants are told apart by colour and marker, named in a legend (no text at the points, which
collided). A chamfer axis carries a dotted line at one image pixel's footprint at the cameras'
distance when the scene's cameras are known. Files are deterministic for the same store (SVG
ids salted, no dates), so --report-only reproduces them byte for byte.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.ticker import FuncFormatter  # noqa: E402

from ablations.matrix.model import Matrix, SceneEntry  # noqa: E402
from ablations.report.curves import CURVE_METRIC, band, has_curves  # noqa: E402
from ablations.report.png import save_png
from ablations.report.tables import Result, column_title, mean_std, metric_value  # noqa: E402
from eval.metadata import metric_info  # noqa: E402

__all__ = ["Chart", "pareto_front", "read_curve", "read_losses", "make_charts", "KINDS"]

KINDS = ("geometry", "time", "params", "seeds", "curves")  # file stems: charts/<kind>-<scene key>
_MARKERS = "osD^v<>ph*"
_W, _H = 6.6, 4.8  # inches at 100 dpi: 660 px, two to a row on the page


@dataclass(frozen=True)
class Chart:
    kind: str  # one of KINDS
    scene: str  # scene key
    title: str
    caption: str  # what is drawn, with the figures a reader needs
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


def _log_lines(path: Path) -> list[dict]:
    """The JSON objects of a log.jsonl that carry a step; other lines (a cut run) are skipped."""
    out = []
    if not path.is_file():
        return out
    for line in path.read_text().splitlines():
        try:
            rec = json.loads(line)
        except json.JSONDecodeError:
            continue
        # a geometry-against-time point ("curve") is a line of its own, not a loss record
        if (
            isinstance(rec, dict)
            and isinstance(rec.get("step"), (int, float))
            and "curve" not in rec
        ):
            out.append(rec)
    return out


def _num(v: Any) -> float:
    return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else math.nan


def read_curve(path: Path) -> dict[str, list[float]]:
    """{"step", "loss", "psnr"} lists from a log.jsonl; loss is `loss`, `losses.total` or the
    sum of `losses`. Lines that are not JSON objects are skipped (a run may have been cut)."""
    out: dict[str, list[float]] = {"step": [], "loss": [], "psnr": []}
    for rec in _log_lines(path):
        loss = rec.get("loss")
        losses = rec.get("losses")
        if not isinstance(loss, (int, float)) and isinstance(losses, dict):
            loss = losses.get(
                "total", sum(v for v in losses.values() if isinstance(v, (int, float)))
            )
        out["step"].append(float(rec["step"]))
        out["loss"].append(_num(loss))
        out["psnr"].append(_num(rec.get("psnr")))
    return out


def read_losses(path: Path) -> dict[str, list[float]]:
    """{"step": [...], "psnr": [...], <term>: [...]} from a log.jsonl: every loss term of
    `losses` but the total (whose meaning changes with the method and MegaSurf's stage), NaN
    where a line lacks the term."""
    recs = _log_lines(path)
    terms = sorted({k for r in recs for k in (r.get("losses") or {}) if k != "total"})
    out: dict[str, list[float]] = {"step": [float(r["step"]) for r in recs]}
    out["psnr"] = [_num(r.get("psnr")) for r in recs]
    for t in terms:
        out[t] = [_num((r.get("losses") or {}).get(t)) for r in recs]
    return out


def _save(fig: Any, out_dir: Path, stem: str) -> None:
    (out_dir / stem).parent.mkdir(parents=True, exist_ok=True)
    save_png(fig, out_dir / f"{stem}.png")
    plt.rcParams["svg.hashsalt"] = "surfbench"  # the SVG's ids the same on every rebuild
    fig.savefig(out_dir / f"{stem}.svg", metadata={"Date": None})
    plt.close(fig)


def _style(m: Matrix) -> dict[str, dict[str, Any]]:
    """Per variant: its colour and marker, the same in every chart."""
    cmap = plt.get_cmap("tab10")
    return {
        v.id: {"color": cmap(i % 10), "marker": _MARKERS[i % len(_MARKERS)]}
        for i, v in enumerate(m.variants)
    }


def _legend(fig: Any, ax: Any, ncol: int = 3) -> None:
    handles, labels = ax.get_legend_handles_labels()
    if handles:
        fig.legend(handles, labels, loc="lower center", ncol=ncol, fontsize=8, frameon=False)


def _pixel_line(ax: Any, px: float | None, metric: str) -> None:
    if px is not None and metric_info(metric).unit == "scene units":
        ax.axhline(px, color="0.4", ls=":", lw=1, label=f"1 px at the cameras' distance ({px:.4f})")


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
    scene: SceneEntry,
    xname: str,
    px: float | None,
    extra: str | None = None,
) -> Any:
    """Accuracy against `xname` on one scene; None when nothing is drawn. With `extra` (the
    time chart: prior_s), a variant that records it gets a second, hollow marker at x + extra
    joined to the first, and the front is taken over x + extra."""
    pts = _points(results, m, scene.key, xname, m.charts.metric, extra)
    if not pts:
        return None
    fig, ax = plt.subplots(figsize=(_W, _H))
    _tradeoff_axis(ax, pts, m, xname, px, extra)
    ax.set_title(scene.label)
    _legend(fig, ax, ncol=4)
    fig.tight_layout(rect=(0, 0.14, 1, 1))
    return fig


def _params(results: Sequence[Result], m: Matrix, scene: SceneEntry, px: float | None) -> Any:
    """The capacity chart: accuracy against the parameter count and, beside it, against the
    training time, each with its Pareto front (a smaller model is only worth it if it is not
    also slower); None when nothing is drawn."""
    by_params = _points(results, m, scene.key, "params", m.charts.metric)
    by_time = _points(results, m, scene.key, "train_s", m.charts.metric)
    if not by_params and not by_time:
        return None
    fig, axes = plt.subplots(1, 2, figsize=(2 * _W - 0.6, _H))
    for ax, pts, xname in ((axes[0], by_params, "params"), (axes[1], by_time, "train_s")):
        if pts:
            _tradeoff_axis(ax, pts, m, xname, px)
        else:
            ax.set_visible(False)
    fig.suptitle(scene.label, fontsize=11)
    _legend(fig, axes[0] if by_params else axes[1], ncol=8)
    fig.tight_layout(rect=(0, 0.12, 1, 1))
    return fig


def _tradeoff_axis(
    ax: Any, pts: list[_Point], m: Matrix, xname: str, px: float | None, extra: str | None = None
) -> None:
    """One accuracy-against-x axis: the points, their Pareto front, the pixel line."""
    info = metric_info(m.charts.metric)
    sign = 1.0 if not info.higher_is_better else -1.0
    style = _style(m)
    for vid, x, y, e, total in pts:
        st = style[vid]
        ax.errorbar([x], [y], yerr=[e], fmt=st["marker"], color=st["color"], label=vid, capsize=3)
        if total > x:
            ax.plot([x, total], [y, y], ":", color=st["color"], lw=1)
            ax.plot([total], [y], st["marker"], mfc="none", color=st["color"])
    front = pareto_front([p.x_total for p in pts], [sign * p.y for p in pts])
    ax.step(
        [pts[i].x_total for i in front], [pts[i].y for i in front], "k--", where="post",
        lw=1, alpha=0.6, label="Pareto front",
    )  # fmt: skip
    _pixel_line(ax, px, info.name)
    xs = [p.x for p in pts] + [p.x_total for p in pts]
    if min(xs) > 0 and max(xs) / min(xs) > 20:
        ax.set_xscale("log")
    xlabel = column_title(metric_info(xname))
    if extra and any(p.x_total > p.x for p in pts):
        xlabel += f"; hollow: + {metric_info(extra).label.lower()} build"
    ax.set(xlabel=xlabel, ylabel=f"{column_title(info)} (scene units)")
    ax.grid(alpha=0.3)


def _log_minor_label(v: float, _pos: int | None = None) -> str:
    """A log axis's minor tick as a plain number (0.03), at 2, 3 and 5 × a power of ten only:
    all eight per decade collide."""
    if v <= 0:
        return ""
    mantissa = v / 10 ** math.floor(math.log10(v))
    return (
        f"{v:g}" if round(mantissa) in (2, 3, 5) and abs(mantissa - round(mantissa)) < 1e-6 else ""
    )


def _spans_decades(ys: Sequence[float], ratio: float = 5.0) -> bool:
    """Whether positive values span more than `ratio`: then an axis of them is logarithmic."""
    pos = [y for y in ys if y > 0 and math.isfinite(y)]
    return bool(pos) and max(pos) / min(pos) > ratio


def _geometry(results: Sequence[Result], m: Matrix, scene: SceneEntry, px: float | None) -> Any:
    """Chamfer against training time: median line, min–max band, Pareto front."""
    style = _style(m)
    rs = [r for r in results if r.scene_key == scene.key]
    bands = [b for b in (band(rs, v.id) for v in m.variants) if b is not None]
    if not bands:
        return None
    fig, ax = plt.subplots(figsize=(_W, _H))
    for b in bands:
        st = style[b.variant]
        ax.plot(b.t, b.median, "-", marker=st["marker"], ms=4, color=st["color"], label=b.variant)
        if len(b.t) > 1:
            ax.fill_between(b.t, b.lo, b.hi, color=st["color"], alpha=0.15, lw=0)
        else:  # a run without a curve: its final point, the seeds' range as an error bar
            lo, hi = b.median[0] - b.lo[0], b.hi[0] - b.median[0]
            ax.errorbar(b.t, b.median, yerr=[[lo], [hi]], fmt="none", color=st["color"])
    pts = [(t, y) for b in bands for t, y in zip(b.t, b.median)]
    front = pareto_front([p[0] for p in pts], [p[1] for p in pts])
    ax.step(
        [pts[i][0] for i in front], [pts[i][1] for i in front], "k--", where="post", lw=1,
        alpha=0.6, label="Pareto front",
    )  # fmt: skip
    _pixel_line(ax, px, CURVE_METRIC)
    ts = [p[0] for p in pts]
    if min(ts) > 0 and _spans_decades(ts):
        ax.set_xscale("log")
    if _spans_decades([y for b in bands for y in (*b.lo, *b.hi)]):
        ax.set_yscale("log")  # the first points are 10x the last: on a linear axis the end,
        # where the variants differ, would be a strip along the bottom
    for axis, scale in ((ax.xaxis, ax.get_xscale()), (ax.yaxis, ax.get_yscale())):
        if scale == "log":
            axis.set_major_formatter(FuncFormatter(lambda v, _pos: f"{v:g}"))  # 0.1, not 10^-1
            axis.set_minor_formatter(FuncFormatter(_log_minor_label))
    info = metric_info(CURVE_METRIC)
    ax.set(
        title=scene.label, xlabel="training time (s)", ylabel=f"{column_title(info)} (scene units)"
    )
    ax.grid(alpha=0.3, which="both")
    _legend(fig, ax, ncol=4)
    fig.tight_layout(rect=(0, 0.14, 1, 1))
    return fig


def _seeds(results: Sequence[Result], m: Matrix, scene: SceneEntry, px: float | None) -> Any:
    info = metric_info(m.charts.metric)
    style = _style(m)
    data = []
    for v in m.variants:
        rs = [r for r in results if r.variant == v.id and r.scene_key == scene.key]
        vals = (metric_value(r, info.name) for r in rs if r.status == "ok")
        data.append([y for y in vals if y is not None])
    if not any(data):
        return None
    fig, ax = plt.subplots(figsize=(_W, _H))
    ax.boxplot([d if d else [math.nan] for d in data], widths=0.5, showfliers=False)
    for i, (v, d) in enumerate(zip(m.variants, data), start=1):
        offs = [0.0] if len(d) == 1 else [-0.12 + 0.24 * k / (len(d) - 1) for k in range(len(d))]
        st = style[v.id]
        ax.scatter([i + o for o in offs], d, color=st["color"], marker=st["marker"], zorder=3, s=16)
    ax.set_xticks(range(1, len(m.variants) + 1), [v.id for v in m.variants], rotation=35)
    ax.tick_params(axis="x", labelsize=8)
    _pixel_line(ax, px, info.name)
    ax.set(title=scene.label, ylabel=f"{column_title(info)} (scene units)")
    ax.grid(alpha=0.3, axis="y")
    if px is not None:
        ax.legend(fontsize=8, loc="best")
    fig.tight_layout()
    return fig


def _curves(runs: Sequence[tuple[Result, Path | None]], m: Matrix, scene: SceneEntry) -> Any:
    """One axis per loss term and one for the PSNR, against the step; every seed a thin line."""
    style = _style(m)
    logs = [
        (r.variant, read_losses(log))
        for r, log in runs
        if r.scene_key == scene.key and log is not None
    ]
    logs = [(v, c) for v, c in logs if c["step"]]
    if not logs:
        return None
    terms = sorted({k for _, c in logs for k in c if k not in ("step", "psnr")}) + ["psnr"]
    cols = 3
    rows = math.ceil(len(terms) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(12.6, 3.0 * rows + 0.8), squeeze=False)
    flat = list(axes.flat)
    for ax in flat[len(terms) :]:
        ax.set_visible(False)
    for ax, term in zip(flat, terms):
        labelled: set[str] = set()
        for vid, c in logs:
            if term not in c or all(math.isnan(y) for y in c[term]):
                continue
            label = None if vid in labelled else vid
            labelled.add(vid)
            ax.plot(c["step"], c[term], color=style[vid]["color"], lw=0.8, label=label)
        if term == "psnr":
            ax.set(title="training PSNR", ylabel="PSNR (dB)")
        else:
            ax.set(title=f"loss: {term}", ylabel=term)
            if any(y > 0 for _, c in logs for y in c.get(term, []) if not math.isnan(y)):
                ax.set_yscale("log")
        ax.set_xlabel("step")
        ax.grid(alpha=0.3)
    handles: dict[str, Any] = {}
    for ax in flat:
        for h, lab in zip(*ax.get_legend_handles_labels()):
            handles.setdefault(lab, h)
    order = [v.id for v in m.variants if v.id in handles]
    fig.legend([handles[v] for v in order], order, loc="lower center", ncol=9, fontsize=8)
    fig.suptitle(f"{scene.label}: training curves", fontsize=11)
    fig.tight_layout(rect=(0, 0.8 / (3.0 * rows + 0.8), 1, 1))
    return fig


def _captions(m: Matrix, results: Sequence[Result], scene: SceneEntry) -> dict[str, str]:
    info = metric_info(m.charts.metric)
    rs = [r for r in results if r.scene_key == scene.key]
    priors = [metric_value(r, "prior_s") for r in rs if r.status == "ok"]
    priors = [p for p in priors if p is not None]
    spread = f"{min(priors):.0f}–{max(priors):.0f}" if priors else ""
    if priors and spread.split("–")[0] == spread.split("–")[1]:
        spread = f"{min(priors):.0f}"
    prior = (
        f" A variant with an MVS prior also paid {spread} s to build it (once per scene; not "
        "in these times)."
        if priors
        else ""
    )
    curve = (
        "Each line is the median over seeds of the chamfer recorded during training (metrics.json "
        "curve), the band the seeds' min–max."
        if has_curves(rs)
        else "These runs record no curve during training: each variant is its final chamfer "
        "(median over seeds) at its training time, the bar the seeds' min–max."
    )
    return {
        "geometry": f"{curve} Dashed: the Pareto front over every (variant, time) point.{prior}",
        "time": (
            f"{info.label} (mean ± std over seeds) against training time; hollow markers add the "
            "prior's build time, over which the Pareto front (dashed) is taken."
        ),
        "params": (
            f"{info.label} (mean ± std over seeds) against the parameter count (left) and "
            "against training time (right), each with its Pareto front (dashed): the variants "
            "no other one beats on both."
        ),
        "seeds": f"{info.label} of every seed (points) and their box per variant.",
        "curves": (
            "Every run's training losses, one axis per loss term (the terms differ between "
            "methods and MegaSurf's stages), and its training PSNR, against the step."
        ),
    }


def _draw(
    kind: str,
    runs: Sequence[tuple[Result, Path | None]],
    m: Matrix,
    s: SceneEntry,
    px: float | None,
) -> Any:
    results = [r for r, _ in runs]
    if kind == "geometry":
        return _geometry(results, m, s, px)
    if kind == "time":
        return _tradeoff(results, m, s, "train_s", px, extra="prior_s")
    if kind == "params":
        return _params(results, m, s, px)
    if kind == "seeds":
        return _seeds(results, m, s, px)
    return _curves(runs, m, s)


def _titles(m: Matrix) -> dict[str, str]:
    label = metric_info(m.charts.metric).label
    return {
        "geometry": "Chamfer against training time",
        "time": f"{label} against training time, per run",
        "params": f"{label} against parameter count and training time",
        "seeds": f"{label}: spread over seeds",
        "curves": "Training curves",
    }


_PLOT = {
    "geometry": "time",
    "time": "time",
    "params": "params",
    "seeds": "seeds",
    "curves": "curves",
}


def make_charts(
    runs: Sequence[tuple[Result, Path | None]],
    m: Matrix,
    out_dir: Path,
    pixels: Mapping[str, float | None] | None = None,
) -> list[Chart]:
    """Draw the matrix's charts into out_dir/charts/, one file per (kind, scene); `runs` pairs
    each result with its log, `pixels` maps a scene key to its pixel footprint (scene units).
    The geometry chart belongs to the `time` plot of the matrix's charts.plots."""
    results = [r for r, _ in runs]
    titles = _titles(m)
    charts: list[Chart] = []
    for s in m.scenes:
        caps = _captions(m, results, s)
        for kind in KINDS:
            if _PLOT[kind] not in m.charts.plots:
                continue
            fig = _draw(kind, runs, m, s, (pixels or {}).get(s.key))
            if fig is None:
                continue
            stem = f"charts/{kind}-{s.key}"
            _save(fig, out_dir, stem)
            charts.append(Chart(kind, s.key, f"{s.label}: {titles[kind]}", caps[kind], stem))
    return charts
