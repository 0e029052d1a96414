"""Where each method breaks along a stress axis: per-level statistics, the breaking point with
a seed-bootstrap interval, and the failure rate (the rules are written in docs/stress.md).

Pure functions over the report's `Result`s: the runs of one variant on one clean scene entry
and its stressed levels, paired by seed.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ablations.matrix.model import Matrix, SceneEntry, StressAxis
from ablations.report.tables import Result, metric_value

__all__ = [
    "BREAK_FACTOR",
    "F1_FACTOR",
    "FAIL_FACTOR",
    "BOOTSTRAP",
    "Level",
    "Breaking",
    "axis_runs",
]
__all__ += ["failure", "failure_counts", "level_stats", "breaking_point", "format_level"]
__all__ += ["AxisResult", "analyse", "run_results"]

BREAK_FACTOR = 2.0  # a level breaks a method when its mean chamfer exceeds this × the clean mean
# the same walk on F1 (higher is better): a level breaks when the mean F1 falls below clean / this
F1_FACTOR = 2.0
FAIL_FACTOR = 5.0  # a run fails when its chamfer exceeds this × its variant's clean mean
BOOTSTRAP = 2000  # seed resamples behind a breaking point's interval
METRIC = "chamfer"


@dataclass(frozen=True)
class Level:
    """One level of one variant: its value and its runs' figures by seed."""

    value: Any
    runs: dict[int, Result]  # seed -> the recorded run (absent: not run)

    def values(self, metric: str = METRIC) -> dict[int, float]:
        """seed -> the metric of the runs that finished ok with it."""
        out = {}
        for seed, r in self.runs.items():
            v = metric_value(r, metric) if r.status == "ok" else None
            if v is not None:
                out[seed] = v
        return out


def run_results(runs: Sequence[Any], records: Mapping[str, Any]) -> list[Result]:
    """The Results of the planned `runs` (RunSpecs) that the store recorded (`records`)."""
    return [
        Result(r.variant, r.scene_key, r.seed, rec.status, rec.metrics, rec.cost)
        for r in runs
        if (rec := records.get(r.run_id)) is not None
    ]


def axis_runs(
    results: Sequence[Result], m: Matrix, clean: SceneEntry, axis: StressAxis, variant: str
) -> list[Level]:
    """The levels of `axis` for `variant` on the clean entry `clean`: the clean runs first,
    then one Level per stressed level (runs keyed by seed; a run never recorded is left out)."""
    keys = [clean.key] + [
        s.key
        for s in m.scenes
        if s.stress is not None and s.stress.clean == clean.key and s.stress.axis == axis
    ]
    by_key: dict[str, dict[int, Result]] = {k: {} for k in keys}
    for r in results:
        if r.variant == variant and r.scene_key in by_key and r.status is not None:
            by_key[r.scene_key][r.seed] = r
    return [Level(v, by_key[k]) for v, k in zip(axis.levels, keys)]


def failure(r: Result, clean_mean: float | None) -> str | None:
    """Why a run counts as failed (None: it did not): not finished ok (failed, diverged,
    timeout), no surface to measure, or a chamfer beyond FAIL_FACTOR × the clean mean."""
    if r.status != "ok":
        return str(r.status)
    v = metric_value(r, METRIC)
    if v is None:
        return "no surface"
    if clean_mean is not None and v > FAIL_FACTOR * clean_mean:
        return f"chamfer > {FAIL_FACTOR:g}× clean"
    return None


def _mean(values: dict[int, float], seeds: Sequence[int]) -> float | None:
    got = [values[s] for s in seeds if s in values]
    return float(np.mean(got)) if got else None


def _break_index(
    levels: list[dict[int, float]],
    failed: list[set[int]],
    ran: list[set[int]],
    seeds: list[int],
    metric: str = METRIC,
) -> int | None:
    """The first stressed level whose mean chamfer over `seeds` exceeds BREAK_FACTOR × the
    clean mean, or where one of `seeds` failed or diverged; None: it holds to the last level
    that ran (a level none of `seeds` ran ends the search)."""
    clean = _mean(levels[0], seeds)
    if clean is None:
        return 0  # no clean figure: broken before any stress
    for i in range(1, len(levels)):
        if not any(s in ran[i] for s in seeds):
            return None
        if any(s in failed[i] for s in seeds if s in ran[i]):
            return i
        mean = _mean(levels[i], seeds)
        if mean is None or _worse(metric, mean, clean):
            return i
    return None


def _worse(metric: str, mean: float, clean: float) -> bool:
    """chamfer: beyond BREAK_FACTOR × clean; f1: below clean / F1_FACTOR."""
    if metric == "f1":
        return mean < clean / F1_FACTOR
    return mean > BREAK_FACTOR * clean


@dataclass(frozen=True)
class Breaking:
    """A breaking point: the level index (None: holds), and the 95 % interval of the index over
    seed resamples (len(levels) stands for "holds"); `last_run` is the last level that ran."""

    index: int | None
    low: int
    high: int
    holds_fraction: float
    last_run: int
    seeds: int


def breaking_point(levels: list[Level], rng_seed: int = 0, metric: str = METRIC) -> Breaking:
    """The breaking point of one variant on one axis, with the percentile interval (2.5 %,
    97.5 %) of the same rule applied to BOOTSTRAP resamples of the seeds, drawn with
    replacement and paired across levels (a seed's runs move together)."""
    values = [lv.values(metric) for lv in levels]
    # a run that failed, diverged, timed out or left no surface breaks its level
    failed = [{s for s, r in lv.runs.items() if failure(r, None) is not None} for lv in levels]
    ran = [set(lv.runs) for lv in levels]
    seeds = sorted(set().union(*ran))
    n = len(levels)
    index = _break_index(values, failed, ran, seeds, metric)
    last_run = max((i for i in range(n) if ran[i]), default=0)
    if not seeds:
        return Breaking(0, 0, 0, 0.0, 0, 0)
    rng = np.random.default_rng(rng_seed)
    draws = []
    for _ in range(BOOTSTRAP):
        pick = [seeds[j] for j in rng.integers(0, len(seeds), len(seeds))]
        b = _break_index(values, failed, ran, pick, metric)
        draws.append(n if b is None else b)
    arr = np.asarray(draws)
    low, high = (int(x) for x in np.percentile(arr, [2.5, 97.5], method="nearest"))
    return Breaking(index, low, high, float(np.mean(arr == n)), last_run, len(seeds))


def format_level(axis: StressAxis, index: int) -> str:
    """A level as the tables print it; len(levels) reads "holds"."""
    if index >= len(axis.levels):
        return "holds"
    v = axis.levels[index]
    return f"{v:g}" if isinstance(v, float) else str(v)


@dataclass(frozen=True)
class AxisResult:
    """One variant on one axis of one clean scene: levels, breaking point, failure rates."""

    variant: str
    scene: SceneEntry
    axis: StressAxis
    levels: list[Level]
    breaking: Breaking
    failures: list[tuple[int, int]]  # per level: (runs counted as failed, runs recorded)
    breaking_f1: Breaking | None = None  # the same walk on F1 (F1_FACTOR)

    def cell(self, b: Breaking | None = None) -> str:
        """The "where it breaks" table's cell: "12 [24–6]", "holds to 6 [12–holds]"; of
        `breaking` unless another Breaking is given."""
        b, ax = b or self.breaking, self.axis
        if b.seeds == 0:
            return "not run"
        span = f"[{format_level(ax, b.low)}–{format_level(ax, b.high)}]"
        if b.low == b.high:
            span = ""
        if b.index is None and b.last_run == 0:
            return "no stressed level run"
        if b.index is None:
            last = format_level(ax, b.last_run)
            tail = "" if b.last_run == len(ax.levels) - 1 else " (later levels not run)"
            return f"holds to {last}{tail} {span}".rstrip()
        if b.index == 0:
            return "no clean run ok"
        return f"{format_level(ax, b.index)} {span}".rstrip()


def analyse(results: Sequence[Result], m: Matrix) -> list[AxisResult]:
    """Every variant × clean scene × axis of a stress matrix."""
    out = []
    for clean in m.clean_scenes():
        for axis in m.stress:
            for v in m.variants:
                levels = axis_runs(results, m, clean, axis, v.id)
                fails = failure_counts(levels)
                f1 = breaking_point(levels, metric="f1") if _has(levels, "f1") else None
                out.append(AxisResult(v.id, clean, axis, levels, breaking_point(levels), fails, f1))
    return out


def _has(levels: list[Level], metric: str) -> bool:
    return any(lv.values(metric) for lv in levels)


def failure_counts(levels: list[Level]) -> list[tuple[int, int]]:
    """Per level: (runs that count as failed, runs recorded), against the clean mean."""
    clean = levels[0].values()
    clean_mean = _mean(clean, sorted(clean))
    return [
        (sum(failure(r, clean_mean) is not None for r in lv.runs.values()), len(lv.runs))
        for lv in levels
    ]


def level_stats(level: Level, metric: str) -> tuple[float, float, float, int] | None:
    """(mean, min, max, n) of `metric` over the level's ok runs; None without any."""
    vals = list(level.values(metric).values())
    if not vals:
        return None
    return float(np.mean(vals)), float(np.min(vals)), float(np.max(vals)), len(vals)
