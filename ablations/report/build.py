"""The report, rebuilt from the output folder alone (store + run folders): tables (Markdown,
LaTeX, CSV), charts, error pictures, mesh previews for the 3-D viewer, index.md and index.html
(ablations/report/html.py: a summary per scene first, then the details and the provenance)."""

from __future__ import annotations

import datetime as dt
from collections import Counter
from collections.abc import Callable
from pathlib import Path

from ablations.gates.bars import saturation_warnings
from ablations.matrix.model import SceneEntry, TableSpec
from ablations.matrix.plan import IMPLEMENTATION, Plan
from ablations.report.budget_chart import budget_chart
from ablations.report.capacity import capacity_blocks, capacity_csv, capacity_note
from ablations.report.charts import Chart
from ablations.report.claims import claims_html, claims_markdown, store_claim_rows
from ablations.report.curves import DEFAULT_QUANTILES, time_to_blocks, time_to_csv
from ablations.report.html import (
    Image,
    Page,
    PictureCard,
    SceneSection,
    TablePage,
    to_index_html,
    to_index_markdown,
)
from ablations.report.paired import PAIRED_NOTE, paired_blocks
from ablations.report.part_tables import part_blocks, parts_csv
from ablations.report.summary import scene_summary
from ablations.report.tables import (
    Result,
    build_blocks,
    metric_value,
    to_csv,
    to_latex,
    to_markdown,
)
from ablations.report.timing import timing_load
from ablations.run.trainer import RunSpec
from ablations.store import RunRecord, Store
from eval.metadata import metric_info

__all__ = ["build_report", "representative", "write_atomic", "INDEX_HTML", "INDEX_MD"]

INDEX_HTML = "index.html"
INDEX_MD = "index.md"
CLAIMS_MD = "claims.md"
GT_DIR = "gt"

Say = Callable[[str], None]

VERDICT_RULE = (
    "Per scene, the variants ranked by the charts' metric: mean ± sample std over the seeds that "
    "ran ok; Δ against the reference; verdict: better or worse when the two mean ± std "
    "intervals do not overlap (|m − r| > s + q), else within seed spread (one seed: no spread "
    "to compare with). The pictures show the median seed (by the same metric)."
)
TIME_TO_NOTE = (
    "Seconds of training until a run's chamfer curve first reaches the target (the first "
    "recorded point at or below it): the median over seeds, with unreached seeds counted as "
    "never, [fastest–slowest seed that reached it], and how many seeds reached it when not all. "
    "— names why the median seed did not: diverged, failed, or not reached within its training. "
    f"Targets: the matrix's `time_to`, else the reference's chamfer at the end of its curve "
    f"over its seeds at quantiles {', '.join(f'{q:g}' for q in DEFAULT_QUANTILES)} (worst, "
    "median, best seed): the curve's own definition (a coarser mesh and a GT subsample), which "
    "sits above the final chamfer of the tables."
)


def write_atomic(path: Path, text: str) -> None:
    """Write via a temporary name and rename, so a reader never sees half a file."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text)
    tmp.replace(path)


def _note(plan: Plan, spec: TableSpec) -> str:
    what = "cost figures" if spec.kind == "cost" else "metrics"
    delta = f"Δ: relative to {plan.matrix.reference}. " if spec.delta else ""
    return (
        f"Rows: variants; columns: {what}, mean ± std over seeds (only runs with status ok; ± "
        "shown with ≥ 2 seeds; all scenes: mean of per-scene means ± mean of per-scene stds). "
        f"Best in bold (↑ higher is better, ↓ lower). {delta}"
        "fail: runs not ok / runs recorded."
    )


def _table_page(
    out_dir: Path, name: str, note: str, blocks: list, csv_text: str, tex_title: str
) -> TablePage:
    """Write tables/NAME.{md,tex,csv} and return the page's entry for them."""
    md = to_markdown(blocks, f"Table: {name}", note)
    files = tuple(f"tables/{name}.{ext}" for ext in ("md", "tex", "csv"))
    write_atomic(out_dir / files[0], md)
    write_atomic(out_dir / files[1], to_latex(blocks, tex_title))
    write_atomic(out_dir / files[2], csv_text)
    return TablePage(name, note, tuple(blocks), md, files)


def _tables(plan: Plan, results: list[Result], out_dir: Path) -> list[TablePage]:
    m = plan.matrix
    pages = []
    for spec in m.tables:
        if spec.kind == "capacity":  # the smallest model within a tolerance of the best
            blocks, note = capacity_blocks(results, m, spec), capacity_note(spec)
            csv_text = capacity_csv(results, m, spec)
        else:
            blocks, note = build_blocks(results, m, spec), _note(plan, spec)
            csv_text = to_csv(blocks)
        pages.append(
            _table_page(out_dir, spec.name, note, blocks, csv_text, f"{m.name}: {spec.name}")
        )
    blocks = time_to_blocks(results, m)
    if blocks:  # how long until a variant is as good as X
        pages.append(
            _table_page(
                out_dir, "time_to", TIME_TO_NOTE, blocks, time_to_csv(blocks),
                f"{m.name}: time to reach a chamfer",
            )
        )  # fmt: skip
    deltas = next((t.delta for t in m.tables if t.kind == "metrics" and t.delta), ())
    blocks = paired_blocks(results, m, deltas)
    if blocks:  # is a Δ the same sign seed by seed?
        pages.append(
            _table_page(
                out_dir, "paired", PAIRED_NOTE, blocks, to_csv(blocks), f"{m.name}: paired seeds"
            )
        )
    blocks = part_blocks(results, m)
    if blocks:  # synthetic scenes: which part carries the error
        note = (
            "Rows: variants; columns: the scene's parts (every CSG leaf primitive, named by its "
            "YAML path), mean ± std over seeds of runs with status ok. Best in bold."
        )
        pages.append(
            _table_page(out_dir, "parts", note, blocks, parts_csv(blocks), f"{m.name}: parts")
        )
    return pages


def _file(out_dir: Path, rec: RunRecord | None, name: str | None) -> Path | None:
    if rec is None or rec.run_dir is None or name is None:
        return None
    p = out_dir / rec.run_dir / name
    return p if p.is_file() else None


def _mesh(out_dir: Path, rec: RunRecord) -> Path | None:
    """The run's mesh path (it may be gone, leaving its preview), or None if it has none."""
    if rec.run_dir is None or rec.mesh is None:
        return None
    return out_dir / rec.run_dir / rec.mesh


def representative(oks: list[RunRecord], metric: str) -> RunRecord | None:
    """The run a picture shows: the median seed by `metric` (the lower middle one for an even
    count, ties by seed; runs without the value last), so that one lucky or unlucky seed does
    not stand for the variant. None without runs."""
    info = metric_info(metric)

    def key(r: RunRecord) -> tuple:
        v = metric_value(r, metric)  # a RunRecord has the .metrics and .cost of a Result
        if v is None:
            return (1, 0.0, r.seed)
        return (0, -v if info.higher_is_better else v, r.seed)

    ranked = sorted(oks, key=key)
    return ranked[(len(ranked) - 1) // 2] if ranked else None


def _iso(t: float | None) -> str:
    if t is None:
        return "never"
    return dt.datetime.fromtimestamp(t, dt.timezone.utc).strftime("%Y-%m-%d %H:%M:%S UTC")


def _revisions(recs: list[RunRecord]) -> Counter:
    return Counter(
        f"{r.env.get('git_rev', 'unknown')}{' (dirty)' if r.env.get('git_dirty') else ''}"
        for r in recs
    )


def _provenance(plan: Plan, records: dict[str, RunRecord], store: Store) -> tuple:
    m = plan.matrix
    recs = list(records.values())
    warnings = saturation_warnings(plan, records)  # metrics at their bound: they show nothing
    revs = [f"{rev} ({n} run{'s' * (n != 1)})" for rev, n in sorted(_revisions(recs).items())]
    machines = sorted({f"{r.env.get('hostname', '?')} ({r.env.get('device', '?')})" for r in recs})
    load = timing_load(recs)
    return (
        ("matrix", f"{m.name} ({m.path.name}, sha256 {m.hash})"),
        ("runs", _run_counts(plan, recs)),
        ("git revision", ", ".join(revs) or "unknown"),
        (
            "date (last finished run)",
            _iso(max((r.finished or 0 for r in recs), default=None) or None),
        ),
        ("machines", ", ".join(machines) or "none"),
        *_implementations(plan, records),
        ("total wall time", f"{store.total_wall_s(m.name):.1f} s over all sessions"),
        ("timing conditions", load.provenance() if load else "no load averages recorded"),
        (
            "overrides for every variant (--set)",
            ", ".join(f"{k}={v}" for k, v in plan.sets.items()) or "none",
        ),
    ) + ((("warnings", "; ".join(warnings)),) if warnings else ())


def _implementations(plan: Plan, records: dict[str, RunRecord]) -> tuple:
    """A provenance row where some runs shown were recorded on the other implementation than the
    planned one (ablations/matrix/plan.py IMPLEMENTATION); none where all are the planned."""
    key, value = IMPLEMENTATION
    other = [s for s in plan.runs if s.run_id in records and records[s.run_id].id != s.run_id]
    if not other:
        return ()
    names = {True: "the compiled kernels", False: "the PyTorch paths"}
    counts = Counter(s.context.get(key) == value for s in other)
    parts = [f"{n} planned on {names[k]}, recorded on {names[not k]}" for k, n in counts.items()]
    return (("implementation", "; ".join(parts) + " (shown as recorded)"),)


def _run_counts(plan: Plan, recs: list[RunRecord]) -> str:
    counts = {
        st: sum(r.status == st for r in recs) for st in ("ok", "failed", "diverged", "timeout")
    }
    status = ", ".join(f"{k} {v}" for k, v in counts.items() if v) or "none"
    return f"{len(plan.runs)} planned; recorded: {status}; not run: {len(plan.runs) - len(recs)}"


def _first_screen(plan: Plan, records: dict[str, RunRecord]) -> tuple[str, ...]:
    """What a reader must know before any figure: how many runs, from which code, when."""
    recs = list(records.values())
    m = plan.matrix
    scenes = f"{len(m.scenes)} scene{'s' * (len(m.scenes) != 1)}"
    if m.stress:  # the stressed levels are scene entries of their own
        levels = sum(len(a.levels) - 1 for a in m.stress)
        n = len(m.clean_scenes())
        scenes = (f"{n} scene{'s' * (n != 1)} × (clean + {levels} stressed levels on "
                  f"{len(m.stress)} axes)")  # fmt: skip
    lines = [
        f"Matrix {m.name}: {len(m.variants)} variants × {scenes} × "
        f"{len(m.seeds)} seeds; runs {_run_counts(plan, recs)}.",
        f"Last run finished {_iso(max((r.finished or 0 for r in recs), default=None) or None)}.",
    ]
    revs = {r.env.get("git_rev", "unknown") for r in recs}
    dirty = sum(bool(r.env.get("git_dirty")) for r in recs)
    if len(revs) > 1 or dirty:
        lines.append(
            f"Note: the runs come from {len(revs)} git revision{'s' * (len(revs) != 1)}"
            f"{f', {dirty} of them with uncommitted changes' if dirty else ''}; a difference "
            "between variants may partly be a difference of code (see Provenance)."
        )
    if plan.sets:
        lines.append(
            "Overrides for every variant: " + ", ".join(f"{k}={v}" for k, v in plan.sets.items())
        )
    load = timing_load(recs)
    if load is not None and load.note():
        lines.append(load.note())
    masks = _mask_note(plan, records)
    return tuple(lines) + ((masks,) if masks else ())


def _mask_note(plan: Plan, records: dict[str, RunRecord]) -> str:
    """Which background setting the runs on datasets with masks used (metrics.json `masks`):
    'unused' is the papers' unmasked setting (the table and backdrop are reconstructed with the
    object), 'used' the masked one (loss.mask_weight > 0); "" when no such run is recorded."""
    parts = []
    for s in plan.matrix.scenes:
        if s.data is None:
            continue
        recs = [records.get(r.run_id) for r in plan.runs if r.scene_key == s.key]
        n = Counter(r.metrics.get("masks") for r in recs if r is not None)
        counts = [f"{k} ×{n[k]}" for k in ("unused", "used") if n[k]]
        if counts:
            parts.append(f"{s.label} {', '.join(counts)}")
    if not parts:
        return ""
    return (
        "Masks of the datasets' runs (used: loss.mask_weight > 0; unused: the unmasked setting, "
        "the background reconstructed with the object; docs/formats.md): " + "; ".join(parts)
    )


def _run_rows(plan: Plan, records: dict[str, RunRecord]) -> tuple[dict[str, str], ...]:
    rows = []
    for spec in plan.runs:
        rec = records.get(spec.run_id)
        rows.append({
            "variant": spec.variant, "scene": spec.scene_key, "seed": str(spec.seed),
            "status": rec.status if rec else "not run",
            "reason": (rec.reason[:120] if rec else ""),
            "wall": f"{rec.wall_s:.1f} s" if rec and rec.wall_s is not None else "",
            "link": f"{rec.run_dir}/" if rec and rec.run_dir and rec.status != "timeout" else "",
        })  # fmt: skip
    return tuple(rows)


def _result(spec: RunSpec, rec: RunRecord | None) -> Result:
    if rec is None:
        return Result(spec.variant, spec.scene_key, spec.seed, None, {}, {})
    return Result(spec.variant, spec.scene_key, spec.seed, rec.status, rec.metrics, rec.cost)


def _image(out_dir: Path, rel: str) -> Image:
    from PIL import Image as PILImage

    with PILImage.open(out_dir / rel) as im:
        return Image(rel, im.width, im.height)


def _pixel(scene: SceneEntry) -> float | None:
    """One image pixel's footprint at the cameras' distance from their target (scene units):
    2 d tan(fov / 2) / width, for a synthetic scene whose rig has a radius (or height) and a
    field of view; None for any other scene (a stub's, a real dataset's)."""
    import math

    if scene.data is not None:
        return None
    try:
        from synthetic.library import load_scene

        sc = load_scene(scene.name, scene.overrides)
    except (ImportError, ValueError, OSError):
        return None
    rig = sc.cameras
    d = getattr(rig, "radius", None) or getattr(rig, "height", None)
    fov = getattr(rig, "fov_deg", None)
    if not d or not fov:
        return None
    return 2.0 * d * math.tan(math.radians(fov) / 2.0) / sc.image.width


def build_report(plan: Plan, store: Store, out_dir: Path, say: Say | None = None) -> Path:
    """Write tables/, charts/, pictures/, previews, vendor/, index.md and index.html; return
    index.html's path. `say` gets one line per step (None: silent)."""
    from ablations.report.charts import make_charts
    from ablations.report.gallery import scene_pictures, viewer

    say = say or (lambda _msg: None)
    m = plan.matrix
    if m.stress:  # levels along stress axes: where each variant breaks (docs/stress.md)
        from ablations.report.stress_page import build_stress_report

        return build_stress_report(plan, store, out_dir, say)
    ids = [s.run_id for s in plan.runs]
    records = store.planned(plan.runs)
    results = [_result(s, records.get(s.run_id)) for s in plan.runs]
    say(f"tables from {len(records)} recorded runs of {len(plan.runs)}")
    tables = _tables(plan, results, out_dir)
    pixels = {s.key: _pixel(s) for s in m.scenes}
    say(f"charts: {len(m.scenes)} scenes")
    logs = [_file(out_dir, rec, rec.log if rec else None) for rec in map(records.get, ids)]
    charts = make_charts(list(zip(results, logs)), m, out_dir, pixels)
    time_blocks = {b.scope: b for b in time_to_blocks(results, m)}
    sections = []
    for s in m.scenes:
        say(f"error pictures and previews: {s.label}")
        cards, gt_card = scene_pictures(plan, records, out_dir, s, say)
        sections.append(
            SceneSection(
                s.key, s.label, scene_summary(results, m, s),
                _scene_charts(out_dir, charts, s.key),
                tuple(PictureCard(v, _image(out_dir, p), cap) for v, p, cap in cards),
                _image(out_dir, gt_card) if gt_card else None,
                time_blocks.get(s.key), pixels[s.key],
            )
        )  # fmt: skip
    say("claims of the papers")
    claim_rows = store_claim_rows(plan, store, out_dir)
    claims_md = (
        "" if claim_rows is None else claims_markdown(claim_rows, f"Claims of the papers: {m.name}")
    )
    budget_stem = budget_chart(claim_rows, out_dir) if claim_rows and m.budgets else None
    if budget_stem:  # the claims against the budget, after the table
        claims_md += f"\n![the claims' Δ against the budget]({budget_stem}.png)\n"
    say("3-D viewer: three.js and the run list")
    view = viewer(plan, records, out_dir)
    page = Page(
        title=f"Ablation report: {m.name}", description=m.description,
        first_screen=_first_screen(plan, records), provenance=_provenance(plan, records, store),
        verdict_rule=VERDICT_RULE, scenes=tuple(sections), tables=tuple(tables), viewer=view,
        runs=_run_rows(plan, records), time_to_note=TIME_TO_NOTE,
        claims_html=tuple(claims_html(claim_rows)) if claim_rows else (), claims_md=claims_md,
    )  # fmt: skip
    stems = [c.stem for c in charts] + ([budget_stem] if budget_stem else [])
    written = [f"{stem}.{ext}" for stem in stems for ext in ("png", "svg")]
    written += [c.image.path for sec in sections for c in sec.cards]
    written += [sec.gt_card.path for sec in sections if sec.gt_card]
    _prune(out_dir, ("charts", "pictures"), set(written))
    say("index.md, index.html")
    write_atomic(out_dir / INDEX_MD, to_index_markdown(page))
    write_atomic(out_dir / INDEX_HTML, to_index_html(page))
    if claims_md:
        write_atomic(out_dir / CLAIMS_MD, claims_md)
    return out_dir / INDEX_HTML


def _prune(out_dir: Path, folders: tuple[str, ...], keep: set[str]) -> None:
    """Delete the PNG/SVG files of the report's own folders that this build did not write (an
    earlier layout's, a scene or variant no longer in the matrix), so the folder is the report."""
    for folder in folders:
        for p in sorted((out_dir / folder).rglob("*")):
            if p.suffix in (".png", ".svg") and str(p.relative_to(out_dir)) not in keep:
                p.unlink()
        for d in sorted((out_dir / folder).glob("*/"), reverse=True):
            if d.is_dir() and not any(d.iterdir()):
                d.rmdir()


def _scene_charts(out_dir: Path, charts: list[Chart], key: str) -> tuple:
    return tuple((c, _image(out_dir, f"{c.stem}.png")) for c in charts if c.scene == key)
