"""The stress report's pictures: for every axis and variant, the error-coloured surface at its
breaking level (or at the last level, when it holds), so that a reader sees how it breaks."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from ablations.matrix.plan import Plan
from ablations.report.gallery import gt_mesh_path, matrix_tau
from ablations.report.meshdata import (
    GT_PREVIEW_FACES,
    DistanceTo,
    preview_mesh,
    read_preview,
    target,
)
from ablations.report.stress import AxisResult, format_level
from ablations.report.tables import metric_value
from ablations.report.views import scene_views
from ablations.store import RunRecord

__all__ = ["breaking_pictures", "shown_level"]


def shown_level(a: AxisResult) -> int:
    """The level a picture shows: the breaking one, else the last level that ran."""
    b = a.breaking
    return b.index if b.index not in (None, 0) else b.last_run


def _slug(text: str) -> str:
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in text)


def breaking_pictures(
    plan: Plan,
    records: dict[str, RunRecord],
    out_dir: Path,
    found: list[AxisResult],
    say: Callable[[str], None],
) -> dict[tuple[str, str], list[tuple[str | None, str]]]:
    """{(clean scene key, axis name): [(picture path, caption)]}, the path None where every run
    at the level failed (the caption says why); nothing for a scene whose GT mesh is not in the
    output folder."""
    from ablations.report.build import representative
    from ablations.report.pictures import error_card

    m = plan.matrix
    tau = matrix_tau(records)
    by_key = {r.run_id: r for r in plan.runs}
    ids = sorted(set(by_key) & set(records))  # the recorded runs, looked through per axis
    out: dict[tuple[str, str], list[tuple[str | None, str]]] = {}
    gts: dict[str, tuple] = {}
    for a in found:
        key = a.scene.key
        if key not in gts:
            gt_mesh = gt_mesh_path(out_dir, key)
            prev = preview_mesh(gt_mesh, GT_PREVIEW_FACES)
            gt = read_preview(prev) if prev else None
            gts[key] = (gt, DistanceTo(target(gt_mesh, gt).mesh)) if gt else (None, None)
        gt, to_gt = gts[key]
        level = shown_level(a)
        runs = a.levels[level].runs
        at_level = [
            records[i]
            for i in ids
            if by_key[i].variant == a.variant
            and records[i].seed in runs
            and _level_of(plan, by_key[i].scene_key, a) == level
        ]
        recs = [r for r in at_level if r.status == "ok"]
        rep = representative(recs, "chamfer")
        if gt is not None and rep is None and at_level:  # every run there failed: say how
            lv = format_level(a.axis, level)
            why = sorted({f"{r.status}: {r.reason}" if r.reason else r.status for r in at_level})
            caption = (
                f"{m.variant(a.variant).label} on {a.scene.label}, {a.axis.name} = {lv}: no "
                f"surface to show, {len(at_level)} of {len(at_level)} runs failed "
                f"({'; '.join(why)})"
            )
            out.setdefault((key, a.axis.name), []).append((None, caption))
            continue
        if gt is None or rep is None or rep.run_dir is None or rep.mesh is None:
            continue
        mesh = out_dir / rep.run_dir / rep.mesh
        prev_path = preview_mesh(mesh)
        run = read_preview(prev_path) if prev_path else None
        if run is None:
            continue
        lv = format_level(a.axis, level)
        verdict = "breaks" if level == a.breaking.index else "holds"
        ch = metric_value(rep, "chamfer")
        caption = (
            f"{m.variant(a.variant).label} on {a.scene.label}, {a.axis.name} = {lv} ({verdict} "
            f"there), seed {rep.seed} (median of {len(recs)}): chamfer {ch:.4f}"
        )
        png = f"pictures/stress/{_slug(key)}/{_slug(a.axis.name)}-{_slug(a.variant)}.png"
        say(f"  picture: {a.variant}, {a.axis.name} = {lv}")
        error_card(
            caption.split(":")[0], (run.vertices, run.faces), (gt.vertices, gt.faces), to_gt,
            DistanceTo(target(mesh, run).mesh), scene_views(m.pictures, a.scene.name)[:1],
            m.pictures.size, tau, out_dir / png,
        )  # fmt: skip
        out.setdefault((key, a.axis.name), []).append((png, caption))
    return out


def _level_of(plan: Plan, scene_key: str, a: AxisResult) -> int | None:
    """The level index of `a`'s axis a scene entry stands for (0: the clean entry)."""
    if scene_key == a.scene.key:
        return 0
    s = next(s for s in plan.matrix.scenes if s.key == scene_key)
    if s.stress is None or s.stress.axis != a.axis or s.stress.clean != a.scene.key:
        return None
    return s.stress.index
