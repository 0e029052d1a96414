"""The report, rebuilt from the output folder alone (store + run folders): tables (Markdown,
LaTeX, CSV), charts, pictures, index.md and index.html with the provenance."""

from __future__ import annotations

import datetime as dt
from collections import Counter
from pathlib import Path

from ablations.bars import saturation_warnings
from ablations.matrix import TableSpec
from ablations.plan import Plan
from ablations.report.claims import claims_page
from ablations.report.html import Page, TablePage, to_index_html, to_index_markdown
from ablations.report.paired import PAIRED_NOTE, paired_blocks
from ablations.report.parts import part_blocks, parts_csv
from ablations.report.tables import (
    Result,
    build_blocks,
    metric_value,
    to_csv,
    to_latex,
    to_markdown,
)
from ablations.store import RunRecord, Store
from ablations.trainer import RunSpec
from eval.metadata import metric_info

__all__ = ["build_report", "representative", "write_atomic", "INDEX_HTML", "INDEX_MD"]

INDEX_HTML = "index.html"
INDEX_MD = "index.md"
CLAIMS_MD = "claims.md"
GT_DIR = "gt"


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
        blocks = build_blocks(results, m, spec)
        note = _note(plan, spec)
        pages.append(
            _table_page(out_dir, spec.name, note, blocks, to_csv(blocks), f"{m.name}: {spec.name}")
        )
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


def _pictures(plan: Plan, records: dict[str, RunRecord], out_dir: Path) -> list[tuple[str, str]]:
    from ablations.report.pictures import preview_mesh, scene_picture

    out = []
    for s in plan.matrix.scenes:
        panels = []
        for v in plan.matrix.variants:
            runs = [r for r in plan.runs if r.variant == v.id and r.scene_key == s.key]
            oks = [records[r.run_id] for r in runs if r.run_id in records]
            rec = representative([r for r in oks if r.status == "ok"], plan.matrix.charts.metric)
            mesh = _mesh(out_dir, rec) if rec else None
            panels.append((f"{v.id} (seed {rec.seed})" if rec else v.id, preview_mesh(mesh)))
        gt = preview_mesh(out_dir / GT_DIR / f"{s.key}.ply")
        rel = f"pictures/{s.key}.png"
        if scene_picture(panels, gt, plan.matrix.pictures, out_dir / rel):
            out.append((s.label, rel))
    return out


def _iso(t: float | None) -> str:
    if t is None:
        return "never"
    return dt.datetime.fromtimestamp(t, dt.timezone.utc).strftime("%Y-%m-%d %H:%M:%S UTC")


def _provenance(plan: Plan, records: dict[str, RunRecord], store: Store) -> tuple:
    m = plan.matrix
    recs = list(records.values())
    warnings = saturation_warnings(plan, records)  # metrics at their bound: they show nothing
    revs = Counter(
        f"{r.env.get('git_rev', 'unknown')}{' (dirty)' if r.env.get('git_dirty') else ''}"
        for r in recs
    )
    revs = [f"{rev} ({n} run{'s' * (n != 1)})" for rev, n in sorted(revs.items())]
    machines = sorted({f"{r.env.get('hostname', '?')} ({r.env.get('device', '?')})" for r in recs})
    counts = {
        st: sum(r.status == st for r in recs) for st in ("ok", "failed", "diverged", "timeout")
    }
    status = ", ".join(f"{k} {v}" for k, v in counts.items() if v) or "none"
    return (
        ("matrix", f"{m.name} ({m.path.name}, sha256 {m.hash})"),
        (
            "runs",
            f"{len(plan.runs)} planned; recorded: {status}; not run: {len(plan.runs) - len(recs)}",
        ),
        ("git revision", ", ".join(revs) or "unknown"),
        (
            "date (last finished run)",
            _iso(max((r.finished or 0 for r in recs), default=None) or None),
        ),
        ("machines", ", ".join(machines) or "none"),
        ("total wall time", f"{store.total_wall_s(m.name):.1f} s over all sessions"),
        (
            "overrides for every variant (--set)",
            ", ".join(f"{k}={v}" for k, v in plan.sets.items()) or "none",
        ),
    ) + ((("warnings", "; ".join(warnings)),) if warnings else ())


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


def build_report(plan: Plan, store: Store, out_dir: Path) -> Path:
    """Write tables/, charts/, pictures/, index.md and index.html; return index.html's path."""
    from ablations.report.charts import make_charts

    ids = [s.run_id for s in plan.runs]
    records = store.runs(ids)
    results = [_result(s, records.get(s.run_id)) for s in plan.runs]
    tables = _tables(plan, results, out_dir)
    logs = [_file(out_dir, rec, rec.log if rec else None) for rec in map(records.get, ids)]
    charts = make_charts(list(zip(results, logs)), plan.matrix, out_dir)
    pictures = _pictures(plan, records, out_dir)
    m = plan.matrix
    page = Page(
        title=f"Ablation report: {m.name}", description=m.description,
        provenance=_provenance(plan, records, store), tables=tuple(tables),
        charts=tuple(charts), pictures=tuple(pictures), runs=_run_rows(plan, records),
    )  # fmt: skip
    write_atomic(out_dir / INDEX_MD, to_index_markdown(page))
    write_atomic(out_dir / INDEX_HTML, to_index_html(page))
    claims = claims_page(plan, store, out_dir)
    if claims is not None:
        write_atomic(out_dir / CLAIMS_MD, claims)
    return out_dir / INDEX_HTML
