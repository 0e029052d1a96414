"""The report's mesh views: each scene's error cards (ablations/report/pictures.py) and the
3-D viewer's run list (ablations/report/viewer.py), from the previews and errors files of
ablations/report/meshdata.py, which are written here for every ok run that has a mesh (or an
older report's PLY preview)."""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable
from pathlib import Path

from ablations.matrix.model import SceneEntry
from ablations.matrix.plan import Plan
from ablations.report.html import Viewer
from ablations.report.meshdata import (
    GT_PREVIEW_FACES,
    DistanceTo,
    Preview,
    errors_path,
    gt_points,
    points_path,
    preview_mesh,
    read_preview,
    target,
    viewer_errors,
)
from ablations.report.tables import metric_value
from ablations.report.viewer import VENDOR_DIR, ViewerRun, asset, vendor_three
from ablations.report.views import scene_views
from ablations.store import RunRecord

__all__ = ["scene_pictures", "viewer", "matrix_tau", "gt_mesh_path"]

DEFAULT_TAU = 0.01  # the synthetic protocol's primary τ, for runs that record none
VIEWER_JS = "viewer.js"


def gt_mesh_path(out_dir: Path, scene_key: str) -> Path:
    return out_dir / "gt" / f"{scene_key}.ply"


def matrix_tau(records: dict[str, RunRecord]) -> float:
    """The F-score threshold τ most ok runs record (the colour scale is [0, 2τ] for all)."""
    taus = Counter(
        float(r.metrics["tau"])
        for r in records.values()
        if r.status == "ok" and isinstance(r.metrics.get("tau"), (int, float))
    )
    return max(taus, key=lambda t: (taus[t], -t)) if taus else DEFAULT_TAU


def _run_mesh(out_dir: Path, rec: RunRecord) -> Path | None:
    if rec.run_dir is None or rec.mesh is None:
        return None
    return out_dir / rec.run_dir / rec.mesh


def _slug(i: int, vid: str) -> str:
    return f"{i:02d}-" + "".join(c if c.isalnum() or c in "-_." else "_" for c in vid)


def _caption(rec: RunRecord, n_ok: int, label: str, acc_full: bool, comp_full: bool) -> str:
    ch, f1 = metric_value(rec, "chamfer"), metric_value(rec, "f1")
    figs = ", ".join(
        x
        for x in (f"chamfer {ch:.4f}" if ch is not None else "", f"F1 {f1:.3f}" if f1 else "")
        if x
    )
    against = (
        f"distances against the {'full GT mesh' if acc_full else 'GT preview'} (accuracy) and "
        f"the run's {'full mesh' if comp_full else 'preview'} (completeness)"
    )
    return f"{label}, seed {rec.seed} (median of {n_ok} ok seeds): {figs}; {against}."


def _previews(
    out_dir: Path, recs: list[RunRecord], gt_mesh: Path, gt: Preview, tau: float
) -> dict[str, Preview]:
    """Preview (and viewer errors file) of every ok run of one scene that has something to make
    it from, by run id."""
    out = {}
    points = gt_points(gt_mesh, gt)
    for rec in recs:
        mesh = _run_mesh(out_dir, rec)
        prev = preview_mesh(mesh) if rec.status == "ok" else None
        loaded = read_preview(prev) if prev else None
        if loaded is None:
            continue
        viewer_errors(mesh, loaded, gt_mesh, gt, points, tau)
        out[rec.id] = loaded
    return out


def scene_pictures(
    plan: Plan,
    records: dict[str, RunRecord],
    out_dir: Path,
    scene: SceneEntry,
    say: Callable[[str], None],
) -> tuple[list[tuple[str, str, str]], str | None]:
    """([(variant, card PNG, caption)], GT card PNG) of one scene; ([], None) without a GT."""
    from ablations.report.build import representative
    from ablations.report.pictures import error_card, gt_card

    m = plan.matrix
    gt_mesh = gt_mesh_path(out_dir, scene.key)
    gt_prev = preview_mesh(gt_mesh, GT_PREVIEW_FACES)
    gt = read_preview(gt_prev) if gt_prev else None
    if gt is None:
        return [], None
    tau = matrix_tau(records)
    recs = [
        records[r.run_id] for r in plan.runs if r.scene_key == scene.key and r.run_id in records
    ]
    previews = _previews(out_dir, recs, gt_mesh, gt, tau)
    views = scene_views(m.pictures, scene.name)
    size = m.pictures.size
    gt_png = f"pictures/{scene.key}/gt.png"
    gt_card((gt.vertices, gt.faces), views, size, out_dir / gt_png)
    gt_target = target(gt_mesh, gt)
    to_gt = DistanceTo(gt_target.mesh)
    cards = []
    for i, v in enumerate(m.variants):
        oks = [r for r in recs if r.variant == v.id and r.status == "ok"]
        rep = representative(oks, m.charts.metric)
        if rep is None or rep.id not in previews:
            continue
        say(f"  {scene.label}: {v.id} (seed {rep.seed})")
        prev = previews[rep.id]
        run_target = target(_run_mesh(out_dir, rep), prev)
        png = f"pictures/{scene.key}/{_slug(i, v.id)}.png"
        caption = _caption(rep, len(oks), v.label, gt_target.full, run_target.full)
        title = caption.split(";")[0]
        error_card(
            title, (prev.vertices, prev.faces), (gt.vertices, gt.faces), to_gt,
            DistanceTo(run_target.mesh), views, size, tau, out_dir / png,
        )  # fmt: skip
        cards.append((v.id, png, caption))
    return cards, gt_png


def _colormap() -> list[list[float]]:
    import matplotlib

    from ablations.report.pictures import COLORMAP

    cmap = matplotlib.colormaps[COLORMAP]
    return [[round(float(c), 4) for c in cmap(i / 255.0)[:3]] for i in range(256)]


def _viewer_runs(
    plan: Plan, records: dict[str, RunRecord], out_dir: Path
) -> tuple[list[ViewerRun], dict[str, str], int]:
    """(the runs with a preview and an errors file, the GT preview per scene key, the index of
    the run shown first: the first scene's reference at its median seed)."""
    from ablations.report.build import representative

    m = plan.matrix
    runs, gts, start = [], {}, None
    for s in m.scenes:
        gt = gt_mesh_path(out_dir, s.key)
        gt_prev = gt.with_name(f"{gt.stem}.preview.js")
        if not gt_prev.is_file():
            continue
        if not points_path(gt).is_file():
            continue
        gts[s.key] = [str(gt_prev.relative_to(out_dir)), str(points_path(gt).relative_to(out_dir))]
        for v in m.variants:
            specs = [r for r in plan.runs if r.scene_key == s.key and r.variant == v.id]
            oks = [records[r.run_id] for r in specs if r.run_id in records]
            oks = [r for r in oks if r.status == "ok"]
            rep = representative(oks, m.charts.metric)
            for rec in sorted(oks, key=lambda r: r.seed):
                mesh = _run_mesh(out_dir, rec)
                prev = mesh.with_name(f"{mesh.stem}.preview.js") if mesh else None
                if prev is None or not prev.is_file() or not errors_path(mesh).is_file():
                    continue
                if start is None and rep is rec and v.id == m.reference:
                    start = len(runs)
                label = f"{s.label} · {v.id} seed {rec.seed}{' (median)' if rep is rec else ''}"
                ch, f1 = metric_value(rec, "chamfer"), metric_value(rec, "f1")
                if ch is not None and f1 is not None:
                    label += f": chamfer {ch:.4f}, F1 {f1:.3f}"
                against = (
                    f"colours against the {'full GT mesh' if gt.is_file() else 'GT preview'} "
                    f"and the run's {'full mesh' if mesh.is_file() else 'preview'}"
                )
                rel = (str(prev.relative_to(out_dir)), str(errors_path(mesh).relative_to(out_dir)))
                runs.append(ViewerRun(rec.id, s.key, label, rel[0], rel[1], against))
    return runs, gts, start or 0


def viewer(plan: Plan, records: dict[str, RunRecord], out_dir: Path) -> Viewer:
    """The viewer's run list over the previews written by `scene_pictures`, and its scripts;
    a Viewer without config (and the reason) when three.js could not be vendored."""
    from ablations.report.build import write_atomic

    runs, gts, start = _viewer_runs(plan, records, out_dir)
    if not runs:
        return Viewer(None, (), "No run has a mesh preview, so there is nothing to view.")
    vendored = vendor_three(out_dir)
    if not vendored.ok:
        return Viewer(
            None, (), f"This report was built without the 3-D viewer: {vendored.message}."
        )
    write_atomic(out_dir / VIEWER_JS, asset("viewer.js"))
    tau = matrix_tau(records)
    config = {
        "colormap": _colormap(), "direction": list(plan.matrix.pictures.direction), "tau": tau,
        "gt": gts, "start": start,
        "runs": [{"id": r.id, "scene": r.scene, "label": r.label, "preview": r.preview,
                  "errors": r.errors, "against": r.against} for r in runs],
    }  # fmt: skip
    scripts = (f"{VENDOR_DIR}/three.min.js", f"{VENDOR_DIR}/OrbitControls.js", VIEWER_JS)
    message = (
        f"Any of the {len(runs)} runs with a mesh preview: its mesh coloured by its distance to "
        f"the GT (left; per vertex of the decimated preview, interpolated between them) and the "
        f"GT, grey, with points sampled on it coloured by their distance to the run (right), on "
        f"the pictures' scale [0, {2 * tau:g}] (2τ); one camera for both (drag to orbit, wheel "
        "to zoom, right-drag to pan). three.js r147 (MIT), vendored from npm."
    )
    return Viewer(config, scripts, message)
