"""The claims table: each claim of the two papers, as the paper states it, tested on the store.

A claim names a variant, its reference and a metric, and the sign of the per-seed relative
difference the paper claims, Δ_s = (v_s − r_s) / |r_s| · 100 % (ablations/report/paired.py,
seeds where both ran ok). Over the pairs of the scenes it is tested on, pooled:

    mean Δ ± t_{0.975, n−1} · s / √n      (a two-sided 95 % Student t interval, n pairs)

and the verdict (docs/ablations.md, "Claims"): the interval excludes 0 on the claimed side ->
*reproduced*; excludes 0 on the other side -> *contradicted*; else (or fewer than 2 pairs)
*inconclusive at this budget*. The same rule gives a verdict per scene. Claims about MegaSurf's
MVS module come from the committed output of `python -m bench prior_mvs` (OUT/bench/
prior_mvs*.json, one file per measurement), by the rules in `BENCH_RULES`. A verdict is computed
from the data every time; no text in this module says which way a claim went.
"""

from __future__ import annotations

import json
import math
from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from scipy import stats

from ablations.gates.check import stale_reason
from ablations.matrix.model import budget_id
from ablations.matrix.plan import Plan
from ablations.report.paired import pairs
from ablations.report.regime import PAPER_REGIMES, bench_regime, departures, tested_regime
from ablations.report.tables import Result
from ablations.store import RunRecord, Store
from eval.metadata import metric_info

__all__ = [
    "store_claim_rows",
    "claims_html",
    "Claim",
    "BenchClaim",
    "ClaimRow",
    "CLAIMS",
    "BENCH_CLAIMS",
    "claim_rows",
    "claims_markdown",
    "claims_page",
    "load_bench",
    "t_interval",
    "verdict",
    "BENCH_GLOB",
    "sign_changes",
]

REPRODUCED, CONTRADICTED, INCONCLUSIVE = "reproduced", "contradicted", "inconclusive at this budget"
NO_DATA = "no data"
BENCH_GLOB = "bench/prior_mvs*.json"  # under the output folder: `python -m bench prior_mvs` lines


@dataclass(frozen=True)
class Claim:
    """A paper's claim that `variant` differs from `reference` in `metric` with `sign`."""

    key: str
    paper: str
    where: str  # section / table / figure
    statement: str  # as the paper states it
    variant: str
    reference: str
    metric: str
    sign: int  # the claimed sign of Δ = (variant − reference) / |reference|
    scenes: tuple[str, ...] = ()  # the scene names it is tested on; () = every scene
    paper_figure: str = ""  # a figure the paper gives for it, with its data


NA, MS, BASE = "Neuralangelo", "MegaSurf", "Classical baseline"
CLAIMS: tuple[Claim, ...] = (
    Claim("numerical-gradients", NA, "Sec. 3.2; Sec. 4.1, Fig. 4",
          "analytic gradients of the hash encoding are local; numerical gradients spread the "
          "updates and give smooth surfaces where AG+P gives noisy ones",
          "AG+P", "NG+P", "chamfer", +1),
    Claim("numerical-gradients-f1", NA, "Sec. 4.2, Table 2",
          "analytical gradients generate noisy surfaces, resulting in lower F1 scores",
          "AG+P", "NG+P", "f1", -1),
    Claim("coarse-to-fine", NA, "Sec. 3.3; Sec. 4.1, Fig. 4",
          "progressive activation of the hash levels recovers detail that NG (all levels from "
          "the start) smooths away",
          "NG", "NG+P", "chamfer", +1),
    Claim("curvature-loss", NA, "Sec. 4.4, Fig. 7(a)",
          "without L_curv surfaces have undesirably sharp transitions; L_curv removes surface "
          "noise", "NG+P-curv", "NG+P", "normal_consistency", -1),
    Claim("curvature-warmup", NA, "Sec. 4.4 (topology warm-up), Fig. 7(b)",
          "L_curv at full weight from the start makes concave shapes hard to form; a linear "
          "warm-up helps particularly in concave regions",
          "NG+P-warmup", "NG+P", "chamfer", +1, scenes=("bowl",)),
    Claim("mvs-prior", MS, "Abstract; Sec. 4.2, Table 3",
          "integrating MVS priors overcomes the large geometric errors of the shape-radiance "
          "ambiguity: the best reconstruction accuracy", "MS", "NG+P", "overall50", -1,
          paper_figure="Overall50 MegaSurf / Bakedangelo: 0.1145 / 0.1221 = 0.94 (Artsci), "
          "0.0688 / 0.1004 = 0.69 (Polytech); UrbanScene3D against LiDAR, other data"),
    Claim("frozen-proposal", MS, "Sec. 4.3 (proposal net), Fig. 6",
          "freezing the proposal net after stage 1 somewhat alleviates the ambiguity, but the "
          "samples cannot focus around the real surface: over-smoothing",
          "MS-frozen", "MS", "chamfer", +1),
    Claim("nocc-accuracy", MS, "Sec. 4.3 (occupancy loss)",
          "when L_nocc is removed, the scene accuracy increases", "MS-nocc", "MS", "acc", -1),
    Claim("nocc-completeness", MS, "Sec. 4.3 (occupancy loss)",
          "when L_nocc is removed, the completeness decreases", "MS-nocc", "MS", "comp", +1),
    Claim("nocc", MS, "Sec. 3.3 (stage 2); Sec. 4.3, Fig. 6",
          "L_nocc keeps the prior learned by the proposal net from being destroyed; without it "
          "the scene has raised surfaces", "MS-nocc", "MS", "chamfer", +1),
    # a reviewer's first question of any neural method (docs/methods.md): the classical
    # pipeline on the same views; its time is in the cost table beside the core's
    Claim("core-vs-tsdf", BASE, "MVS + TSDF fusion on the same training views",
          "the neural core (NG+P) reconstructs better than MVS + TSDF fusion at this budget",
          "tsdf-light", "NG+P", "chamfer", +1),
    Claim("core-vs-tsdf-f1", BASE, "MVS + TSDF fusion on the same training views",
          "the neural core (NG+P) has a higher F-score than MVS + TSDF fusion at this budget",
          "tsdf-light", "NG+P", "f1", -1),
)  # fmt: skip


@dataclass(frozen=True)
class BenchClaim:
    key: str
    paper: str
    where: str
    statement: str
    rule: str  # BENCH_RULES key
    paper_figure: str


BENCH_CLAIMS: tuple[BenchClaim, ...] = (
    BenchClaim("mvs-comparable", MS, "Sec. 4.2, Table 1",
               "the lightweight MVS module's prior is comparable to ACMH's", "comparable",
               "Overall50 / Overall95 ours ÷ ACMH: 0.98 / 1.03 (Artsci), 1.18 / 1.16 "
               "(Polytech); UrbanScene3D, other data"),
    BenchClaim("mvs-speed", MS, "Abstract; Sec. 1; Sec. 4.2, Table 2; Sec. 4.4",
               "more than four times faster than ACMH when only the PatchMatch step is counted",
               "speed", "ACMH ÷ ours PatchMatch time: 5891 / 1133 = 5.2 (Residence), 5.4 "
               "(SciArt), 5.2 (PolyTech), 4.1 (Songshanhu); 738-3091 images, other data"),
)  # fmt: skip

# The paper calls its prior comparable to ACMH's up to its own largest gap: Polytech's
# Overall50, 0.1222 / 0.1032 = 1.184 (Table 1).
COMPARABLE_RATIO = 0.1222 / 0.1032
SPEEDUP = 4.0
BENCH_RULES = {
    "comparable": (
        "light's Overall50 and Overall95 over the heavy baseline's (with its fusion step, as "
        f"ACMH's prior has) at most {COMPARABLE_RATIO:.3f} (the paper's own largest gap) in every "
        "measurement -> reproduced; above it in every measurement -> contradicted; else "
        "inconclusive"
    ),
    "speed": (
        f"the heavy baseline's PatchMatch seconds over light's above {SPEEDUP:g} in every "
        "measurement -> reproduced; below it in every one -> contradicted; else inconclusive "
        "(a timing ratio measured side by side in one process has no seed spread)"
    ),
}
BENCH_COMMAND = (
    "python -m bench prior_mvs --threads 2 | tail -n 1 > OUT/bench/prior_mvs-<date>.json"
)


@dataclass(frozen=True)
class Interval:
    n: int
    mean: float | None
    lo: float | None
    hi: float | None


@dataclass(frozen=True)
class ClaimRow:
    key: str
    paper: str
    where: str
    statement: str
    claimed: str  # what the claim says in the project's terms
    tested_on: tuple[str, ...]  # scene keys with pairs (or the bench scenes)
    interval: Interval | None  # pooled Δ in percent (None for a bench claim)
    verdict: str
    per_scene: tuple[tuple[str, Interval, str], ...]  # (scene key, Δ, verdict)
    ours: str  # our figure beside the paper's
    paper_figure: str
    budget: str
    note: str = ""
    steps: int | None = None  # the budget of a `budgets` matrix this row is tested at
    paper_regime: str = ""  # the conditions the paper claims it in (ablations/report/regime.py)
    tested_regime: str = ""  # the conditions of the runs it is tested on here
    outside: str = ""  # where the second leaves the first, in words ("" when it does not)


def t_interval(values: Sequence[float], level: float = 0.95) -> Interval:
    """Mean and the two-sided Student t interval; lo = hi = None with fewer than 2 values."""
    n = len(values)
    if n == 0:
        return Interval(0, None, None, None)
    mean = sum(values) / n
    if n < 2:
        return Interval(1, mean, None, None)
    sd = math.sqrt(sum((v - mean) ** 2 for v in values) / (n - 1))
    half = float(stats.t.ppf(0.5 + level / 2, n - 1)) * sd / math.sqrt(n)
    return Interval(n, mean, mean - half, mean + half)


def verdict(iv: Interval, sign: int) -> str:
    """The rule of the module docstring."""
    if iv.n == 0:
        return NO_DATA
    if iv.lo is None or iv.hi is None:
        return INCONCLUSIVE
    if iv.lo > 0 or iv.hi < 0:
        return REPRODUCED if (iv.lo > 0) == (sign > 0) else CONTRADICTED
    return INCONCLUSIVE


def _results(plan: Plan, records: Mapping[str, RunRecord]) -> list[Result]:
    out = []
    for spec in plan.runs:
        rec = records.get(spec.run_id)
        if rec is not None and not stale_reason(rec, spec):
            out.append(Result(spec.variant, spec.scene_key, spec.seed, rec.status, rec.metrics,
                              rec.cost))  # fmt: skip
    return out


def _deltas(results: list[Result], c: Claim, scene_key: str) -> list[float]:
    ps = pairs(results, c.variant, c.reference, scene_key, c.metric)
    return [(v - r) / abs(r) * 100.0 for _, v, r in ps if r != 0]


def _budget(plan: Plan, c: Claim, scene_keys: Sequence[str], n_seeds: int) -> str:
    specs = [s for s in plan.runs if s.variant in (c.variant, c.reference)]
    specs = [s for s in specs if s.scene_key in scene_keys]
    steps = sorted({(s.config.get("train") or {}).get("steps") for s in specs} - {None})
    rays = sorted({(s.config.get("train") or {}).get("rays_per_batch") for s in specs} - {None})
    sizes = sorted({
        f"{s.scene_overrides['image.width']}×{s.scene_overrides['image.height']}"
        if "image.width" in s.scene_overrides and "image.height" in s.scene_overrides
        else "the scenes' own image size" for s in specs
    })  # fmt: skip
    text = f"{'/'.join(map(str, steps)) or '?'} steps × {'/'.join(map(str, rays)) or '?'} rays"
    return f"{text}, {', '.join(sizes)}, {n_seeds} seeds"


def _claimed(c: Claim) -> str:
    info = metric_info(c.metric)
    better = (c.sign > 0) != info.higher_is_better  # the variant's change is a worsening?
    word = "worse" if better else "better"
    return (
        f"{c.variant} {word} than {c.reference} in {info.label} (Δ {'>' if c.sign > 0 else '<'} 0)"
    )


def _claim_row(
    plan: Plan, results: list[Result], c: Claim, elsewhere: Mapping[str, int]
) -> ClaimRow:
    ids = {v.id for v in plan.matrix.variants}
    scenes = [s for s in plan.matrix.scenes if not c.scenes or s.name in c.scenes]
    base = dict(key=c.key, paper=c.paper, where=c.where, statement=c.statement,
                claimed=_claimed(c), paper_figure=c.paper_figure)  # fmt: skip
    missing = [v for v in (c.variant, c.reference) if v not in ids]
    if missing or not scenes:
        why = f"{' and '.join(missing)} not in this matrix" if missing else "no such scene here"
        return ClaimRow(**base, tested_on=(), interval=None, verdict=NO_DATA, per_scene=(),
                        ours="", budget="", note=why)  # fmt: skip
    per_scene, pooled = [], []
    for s in scenes:
        d = _deltas(results, c, s.key)
        if d:
            iv = t_interval(d)
            per_scene.append((s.key, iv, verdict(iv, c.sign)))
            pooled += d
    iv = t_interval(pooled)
    tested = tuple(k for k, _, _ in per_scene)
    seeds = max((x.n for _, x, _ in per_scene), default=0)
    ours = "" if iv.mean is None else f"{c.variant} / {c.reference}: {1 + iv.mean / 100:.3f}"
    note = "" if pooled else f"no seed where both {c.variant} and {c.reference} ran ok"
    other = {v: elsewhere.get(v, 0) for v in (c.variant, c.reference) if elsewhere.get(v)}
    if not pooled and other:
        rows = ", ".join(f"{n} of {v}" for v, n in other.items())
        note += (f"; the store has rows ({rows}) under other run ids: made with other code "
                 "defaults, thread counts or prior versions, they are not these runs")  # fmt: skip
    budget = _budget(plan, c, tested, seeds) if tested else ""
    return ClaimRow(**base, tested_on=tested, interval=iv, verdict=verdict(iv, c.sign),
                    per_scene=tuple(per_scene), ours=ours, budget=budget, note=note,
                    **_regime(plan, c, tested))  # fmt: skip


def _regime(plan: Plan, c: Claim, scene_keys: Sequence[str]) -> dict[str, str]:
    """The paper's regime, the tested one and where they part (empty when nothing was tested)."""
    paper = PAPER_REGIMES.get(c.paper)
    out = {"paper_regime": paper.text() if paper else ""}
    if not scene_keys:
        return out
    specs = [s for s in plan.runs if s.variant in (c.variant, c.reference)]
    specs = [s for s in specs if s.scene_key in scene_keys]
    scenes = [e for e in plan.matrix.scenes if e.key in scene_keys]
    tested = tested_regime(specs, scenes)
    out["tested_regime"] = tested.text(paper)
    out["outside"] = departures(paper, tested) if paper else ""
    return out


def load_bench(out_dir: str | Path) -> list[dict[str, Any]]:
    """The committed `python -m bench prior_mvs` figures under OUT/bench (one JSON object per
    file, the bench's last output line), sorted by file name."""
    files = sorted(Path(out_dir).glob(BENCH_GLOB))
    return [json.loads(p.read_text()) | {"_file": p.name} for p in files]


def _ratio(figs: Mapping[str, Any], row: str, key: str, over: str) -> float | None:
    rows = figs.get("rows") or {}
    a, b = (rows.get(row) or {}).get(key), (rows.get(over) or {}).get(key)
    ok = all(isinstance(x, (int, float)) and math.isfinite(x) for x in (a, b))
    return a / b if ok and b else None


def _bench_row(c: BenchClaim, bench: list[dict[str, Any]]) -> ClaimRow:
    base = dict(key=c.key, paper=c.paper, where=c.where, statement=c.statement,
                paper_figure=c.paper_figure, interval=None, per_scene=())  # fmt: skip
    if c.rule == "speed":
        claimed = f"heavy ÷ light PatchMatch time > {SPEEDUP:g}"
        values = [_ratio(f, "full", "patchmatch_s", "light") for f in bench]
        values = [v for v in values if v is not None]
        holds = [v > SPEEDUP for v in values]
        ours = ", ".join(f"{v:.2f}" for v in values)
    else:  # Table 1 compares with ACMH's prior, which comes out of its fusion step
        claimed = f"light ÷ heavy (fused) Overall50 and Overall95 ≤ {COMPARABLE_RATIO:.3f}"
        values = [
            (
                _ratio(f, "light", "overall50", "full_fused"),
                _ratio(f, "light", "overall95", "full_fused"),
            )
            for f in bench
        ]
        values = [v for v in values if None not in v]
        holds = [a <= COMPARABLE_RATIO and b <= COMPARABLE_RATIO for a, b in values]
        ours = ", ".join(f"{a:.3f} / {b:.3f}" for a, b in values)
    if not values:
        return ClaimRow(**base, claimed=claimed, tested_on=(), verdict=NO_DATA, ours="",
                        budget="", note=f"no bench figures: {BENCH_COMMAND}")  # fmt: skip
    v = REPRODUCED if all(holds) else CONTRADICTED if not any(holds) else INCONCLUSIVE
    scenes = tuple(sorted({str(f.get("scene")) for f in bench}))
    budget = "; ".join(
        f"{f.get('views')} views, {f.get('sweeps')} sweeps, {f.get('threads')} threads "
        f"({f['_file']})" for f in bench
    )  # fmt: skip
    paper = PAPER_REGIMES[c.paper]
    tested = bench_regime(bench)
    where = (f"{'/'.join(tested.kinds) or '?'} scenes, "
             f"{'/'.join(map(str, tested.views)) or '?'} views")  # fmt: skip
    return ClaimRow(**base, claimed=claimed, tested_on=scenes, verdict=v, ours=ours,
                    budget=budget, note=BENCH_RULES[c.rule], paper_regime=paper.text(),
                    tested_regime=where, outside=departures(paper, tested))  # fmt: skip


def claim_rows(
    plan: Plan,
    records: Mapping[str, RunRecord],
    bench: Sequence[Mapping[str, Any]] = (),
    elsewhere: Mapping[str, int] | None = None,
) -> list[ClaimRow]:
    """One row per claim: the matrix's claims from the store's runs of the plan, then the
    bench's. `elsewhere`: per variant, the store's rows that are not runs of the plan."""
    results = _results(plan, records)
    budgets = plan.matrix.budgets
    if not budgets:
        rows = [_claim_row(plan, results, c, elsewhere or {}) for c in CLAIMS]
    else:  # one row per claim and budget, both variants at that budget
        rows = [_at_budget(plan, results, c, b, elsewhere or {}) for c in CLAIMS for b in budgets]
    return rows + [_bench_row(c, list(bench)) for c in BENCH_CLAIMS]


def _at_budget(
    plan: Plan, results: list[Result], c: Claim, steps: int, elsewhere: Mapping[str, int]
) -> ClaimRow:
    """A claim tested on its variants' runs at one budget (`NG+P@6000`)."""
    ids = {v.id for v in plan.matrix.variants}

    def at(vid: str) -> str:
        return budget_id(vid, steps) if budget_id(vid, steps) in ids else vid

    row = _claim_row(plan, results, replace(c, variant=at(c.variant), reference=at(c.reference)),
                     elsewhere)  # fmt: skip
    return replace(row, claimed=_claimed(c), steps=steps)


def sign_changes(rows: Sequence[ClaimRow]) -> dict[str, str]:
    """Per claim tested at several budgets: where its pooled mean Δ changes sign, in words."""
    out: dict[str, str] = {}
    by_key: dict[str, list[ClaimRow]] = {}
    for r in rows:
        if r.steps is not None and r.interval is not None and r.interval.mean is not None:
            by_key.setdefault(r.key, []).append(r)
    for key, rs in by_key.items():
        rs.sort(key=lambda r: r.steps)
        flips = [
            f"between {a.steps:,} and {b.steps:,} steps"
            for a, b in zip(rs, rs[1:])
            if (a.interval.mean > 0) != (b.interval.mean > 0)
        ]
        if flips:
            out[key] = "the mean Δ changes sign " + "; ".join(flips)
    return out


def _key_cell(r: ClaimRow) -> str:
    return f"**{r.key}**" + (f" @ {r.steps:,} steps" if r.steps is not None else "")


def _outside_cell(r: ClaimRow) -> str:
    """The table's regime cell: where the test leaves the paper's regime."""
    if not r.tested_regime or not r.paper_regime:
        return "—"
    return r.outside or "no: in the paper's regime"


def _iv_text(iv: Interval | None) -> str:
    if iv is None or iv.mean is None:
        return "—"
    if iv.lo is None:
        return f"{iv.mean:+.1f} % (1 pair)"
    return f"{iv.mean:+.1f} % [{iv.lo:+.1f}, {iv.hi:+.1f}] ({iv.n})"


RULE = (
    "Δ = (variant − reference) / |reference| per seed, over the seeds where both ran ok, the "
    "claim's scenes pooled; [lo, hi] = a two-sided 95 % Student t interval of the mean Δ, (n) "
    "its pairs. Verdict: the interval excludes 0 on the claimed side → reproduced; on the other "
    "side → contradicted; else (or under 2 pairs) inconclusive at this budget. The same rule per "
    "scene. The papers' figures come from other data (DTU, Tanks and Temples, UrbanScene3D): "
    "they sit beside ours, not against them."
)


def claims_markdown(rows: Sequence[ClaimRow], title: str = "Claims of the papers") -> str:
    """A table with one row per claim, then each claim's statement, figures and budget (for
    OUT/claims.md and the HTML report)."""
    lines = [f"## {title}", "", RULE, ""]
    lines += ["| claim | paper, where | tested as | Δ [95 % CI] (pairs) | verdict | per scene "
              "| outside the paper's regime |"]  # fmt: skip
    lines += ["|:---|:---|:---|---:|:---|:---|:---|"]
    for r in rows:
        per = "; ".join(f"{k}: {_iv_text(iv)} {v.split()[0]}" for k, iv, v in r.per_scene)
        cells = [_key_cell(r), f"{r.paper}, {r.where}", r.claimed, _iv_text(r.interval),
                 f"**{r.verdict}**", per or "—", _outside_cell(r)]  # fmt: skip
        lines.append("| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |")
    flips = sign_changes(rows)
    if flips:
        lines += ["", "Where a claim's mean Δ changes sign with the budget:", ""]
        lines += [f"- **{k}**: {v}." for k, v in flips.items()]
    lines += ["", "### The claims", ""]
    for r in rows:
        lines.append(f"- **{r.key}** ({r.paper}, {r.where}) states: {r.statement}.")
        facts = [
            ("tested on", ", ".join(r.tested_on)), ("ours", r.ours),
            ("the paper's figure", r.paper_figure), ("budget", r.budget),
            ("the paper's regime", r.paper_regime), ("tested in", r.tested_regime),
            ("outside the paper's regime", r.outside), ("note", r.note),
        ]  # fmt: skip
        lines += [f"  {k.capitalize()}: {v}." for k, v in facts if v]
    return "\n".join(lines) + "\n"


def store_claim_rows(plan: Plan, store: Store, out_dir: str | Path) -> list[ClaimRow] | None:
    """The claim rows of this output folder (the store's runs and OUT/bench's figures), or None
    when the matrix has no claim's pair of variants."""
    ids = {v.id for v in plan.matrix.variants} | {v.written_id for v in plan.matrix.variants}
    if not any(c.variant in ids and c.reference in ids for c in CLAIMS):
        return None
    every = store.runs()
    records = store.planned(plan.runs)
    shown = {r.id for r in records.values()}
    elsewhere = Counter(r.variant for k, r in every.items() if k not in shown)
    return claim_rows(plan, records, load_bench(out_dir), elsewhere)


def claims_page(plan: Plan, store: Store, out_dir: str | Path) -> str | None:
    """claims.md for this output folder, or None when the matrix has no claim's pair."""
    rows = store_claim_rows(plan, store, out_dir)
    return (
        None if rows is None else claims_markdown(rows, f"Claims of the papers: {plan.matrix.name}")
    )


def claims_html(rows: Sequence[ClaimRow]) -> list[str]:
    """The claims as an HTML section of index.html (the same rows as claims.md)."""
    import html

    e = html.escape
    out = ['<section id="claims"><h2>Claims of the papers</h2>', f"<p>{e(RULE)}</p>"]
    out += ['<div class="scroll"><table><thead><tr>']
    head = ("claim", "paper, where", "tested as", "Δ [95 % CI] (pairs)", "verdict", "per scene",
            "outside the paper's regime")  # fmt: skip
    out += [f"<th>{h}</th>" for h in head] + ["</tr></thead><tbody>"]
    for r in rows:
        per = "; ".join(f"{k}: {_iv_text(iv)} {v.split()[0]}" for k, iv, v in r.per_scene)
        key = r.key + (f" @ {r.steps:,} steps" if r.steps is not None else "")
        cells = (key, f"{r.paper}, {r.where}", r.claimed, _iv_text(r.interval), r.verdict,
                 per or "—", _outside_cell(r))  # fmt: skip
        out.append("<tr>" + "".join(f"<td>{e(c)}</td>" for c in cells) + "</tr>")
    out += ["</tbody></table></div>", "<ul>"]
    for r in rows:
        facts = [("ours", r.ours), ("the paper's figure", r.paper_figure), ("budget", r.budget),
                 ("the paper's regime", r.paper_regime), ("tested in", r.tested_regime),
                 ("note", r.note)]  # fmt: skip
        extra = "".join(f" {k.capitalize()}: {e(v)}." for k, v in facts if v)
        out.append(
            f"<li><b>{e(r.key)}</b> ({e(r.paper)}, {e(r.where)}): {e(r.statement)}.{extra}</li>"
        )
    return out + ["</ul></section>"]
