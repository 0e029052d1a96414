"""Threshold files and `ablate --check FILE.yaml`: hold each method to a fixed bar.

A threshold file lists bars per (variant, scene), each a metric with `max` and/or `min`, and
bars on the ratio of two variants' figures (docs/ablations.md, "Threshold checks"):

    matrix: smoke                 # optional: the matrix the bars are for
    aggregate: mean               # over the seeds: mean (the default) or worst
    bars:
      - {variant: NG+P, scene: sphere, chamfer: {max: 0.020}, f1: {min: 0.70}}
      - {variant: "*", scene: "*", aggregate: worst, f1: {min: 0.5}}
    ratios:
      - {ratio: MS / NG+P, scene: csg-object, chamfer: {max: 0.9}}
    holds:                        # a stress matrix's breaking points (docs/stress.md)
      - {variant: NG+P, scene: csg-object, axis: pose_rot_deg, to: 1.0}

`variant` and `scene` take shell-style wildcards (`*`, `MS*`). `worst` takes the worst seed in
the bar's direction (the largest figure under a `max`, the smallest over a `min`); for a ratio,
`mean` is mean(A) / mean(B) over the seeds where both ran and `worst` the worst per-seed ratio
A_s / B_s. A bar holds when every run it covers is ok and its figure is within the limit; a run
that is missing, failed, diverged or timed out fails the bar with that reason. A `holds` bar
passes when the variant's breaking point on the axis (the stress report's rule) lies beyond the
level `to`: every level up to it ran and none broke it.

The file is parsed with pydantic v2 (strict, extra="forbid"); `_format_errors` turns its
errors into one line per problem with the YAML path and a did-you-mean. It is the one place to
switch to the project's shared schema formatting.
"""

from __future__ import annotations

import fnmatch
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import yaml
from pydantic import BaseModel, ConfigDict, ValidationError, model_validator

from ablations.errors import UsageError
from ablations.matrix.plan import Plan
from ablations.run.trainer import RunSpec
from ablations.store import RunRecord
from eval.metadata import COST_METRICS, METRICS, metric_info
from schema import did_you_mean

__all__ = [
    "CheckFileError",
    "ThresholdFile",
    "BarResult",
    "load_thresholds",
    "check_bars",
    "format_check",
    "bar_text",
    "run_value",
    "stale_reason",
]

Aggregate = Literal["mean", "worst"]
KNOWN_METRICS = (*METRICS, *COST_METRICS)
_STRICT = ConfigDict(strict=True, extra="forbid")


class CheckFileError(UsageError):
    """A malformed threshold file; one line per problem, each with the file and YAML path."""

    def __init__(self, file: str | Path, problems: list[str]):
        self.problems = list(problems)
        super().__init__("\n".join(f"{file}: {p}" for p in self.problems))


class Limit(BaseModel):
    """A metric's bar: the figure must be <= max and/or >= min."""

    model_config = _STRICT
    max: float | None = None
    min: float | None = None

    @model_validator(mode="after")
    def _some_limit(self) -> Limit:
        if self.max is None and self.min is None:
            raise ValueError("give max, min or both")
        if self.max is not None and self.min is not None and self.min > self.max:
            raise ValueError(f"min {self.min:g} is above max {self.max:g}")
        for v in (self.max, self.min):
            if v is not None and not math.isfinite(v):
                raise ValueError("limits must be finite numbers")
        return self


def _inline_limits(data: Any) -> Any:
    """Metric names sit beside the bar's own keys; gather them under `limits` (other unknown
    keys stay, for extra="forbid" to report)."""
    if not isinstance(data, dict):
        return data
    limits = {k: v for k, v in data.items() if k in KNOWN_METRICS}
    rest = {k: v for k, v in data.items() if k not in KNOWN_METRICS}
    return {**rest, "limits": limits}


def _some_metric(bar: Any) -> Any:
    if not bar.limits:
        raise ValueError("no metric: add one, e.g. chamfer: {max: 0.02}")
    return bar


class _Bars(BaseModel):
    """What every bar has: the scene, the seed aggregate, a note and its limits per metric."""

    model_config = _STRICT
    scene: str = "*"
    aggregate: Aggregate | None = None
    note: str | None = None
    limits: dict[str, Limit]

    _inline = model_validator(mode="before")(_inline_limits)
    _nonempty = model_validator(mode="after")(_some_metric)


class Bar(_Bars):
    variant: str = "*"


class RatioBar(_Bars):
    ratio: str  # "A / B": variant A's figure over variant B's

    @property
    def variants(self) -> tuple[str, str]:
        a, _, b = self.ratio.partition("/")
        return a.strip(), b.strip()


class HoldBar(BaseModel):
    """A stress axis's bar: `variant` holds `axis` at least to the level `to`."""

    model_config = _STRICT
    variant: str = "*"
    scene: str = "*"
    axis: str
    to: float | int | str | None
    note: str | None = None


class ThresholdFile(BaseModel):
    model_config = _STRICT
    matrix: str | None = None
    description: str | None = None
    provisional: bool = False  # bars not yet set from runs of the current code
    aggregate: Aggregate = "mean"
    bars: list[Bar] = []
    ratios: list[RatioBar] = []
    holds: list[HoldBar] = []


_KEYS = {
    (): list(ThresholdFile.model_fields),
    ("bars",): [k for k in Bar.model_fields if k != "limits"] + list(KNOWN_METRICS),
    ("ratios",): [k for k in RatioBar.model_fields if k != "limits"] + list(KNOWN_METRICS),
    ("limit",): list(Limit.model_fields),
    ("holds",): list(HoldBar.model_fields),
}


def _path(loc: Sequence[Any]) -> str:
    """A pydantic loc as a YAML path (`bars[0].chamfer.max`), the inner `limits` left out."""
    out = ""
    for part in loc:
        if part == "limits" or (isinstance(part, str) and part.startswith("function-")):
            continue
        out += f"[{part}]" if isinstance(part, int) else f".{part}" if out else str(part)
    return out or "(top level)"


def _format_errors(e: ValidationError) -> list[str]:
    """One line per pydantic error: the YAML path, the message, a did-you-mean for a key."""
    lines = []
    for err in e.errors():
        loc = [p for p in err["loc"] if p != "limits"]
        path = _path(loc)
        if err["type"] == "extra_forbidden":
            key = str(loc[-1])
            where = ("limit",) if len(loc) == 4 else tuple(str(p) for p in loc[:1] if len(loc) > 1)
            hint = did_you_mean(key, _KEYS.get(where, []))
            lines.append(f"{path}: unknown key {key!r}.{hint}")
        else:
            msg = err["msg"].removeprefix("Value error, ")
            lines.append(f"{path}: {msg}")
    return lines


def _names_problems(tf: ThresholdFile, plan: Plan) -> list[str]:
    """Variants, scenes and the matrix name against the plan (did-you-mean for a typo)."""
    m = plan.matrix
    ids = [v.id for v in m.variants]
    scenes = list(dict.fromkeys([s.name for s in m.scenes] + [s.key for s in m.scenes]))
    out = []
    if tf.matrix is not None and tf.matrix != m.name:
        out.append(f"matrix: the bars are for matrix {tf.matrix!r}, not {m.name!r}")

    def pattern(path: str, what: str, value: str, choices: list[str]) -> None:
        if not fnmatch.filter(choices, value):
            kind = "matches no" if any(c in value for c in "*?[") else "unknown"
            out.append(f"{path}: {kind} {what} {value!r}.{did_you_mean(value, choices)}")

    for i, b in enumerate(tf.bars):
        pattern(f"bars[{i}].variant", "variant", b.variant, ids)
        pattern(f"bars[{i}].scene", "scene", b.scene, scenes)
    for i, r in enumerate(tf.ratios):
        a, b = r.variants
        if not a or not b or "/" in b:
            out.append(f"ratios[{i}].ratio: {r.ratio!r}: write it as 'A / B' (two variant ids)")
            continue
        for v in (a, b):
            if v not in ids:
                out.append(f"ratios[{i}].ratio: unknown variant {v!r}.{did_you_mean(v, ids)}")
        pattern(f"ratios[{i}].scene", "scene", r.scene, scenes)
    axes = {a.name: a for a in m.stress}
    clean = [s.key for s in m.clean_scenes()] + [s.name for s in m.clean_scenes()]
    for i, h in enumerate(tf.holds):
        pattern(f"holds[{i}].variant", "variant", h.variant, ids)
        pattern(f"holds[{i}].scene", "scene", h.scene, list(dict.fromkeys(clean)))
        axis = axes.get(h.axis)
        if axis is None:
            names = list(axes) or ["(the matrix has no stress axes)"]
            out.append(
                f"holds[{i}].axis: unknown stress axis {h.axis!r}.{did_you_mean(h.axis, names)}"
            )
        elif h.to not in axis.levels[1:]:
            out.append(
                f"holds[{i}].to: {h.to!r} is not a stressed level of {h.axis} "
                f"({', '.join(map(str, axis.levels[1:]))})"
            )
    if not tf.bars and not tf.ratios and not tf.holds:
        out.append("bars: the file has no bar, no ratio and no hold")
    return out


def load_thresholds(path: str | Path, plan: Plan) -> ThresholdFile:
    """Read and validate a threshold file against the plan's matrix; CheckFileError (exit 2)
    lists every problem at once."""
    p = Path(path)
    try:
        data = yaml.safe_load(p.read_text())
    except OSError as e:
        raise UsageError(f"--check {path}: cannot read it ({e.strerror})") from e
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f" (line {mark.line + 1})" if mark is not None else ""
        raise CheckFileError(p, [f"not valid YAML{where}: {getattr(e, 'problem', e)}"]) from e
    if not isinstance(data, dict):
        raise CheckFileError(p, ["expected a mapping with `bars` and/or `ratios`"])
    try:
        tf = ThresholdFile.model_validate(data)
    except ValidationError as e:
        raise CheckFileError(p, _format_errors(e)) from e
    problems = _names_problems(tf, plan)
    if problems:
        raise CheckFileError(p, problems)
    return tf


def run_value(rec: RunRecord, name: str) -> float | None:
    """A finite metric (metrics.json) or cost figure of a run, else None."""
    v = (rec.cost if name in COST_METRICS else rec.metrics).get(name)
    ok = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
    return float(v) if ok else None


def stale_reason(rec: RunRecord, spec: RunSpec) -> str:
    """Why a stored row is not the planned run though their ids agree, or "". Rows made before
    the thread count joined the id share the id of a 1-thread run at any thread count."""
    want, got = spec.context.get("threads"), rec.env.get("threads")
    if want is not None and got is not None and want != got:
        return f"recorded at {got} torch threads, planned at {want}"
    return ""


def _run_problem(spec: RunSpec, rec: RunRecord | None) -> str:
    if rec is None:
        return f"seed {spec.seed}: not run"
    if rec.status != "ok":
        return f"seed {spec.seed}: {rec.status}" + (f" ({rec.reason})" if rec.reason else "")
    stale = stale_reason(rec, spec)
    return f"seed {spec.seed}: {stale}" if stale else ""


@dataclass(frozen=True)
class BarResult:
    """One limit of one bar on one (variant or ratio, scene): its figure and verdict."""

    where: str  # the YAML path of the bar, e.g. "bars[0]"
    subject: str  # a variant id, or "A / B"
    scene_key: str
    metric: str
    side: str  # "max" | "min"
    limit: float
    aggregate: str
    figure: float | None
    seeds: tuple[int, ...]  # the seeds the figure is over
    verdict: str  # pass | fail | not selected
    reason: str = ""  # a failure's cause
    note: str = ""
    levels: tuple[str, ...] = ()  # a hold bar's axis levels: figure and limit index them

    @property
    def margin(self) -> float | None:
        """Room left before the bar fails (negative: by how much it failed)."""
        if self.figure is None:
            return None
        return self.limit - self.figure if self.side == "max" else self.figure - self.limit


def _aggregate(values: list[float], how: str, side: str) -> float:
    if how == "mean":
        return sum(values) / len(values)
    return max(values) if side == "max" else min(values)  # the worst seed for this side


def _judge(
    base: dict[str, Any], figure: float | None, seeds: Sequence[int], problems: list[str]
) -> BarResult:
    fails = list(problems)
    if figure is None and not fails:
        fails = ["no run to measure"]
    if not fails:
        within = figure <= base["limit"] if base["side"] == "max" else figure >= base["limit"]
        if not within:
            fails = [f"{base['metric']} beyond the bar"]
    verdict = "fail" if fails else "pass"
    return BarResult(**base, figure=figure, seeds=tuple(seeds), verdict=verdict,
                     reason="; ".join(fails))  # fmt: skip


def _groups(plan: Plan, variant: str, scene: str) -> list[tuple[str, str, list[RunSpec]]]:
    """[(variant id, scene key, selected specs)] that a bar's patterns cover, in matrix order."""
    out = []
    for s in plan.matrix.scenes:
        if not (fnmatch.fnmatchcase(s.name, scene) or fnmatch.fnmatchcase(s.key, scene)):
            continue
        for v in plan.matrix.variants:
            if fnmatch.fnmatchcase(v.id, variant):
                specs = [r for r in plan.selected if r.variant == v.id and r.scene_key == s.key]
                out.append((v.id, s.key, specs))
    return out


def _limits(where: str, bar: Bar | RatioBar, default: str) -> list[dict[str, Any]]:
    """One entry per (metric, side) of a bar, with the bar's aggregate and note."""
    out = []
    for metric, lim in bar.limits.items():
        for side in ("max", "min"):
            value = getattr(lim, side)
            if value is not None:
                out.append({
                    "where": where, "metric": metric, "side": side, "limit": value,
                    "aggregate": bar.aggregate or default, "note": bar.note or "",
                })  # fmt: skip
    return out


def _values(
    specs: Sequence[RunSpec], records: Mapping[str, RunRecord], metric: str
) -> tuple[dict[int, float], list[str]]:
    """{seed: figure} of the ok runs, and one problem per run that is missing or not ok."""
    values, problems = {}, []
    for spec in specs:
        rec = records.get(spec.run_id)
        problem = _run_problem(spec, rec)
        v = None if problem else run_value(rec, metric)
        if problem:
            problems.append(problem)
        elif v is None:
            problems.append(f"seed {spec.seed}: no finite {metric}")
        else:
            values[spec.seed] = v
    return values, problems


def _not_selected(base: dict[str, Any]) -> BarResult:
    why = "none of its runs is in the selection (--only/--scenes/--seeds)"
    return BarResult(**base, figure=None, seeds=(), verdict="not selected", reason=why)


def _variant_bar(base: dict[str, Any], specs: list[RunSpec], records) -> BarResult:
    if not specs:
        return _not_selected(base)
    values, problems = _values(specs, records, base["metric"])
    seeds = sorted(values)
    figure = (
        _aggregate([values[s] for s in seeds], base["aggregate"], base["side"]) if seeds else None
    )
    return _judge(base, figure, seeds, problems)


def _ratio_bar(base: dict[str, Any], specs_a: list[RunSpec], specs_b: list[RunSpec], records):
    """mean: mean(A) / mean(B) over the seeds where both are ok; worst: the worst A_s / B_s."""
    if not specs_a or not specs_b:
        return _not_selected(base)
    va, problems_a = _values(specs_a, records, base["metric"])
    vb, problems_b = _values(specs_b, records, base["metric"])
    problems = problems_a + problems_b
    seeds = sorted(va.keys() & vb.keys())
    if any(vb[s] == 0 for s in seeds):
        return _judge(base, None, seeds, [*problems, "the denominator is 0: no ratio"])
    if not seeds:
        return _judge(base, None, seeds, problems)
    if base["aggregate"] == "mean":
        figure = sum(va[s] for s in seeds) / sum(vb[s] for s in seeds)
    else:
        figure = _aggregate([va[s] / vb[s] for s in seeds], "worst", base["side"])
    return _judge(base, figure, seeds, problems)


def check_bars(tf: ThresholdFile, plan: Plan, records: Mapping[str, RunRecord]) -> list[BarResult]:
    """Every limit of every bar on every (variant, scene) it covers, in file order. A bar on
    runs outside the selection (--only/--scenes/--seeds) is "not selected", not a failure."""
    out: list[BarResult] = []
    for i, bar in enumerate(tf.bars):
        for vid, scene, specs in _groups(plan, bar.variant, bar.scene):
            for lim in _limits(f"bars[{i}]", bar, tf.aggregate):
                base = {**lim, "subject": vid, "scene_key": scene}
                out.append(_variant_bar(base, specs, records))
    for i, rb in enumerate(tf.ratios):
        a, b = rb.variants
        for _, scene, specs_a in _groups(plan, a, rb.scene):
            specs_b = next(sp for _, _, sp in _groups(plan, b, scene))
            for lim in _limits(f"ratios[{i}]", rb, tf.aggregate):
                base = {**lim, "subject": f"{a} / {b}", "scene_key": scene}
                out.append(_ratio_bar(base, specs_a, specs_b, records))
    return out + (_hold_bars(tf, plan, records) if tf.holds else [])


def _hold_bars(tf: ThresholdFile, plan: Plan, records: Mapping[str, RunRecord]) -> list[BarResult]:
    """Each hold bar on each clean scene and variant it covers: the figure is the index of the
    last level held (the breaking level's minus one), the limit the index of `to`."""
    from ablations.report.stress import analyse, format_level, run_results

    m = plan.matrix
    found = analyse(run_results(plan.selected, records), m)
    out = []
    for i, h in enumerate(tf.holds):
        for a in found:
            covered = fnmatch.fnmatchcase(a.variant, h.variant) and (
                fnmatch.fnmatchcase(a.scene.name, h.scene)
                or fnmatch.fnmatchcase(a.scene.key, h.scene)
            )
            if not covered or a.axis.name != h.axis:
                continue
            want = a.axis.levels.index(h.to)
            names = tuple(format_level(a.axis, j) for j in range(len(a.axis.levels)))
            b = a.breaking
            held = b.last_run if b.index is None else b.index - 1
            base = {
                "where": f"holds[{i}]", "subject": a.variant, "scene_key": a.scene.key,
                "metric": f"holds {h.axis}", "side": "min", "limit": float(want),
                "aggregate": "breaking point", "note": h.note or "", "levels": names,
            }  # fmt: skip
            if b.seeds == 0:
                out.append(_not_selected(base))
                continue
            if b.index == 0:  # no clean figure to hold against
                out.append(BarResult(**base, figure=None, seeds=(), verdict="fail",
                                     reason="no clean run ok"))  # fmt: skip
                continue
            seeds = tuple(sorted(a.levels[0].runs))
            reason = ""
            if held < want:
                reason = (f"breaks at {names[b.index]}" if b.index is not None
                          else f"levels beyond {names[held]} not run")  # fmt: skip
            out.append(BarResult(**base, figure=float(held), seeds=seeds,
                                 verdict="fail" if reason else "pass", reason=reason))  # fmt: skip
    return out


def _fmt(metric: str, v: float | None, ratio: bool = False, levels: tuple[str, ...] = ()) -> str:
    if v is None:
        return "—"
    if levels:
        return levels[int(v)]
    if ratio:
        return f"{v:.4f}"
    fmt = metric_info(metric).fmt
    return format(v, fmt if not fmt.endswith("g") else ".4g")


def bar_text(r: BarResult) -> str:
    """The bar as a phrase: `NG+P chamfer on sphere ≤ 0.0200 (mean)`."""
    ratio = "/" in r.subject
    if r.levels:
        axis = r.metric.removeprefix("holds ")
        return f"{r.subject} on {r.scene_key} holds {axis} to {r.levels[int(r.limit)]} or beyond"
    op = "≤" if r.side == "max" else "≥"
    what = f"{r.subject} {r.metric}" + (" ratio" if ratio else "")
    return f"{what} on {r.scene_key} {op} {_fmt(r.metric, r.limit, ratio)} ({r.aggregate})"


def format_check(
    results: Sequence[BarResult], tf: ThresholdFile, path: str | Path, warnings: Sequence[str]
) -> str:
    """OUT/check.md: the counts, then one row per limit (failures first): the bar, the
    figure, pass/fail and the margin (room left; negative: by how much it failed)."""
    n = {v: sum(r.verdict == v for r in results) for v in ("fail", "pass", "not selected")}
    prov = " — **provisional bars**" if tf.provisional else ""
    lines = [
        "# Threshold check",
        "",
        f"File: `{path}`{prov}; {len(results)} limits: failed {n['fail']}, passed {n['pass']}, "
        f"not selected {n['not selected']}.",
        "Aggregate over seeds: `mean`, or `worst` (the worst seed in the bar's direction); a "
        "missing or not-ok run fails its bar. Margin: room left before the bar (negative: by "
        "how much it failed), absolute and relative to the bar.",
        "",
    ]
    if tf.description:
        lines[3:3] = [tf.description.strip(), ""]
    lines += ["| result | bar | figure | margin | seeds | why |", "|:---|:---|---:|---:|---:|:---|"]
    order = {"fail": 0, "pass": 1, "not selected": 2}
    for r in sorted(results, key=lambda r: order[r.verdict]):
        ratio = "/" in r.subject
        margin = None if r.levels else r.margin  # a level index has no meaningful margin
        if margin is None:
            m = "—"
        else:
            rel = f" ({margin / abs(r.limit) * 100:+.1f} %)" if r.limit else ""
            m = f"{'+' if margin >= 0 else '−'}{abs(margin):.3g}{rel}"
        why = "; ".join(x for x in (r.reason, r.note) if x)
        cells = [
            r.verdict.upper() if r.verdict == "fail" else r.verdict, bar_text(r),
            _fmt(r.metric, r.figure, ratio, r.levels), m, ",".join(map(str, r.seeds)) or "—", why,
        ]  # fmt: skip
        lines.append("| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |")
    if warnings:
        lines += ["", "## Warnings", ""] + [f"- {w}" for w in warnings]
    return "\n".join(lines) + "\n"
