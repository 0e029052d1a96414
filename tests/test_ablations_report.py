"""The report: files, --report-only rebuilding identical files from the store alone, the page in
headless Chromium (sections, anchors, unscaled images, the 3-D viewer), the error pictures, the
preview format, and the geometry-against-time figures on a hand-built store."""

from __future__ import annotations

import html
import io
import json
import math
import os
import re
import shutil
import subprocess
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import trimesh
from test_ablations_stub import StubTrainer

from ablations import run_matrix
from ablations.matrix.model import MatrixError, PictureSpec, ViewSpec, parse_matrix
from ablations.matrix.plan import build_plan
from ablations.report import viewer as viewer_mod
from ablations.report.build import build_report
from ablations.report.curves import band, reach_cell, targets, time_to_reach
from ablations.report.meshdata import (
    DistanceTo,
    encode_preview,
    errors_path,
    gt_points,
    legacy_preview_path,
    preview_mesh,
    preview_path,
    read_js_data,
    read_preview,
    viewer_errors,
)
from ablations.report.pictures import (
    camera_rays,
    error_card,
    error_colors,
    frame_camera,
    render_error,
    render_normals,
)
from ablations.report.summary import verdict
from ablations.report.tables import Result, Stat
from ablations.run.progress import Progress
from ablations.run.trainer import RunOutcome
from ablations.store import Store

MATRIX = """\
name: rep
description: a stub report
variants:
  - {id: NG+P, label: NG+P (full), overrides: {}}
  - {id: AG, overrides: {grad.mode: analytic, schedule.progressive: false}}
  - {id: FAIL, overrides: {stub.fail: true}}
reference: NG+P
scenes: [sphere, {name: bowl, overrides: {image.width: 32}}]
seeds: [0, 1]
metrics: [chamfer, f1, psnr]
pictures: {size: 64}
"""
REPORT_DIRS = ("tables", "charts", "pictures")
CHROMIUM = "/usr/bin/chromium"


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    root = tmp_path_factory.mktemp("report")
    (root / "m.yaml").write_text(MATRIX)
    summary = run_matrix(root / "m.yaml", root / "out", trainer=StubTrainer(), progress=False)
    return root, summary


def _report_files(out: Path, dirs=REPORT_DIRS, pages: bool = True) -> dict[str, bytes]:
    files = [p for d in dirs for p in (out / d).rglob("*") if p.is_file()]
    files += [out / "index.md", out / "index.html"] if pages else []
    return {str(p.relative_to(out)): p.read_bytes() for p in files}


def test_report_files(report):
    root, summary = report
    out = root / "out"
    assert summary.report == out / "index.html" and summary.counts == {"ok": 8, "failed": 4}
    names = set(_report_files(out))
    for t in ("main", "cost", "paired", "parts", "time_to"):
        assert {f"tables/{t}.md", f"tables/{t}.tex", f"tables/{t}.csv"} <= names
    bowl = summary.plan[-1].spec.scene_key
    for scene in ("sphere", bowl):
        for kind in ("geometry", "time", "params", "seeds", "curves"):
            assert {f"charts/{kind}-{scene}.png", f"charts/{kind}-{scene}.svg"} <= names
        # a card per variant with an ok run (FAIL has none) and the GT card
        assert {f"pictures/{scene}/{c}.png" for c in ("gt", "00-NG_P", "01-AG")} <= names
        assert not any(n.startswith(f"pictures/{scene}/02-") for n in names)
        assert (out / "gt" / f"{scene}.preview.js").is_file()
        assert (out / "gt" / f"{scene}.points.js").is_file()
    runs = [r for r in summary.plan if r.spec.variant != "FAIL"]
    for r in runs:  # every ok run gets a preview and the viewer's colours
        assert (out / "runs" / r.spec.run_id / "mesh.preview.js").is_file()
        assert (out / "runs" / r.spec.run_id / "mesh.errors.js").is_file()
    md = (out / "index.md").read_text()
    assert "| FAIL | — | — | — | — | 4/4 |" in (out / "tables" / "main.md").read_text()
    assert re.search(r"- Matrix rep: 3 variants × 2 scenes × 2 seeds; runs 12 planned", md)
    assert md.index("## Summary per scene") < md.index("## Contents") < md.index("## Table: main")
    assert "Best Chamfer: NG+P (full), the reference (0.0103 ± 0.0004)." in md
    assert "seed 0 (median of 2 ok seeds): chamfer 0.0100, F1 0.900" in md
    paired = (out / "tables" / "paired.md").read_text()
    assert "### All scenes (pairs of 2 scenes pooled): against NG+P" in paired
    parts = (out / "tables" / "parts.md").read_text()
    assert "| objects[0]:sphere ↓ | fail |" in parts


def test_report_only_rebuilds_the_same_files_from_the_store(report, tmp_path, monkeypatch):
    root, _ = report
    out = tmp_path / "out"
    shutil.copytree(root / "out", out)
    before = _report_files(out)
    for d in REPORT_DIRS:
        shutil.rmtree(out / d)
    (out / "index.md").unlink()
    (out / "index.html").unlink()
    calls = tmp_path / "calls.log"
    monkeypatch.setenv("SURFBENCH_STUB_CALLS", str(calls))
    s = run_matrix(root / "m.yaml", out, trainer=StubTrainer(), progress=False, report_only=True)
    assert (s.ran, s.skipped, s.left) == (0, 8, 4) and not calls.exists()  # 4 failed: due
    assert _report_files(out) == before


def test_a_checkout_without_the_full_meshes_rebuilds_from_the_previews(report, tmp_path):
    root, _ = report
    out = tmp_path / "out"
    shutil.copytree(root / "out", out)
    before = _report_files(out, ("tables", "charts"), pages=False)
    errors_before = {p: p.read_bytes() for p in out.rglob("*.errors.js")}
    meshes = [p for p in out.rglob("*.ply")]
    assert len(meshes) == 8 + 2  # 8 ok runs, 2 GT meshes: the previews are .js
    for p in meshes:
        p.unlink()
    run_matrix(root / "m.yaml", out, trainer=StubTrainer(), progress=False, report_only=True)
    assert _report_files(out, ("tables", "charts"), pages=False) == before
    # the viewer's colours were measured against the full meshes and are kept
    assert {p: p.read_bytes() for p in out.rglob("*.errors.js")} == errors_before
    md = (out / "index.md").read_text()
    assert "against the GT preview (accuracy) and the run's preview (completeness)" in md
    assert "against the full GT mesh" not in md


# --- the page in Chromium ---

# Injected into a copy of the page by the test only: collects script errors, each image's natural
# and shown width, the section tops and the viewer's status line, and writes them into the DOM.
_CHECK = """
window.__problems = [];
window.addEventListener('error', function (e) { __problems.push('error: ' + e.message); });
window.addEventListener('unhandledrejection', function (e) { __problems.push('rejection'); });
(function () {
  var ce = console.error;
  console.error = function () {
    __problems.push('console.error: ' + Array.prototype.join.call(arguments, ' '));
    ce.apply(console, arguments);
  };
})();
window.addEventListener('load', function () {
  setTimeout(function () {
    var imgs = Array.prototype.map.call(document.images, function (i) {
      return {src: i.getAttribute('src'), natural: i.naturalWidth,
              shown: i.getBoundingClientRect().width};
    });
    var ids = Array.prototype.map.call(document.querySelectorAll('[id]'), function (e) {
      return e.id; });
    var links = Array.prototype.map.call(document.querySelectorAll('a[href^="#"]'), function (a) {
      return a.getAttribute('href').slice(1); });
    var st = document.querySelector('.viewer-status');
    var out = {images: imgs, problems: __problems, ids: ids, links: links,
               status: st ? st.textContent : null,
               width: document.documentElement.scrollWidth};
    var pre = document.createElement('pre');
    pre.id = 'page-check';
    pre.textContent = JSON.stringify(out);
    document.body.appendChild(pre);
  }, 4000);
});
"""
_FLAGS = [
    "--headless", "--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader", "--no-first-run",
    "--disable-quic", "--disable-background-networking", "--disable-component-update",
    "--disable-sync", "--hide-scrollbars", "--virtual-time-budget=12000",
]  # fmt: skip


def _chromium(page: Path, profile: Path, *args: str) -> str:
    cmd = [CHROMIUM, *_FLAGS, f"--user-data-dir={profile}", *args, page.as_uri()]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=180).stdout


def _needs_chromium() -> None:
    if shutil.which(CHROMIUM) is None:
        # scripts/setup.sh installs it, so on CI a missing browser is a failure, not a skip
        if os.environ.get("CI"):
            pytest.fail(f"{CHROMIUM} is not installed (scripts/setup.sh should install it)")
        pytest.skip(f"{CHROMIUM} is not installed")


def _screenshot_dir(tmp_path: Path) -> Path:
    """Where the screenshots go: $SURFBENCH_ARTIFACTS (CI keeps it) or the test's tmp folder;
    never the repository."""
    root = Path(os.environ.get("SURFBENCH_ARTIFACTS") or tmp_path) / "report-screenshots"
    root.mkdir(parents=True, exist_ok=True)
    return root


def test_index_html_in_chromium_at_1400_px(report, tmp_path):
    _needs_chromium()
    root, _ = report
    out = root / "out"
    page = out / "index.html"
    text = page.read_text()
    assert "data-images-loaded" not in text and "__problems" not in text  # no test hook ships
    if "built without the 3-D viewer" in text:  # npm or its registry was not reachable
        if os.environ.get("CI"):
            pytest.fail("the report was built without its viewer: npm pack three failed")
        pytest.skip("npm could not vendor three.js here")
    check = out / "index.check.html"  # beside the page, so that relative links resolve
    check.write_text(text.replace("<head>", f"<head><script>{_CHECK}</script>", 1))
    try:
        dom = _chromium(check, tmp_path / "p1", "--window-size=1400,1000", "--dump-dom")
        shots = _screenshot_dir(tmp_path)
        _chromium(page, tmp_path / "p2", "--window-size=1400,1000", f"--screenshot={shots}/top.png")
        _chromium(
            page, tmp_path / "p3", "--window-size=1400,6000", f"--screenshot={shots}/page.png"
        )
    finally:
        check.unlink()
    m = re.search(r'<pre id="page-check">(.*?)</pre>', dom, re.S)
    assert m, "the check script did not run"
    got = json.loads(html.unescape(m.group(1)))
    assert got["problems"] == []
    ids = set(got["ids"])
    bowl = [s for s in ids if s.startswith("scene-bowl")]
    assert {"summary", "contents", "pictures", "viewer", "charts", "tables", "provenance"} <= ids
    assert {"scene-sphere", "table-main", "table-time_to", "pictures-sphere"} <= ids and bowl
    assert set(got["links"]) <= ids  # every in-page link has its anchor
    assert got["width"] <= 1400  # nothing widens the page past the window
    assert len(got["images"]) >= 2 * 5 + 2 * 3  # 5 charts and 3 cards per scene
    for img in got["images"]:  # shown at its natural width, not squeezed
        assert img["natural"] > 0 and img["shown"] >= img["natural"] - 0.5, img
    assert got["status"].startswith("showing sphere · NG+P seed 0 (median)"), got["status"]
    assert (shots / "top.png").stat().st_size > 0 and (shots / "page.png").stat().st_size > 0


def test_without_npm_the_report_is_built_without_the_viewer(report, tmp_path, monkeypatch):
    root, _ = report
    out = tmp_path / "out"
    shutil.copytree(root / "out", out)
    shutil.rmtree(out / "vendor")
    monkeypatch.setenv("SURFBENCH_CACHE", str(tmp_path / "empty-cache"))
    monkeypatch.setattr(viewer_mod.shutil, "which", lambda _name: None)
    run_matrix(root / "m.yaml", out, trainer=StubTrainer(), progress=False, report_only=True)
    text = (out / "index.html").read_text()
    assert "This report was built without the 3-D viewer: npm is not installed." in text
    assert "<canvas" not in text and "SURFBENCH_VIEWER" not in text


def test_charts_of_a_partial_matrix_skip_the_scene_without_runs(tmp_path):
    from ablations.report import charts
    from ablations.report.summary import headline, scene_summary

    (tmp_path / "m.yaml").write_text(MATRIX)
    m = parse_matrix(tmp_path / "m.yaml")
    cost = {"train_s": 2.0, "params": 10}
    runs = [(Result("NG+P", "sphere", s, "ok", {"chamfer": 0.01 + s}, cost), None) for s in (0, 1)]
    made = charts.make_charts(runs, m, tmp_path)
    assert [c.stem for c in made] == [
        f"charts/{k}-sphere" for k in ("geometry", "time", "params", "seeds")
    ]
    assert all((tmp_path / f"{c.stem}.png").is_file() for c in made)
    bowl = m.scenes[1]
    assert headline(scene_summary([r for r, _ in runs], m, bowl)) == "No finished runs yet."


def test_time_points_add_the_prior_build_where_it_is_recorded(tmp_path):
    from ablations.report import charts

    (tmp_path / "m.yaml").write_text(MATRIX)
    m = parse_matrix(tmp_path / "m.yaml")
    runs = [
        Result("NG+P", "sphere", 0, "ok", {"chamfer": 0.02}, {"train_s": 100.0}),
        Result("NG+P", "sphere", 1, "ok", {"chamfer": 0.04}, {"train_s": 120.0}),
        Result("AG", "sphere", 0, "ok", {"chamfer": 0.01}, {"train_s": 90.0, "prior_s": 50.0}),
        Result("AG", "sphere", 1, "failed", {}, {"train_s": 1.0, "prior_s": 50.0}),
    ]
    pts = charts._points(runs, m, "sphere", "train_s", "chamfer", extra="prior_s")
    assert pts == [
        ("NG+P", 110.0, pytest.approx(0.03), pytest.approx(0.01 * 2**0.5), 110.0),
        ("AG", 90.0, 0.01, 0.0, 140.0),  # the failed run counts for neither
    ]
    assert [p[4] for p in charts._points(runs, m, "sphere", "train_s", "chamfer")] == [110.0, 90.0]
    assert charts.pareto_front([110.0, 140.0], [0.03, 0.01]) == [0, 1]
    assert charts.pareto_front([110.0, 90.0], [0.03, 0.01]) == [1]


def test_timing_load_counts_the_runs_that_waited_for_a_core(report):
    from types import SimpleNamespace as Rec

    from ablations.report.timing import timing_load

    def rec(status, start, end, cores=2):
        env = {"loadavg_start": [start, 0, 0], "loadavg_end": [end, 0, 0], "cpu_count": cores}
        return Rec(status=status, env=env)

    # means 1.2, 2.25, 3.3 and 3.0 against 1.5 × 2 cores = 3: one crowded (the last is at it)
    recs = [rec("ok", 0.5, 1.9), rec("ok", 4.0, 0.5), rec("ok", 3.5, 3.1), rec("ok", 2.0, 4.0)]
    recs += [rec("failed", 9.0, 9.0), Rec(status="ok", env={})]  # neither counts
    load = timing_load(recs)
    assert (load.runs, load.low, load.high, load.cores, load.crowded) == (4, 0.5, 4.0, (2,), 1)
    assert load.provenance() == (
        "1-minute load average 0.50–4.00 at the 4 ok runs' starts and ends, on 2 cores; "
        "1 of them crowded (the mean of the two above 1.5× the cores)"
    )
    assert load.note().startswith("Timings: 1 of 4 runs ran crowded (a load average above 1.5×")
    assert timing_load(recs[3:4]).note() is None  # two workers on two cores are not crowding
    assert timing_load([Rec(status="ok", env={})]) is None
    root, _ = report  # the stub store's runs recorded their loads: the provenance says them
    assert "timing conditions: 1-minute load average " in (root / "out" / "index.md").read_text()


def test_a_picture_shows_the_median_seed():
    from types import SimpleNamespace as R

    from ablations.report.build import representative

    def rec(seed, chamfer, f1=0.5):
        return R(seed=seed, metrics={"chamfer": chamfer, "f1": f1}, cost={})

    runs = [rec(0, 0.03), rec(1, 0.01), rec(2, 0.02)]
    assert representative(runs, "chamfer").seed == 2  # 0.01 < 0.02 < 0.03
    assert representative(runs[:2], "chamfer").seed == 1  # even count: the better middle one
    f1 = [rec(0, 0.0, 0.9), rec(1, 0.0, 0.5), rec(2, 0.0, 0.7)]
    assert representative(f1, "f1").seed == 2  # higher is better: 0.9 > 0.7 > 0.5
    assert representative([rec(3, float("nan")), rec(4, 0.02)], "chamfer").seed == 4
    assert representative([], "chamfer") is None


def test_the_losses_of_a_log_are_read_term_by_term(tmp_path):
    from ablations.report.charts import read_losses

    p = tmp_path / "log.jsonl"
    lines = [
        {"step": 0, "losses": {"prop": 3.0, "curvature": 1.0, "total": 4.0}, "psnr": 11},
        {"step": 10, "losses": {"rgb": 0.2, "curvature": 0.5, "total": 0.7}},
    ]
    p.write_text("\n".join(json.dumps(x) for x in lines) + "\nnot json\n")
    c = read_losses(p)
    assert set(c) == {"step", "psnr", "curvature", "prop", "rgb"}  # never the total
    assert c["step"] == [0.0, 10.0] and c["curvature"] == [1.0, 0.5]
    assert c["prop"][0] == 3.0 and math.isnan(c["prop"][1]) and math.isnan(c["rgb"][0])


# --- pictures ---


def test_normal_map_of_a_sphere_faces_the_camera():
    mesh = trimesh.creation.icosphere(subdivisions=4, radius=1.0)
    spec = PictureSpec(32, (0.0, -1.0, 0.0), (0.0, 0.0, 1.0))
    cam = frame_camera(mesh.bounds[0], mesh.bounds[1], spec)
    assert np.allclose(cam.forward, [0, 1, 0]) and np.allclose(cam.up, [0, 0, 1])
    img = render_normals(mesh.vertices, mesh.faces, cam)
    assert img.shape == (32, 32, 3)
    # the centre sees the pole facing the camera: n_cam = (0, 0, 1) -> colour (0.5, 0.5, 1)
    assert np.allclose(img[15:17, 15:17], [0.5, 0.5, 1.0], atol=0.06)
    assert np.allclose(img[0, 0], 1.0)  # background
    # the top of the image sees normals pointing up: green above one half
    assert img[5, 16, 1] > 0.75 and img[26, 16, 1] < 0.25


def test_the_camera_fits_the_box_corners():
    # a unit cube seen along -y: its corners at (±0.5, -0.5, ±0.5) must satisfy
    # |lateral| / depth <= tan(15°); the nearest corner face is at depth D - 0.5
    spec = PictureSpec(16, (0.0, -1.0, 0.0), (0.0, 0.0, 1.0))
    cam = frame_camera(np.full(3, -0.5), np.full(3, 0.5), spec)
    dist = float(np.linalg.norm(cam.eye))
    assert dist == pytest.approx((0.5 + 0.5 / math.tan(math.radians(15))) * 1.05)


def test_camera_rays_are_unit_and_an_empty_mesh_is_background():
    spec = PictureSpec(16, (1.0, 0.0, 0.0), (1.0, 0.0, 0.0))  # up parallel: a fallback up
    cam = frame_camera(np.zeros(3), np.ones(3), spec)
    origins, dirs = camera_rays(cam)
    assert origins.shape == dirs.shape == (16, 16, 3)
    assert np.allclose(np.linalg.norm(dirs, axis=-1), 1.0)
    assert abs(float(cam.up @ cam.forward)) < 1e-9
    empty = render_normals(np.zeros((0, 3)), np.zeros((0, 3), dtype=int), cam)
    assert np.all(empty == 1.0)


def test_error_colours_are_the_distance_at_each_pixel():
    # a sphere of radius 0.505 against the GT of radius 0.5: every hit is 0.005 from the GT, a
    # quarter of the scale [0, 2τ] = [0, 0.02]; the centre pixel faces the camera (shade 1)
    run = trimesh.creation.icosphere(subdivisions=5, radius=0.505)
    gt = trimesh.creation.icosphere(subdivisions=5, radius=0.5)
    cam = frame_camera(run.bounds[0], run.bounds[1], PictureSpec(33, (0, -1, 0), (0, 0, 1)))
    img = render_error(run.vertices, run.faces, DistanceTo((gt.vertices, gt.faces)), 0.02, cam)
    expected = error_colors(np.array([0.005]), 0.02)[0]
    assert np.allclose(img[16, 16], expected, atol=0.02)
    assert np.allclose(img[0, 0], 1.0)
    # the scale is fixed and clipped: 0.05 shows as 2τ, NaN (no surface) as 2τ too
    assert np.allclose(
        error_colors(np.array([0.05, np.nan]), 0.02), error_colors(np.array([0.02, 0.02]), 0.02)
    )


def test_error_card_writes_one_png(tmp_path):
    run = trimesh.creation.icosphere(subdivisions=2, radius=0.52)
    gt = trimesh.creation.icosphere(subdivisions=2, radius=0.5)
    views = (ViewSpec("a", (1, 0, 0), (0, 0, 1)), ViewSpec("b", (0, 0, 1), (0, 1, 0)))
    out = tmp_path / "card.png"
    to_gt, to_run = DistanceTo((gt.vertices, gt.faces)), DistanceTo((run.vertices, run.faces))
    error_card("t", (run.vertices, run.faces), (gt.vertices, gt.faces), to_gt, to_run, views, 32,
               0.01, out)  # fmt: skip
    from PIL import Image

    with Image.open(out) as im:
        assert im.width == 2 * 32 + 130 and im.height == 2 * 32 + 140


# --- the preview format ---


def test_preview_round_trip_and_decimation(tmp_path):
    sphere = trimesh.creation.icosphere(subdivisions=5, radius=0.5)  # 20480 faces
    full = tmp_path / "mesh.ply"
    sphere.export(full)
    prev = preview_mesh(full, max_faces=2000)
    assert prev == preview_path(full) == tmp_path / "mesh.preview.js"
    p = read_preview(prev)
    assert 1000 < len(p.faces) <= 2000
    assert np.abs(np.linalg.norm(p.vertices, axis=1) - 0.5).max() < 0.01  # keeps the surface
    stamp = prev.stat().st_mtime_ns
    full.unlink()  # a fresh checkout: only the preview is there
    assert preview_mesh(full, max_faces=2000) == prev and prev.stat().st_mtime_ns == stamp
    # a mesh over 8 x the budget is clustered first (a GT mesh of a million triangles)
    big = tmp_path / "big.ply"
    trimesh.creation.icosphere(subdivisions=6, radius=0.5).export(big)  # 81920 faces
    q = read_preview(preview_mesh(big, max_faces=1000))
    assert 500 < len(q.faces) <= 1000
    assert np.abs(np.linalg.norm(q.vertices, axis=1) - 0.5).max() < 0.02
    # quantisation: uint16 over the bounding box, so at most half a step off
    box = trimesh.creation.box()
    (tmp_path / "box.preview.js").write_text(encode_preview(box.vertices, box.faces))
    b = read_preview(tmp_path / "box.preview.js")
    assert np.array_equal(b.faces, box.faces) and np.abs(b.vertices - box.vertices).max() < 1e-4
    assert preview_mesh(tmp_path / "missing.ply") is None and preview_mesh(None) is None
    (tmp_path / "bad.ply").write_text("not a mesh")
    assert preview_mesh(tmp_path / "bad.ply") is None
    assert read_js_data(tmp_path / "bad.ply") is None


def test_an_older_reports_ply_preview_is_converted(tmp_path):
    mesh = tmp_path / "mesh.ply"  # gone; an older report left mesh.preview.ply
    trimesh.creation.icosphere(subdivisions=4, radius=0.5).export(legacy_preview_path(mesh))
    p = read_preview(preview_mesh(mesh, max_faces=1000))
    assert len(p.faces) <= 1000 and np.abs(np.linalg.norm(p.vertices, axis=1) - 0.5).max() < 0.02


def test_viewer_errors_are_kept_until_a_full_mesh_appears(tmp_path):
    gt_mesh, run_mesh = tmp_path / "gt.ply", tmp_path / "run" / "mesh.ply"
    run_mesh.parent.mkdir()
    trimesh.creation.icosphere(subdivisions=3, radius=0.5).export(gt_mesh)
    trimesh.creation.icosphere(subdivisions=3, radius=0.51).export(run_mesh)
    gt, run = read_preview(preview_mesh(gt_mesh)), read_preview(preview_mesh(run_mesh))
    pts = gt_points(gt_mesh, gt, count=500)
    assert pts.points.shape == (500, 3) and gt_points(gt_mesh, gt, count=500).digest == pts.digest
    run_mesh.unlink()
    path = viewer_errors(run_mesh, run, gt_mesh, gt, pts, tau=0.01)
    data = read_js_data(path)
    assert path == errors_path(run_mesh) and (data["acc_full"], data["comp_full"]) == (True, False)
    acc = np.frombuffer(__import__("base64").b64decode(data["acc_u8_b64"]), dtype="u1")
    # 0.01 from the GT on the scale [0, 0.02]: half way, 127.5 ± the icospheres' facets
    assert len(acc) == len(run.vertices) and np.abs(acc.astype(float) - 127.5).max() < 8
    stamp = path.stat().st_mtime_ns
    viewer_errors(run_mesh, run, gt_mesh, gt, pts, tau=0.01)
    assert path.stat().st_mtime_ns == stamp  # kept
    trimesh.creation.icosphere(subdivisions=3, radius=0.51).export(run_mesh)
    viewer_errors(run_mesh, run, gt_mesh, gt, pts, tau=0.01)
    assert read_js_data(path)["comp_full"] is True  # redone against the full mesh


# --- matrix fields of the report ---


def test_matrix_views_and_time_to(tmp_path):
    p = tmp_path / "m.yaml"
    p.write_text(
        MATRIX.replace("pictures: {size: 64}", "pictures: {size: 64, views: {sphere: "
                       "[{label: top, direction: [0, 0, 1], up: [0, 1, 0]}]}}")
        + "time_to: {sphere: [0.02, 0.011]}\n"
    )  # fmt: skip
    m = parse_matrix(p)
    assert m.time_to == {"sphere": (0.02, 0.011)}
    assert m.pictures.views == {"sphere": (ViewSpec("top", (0.0, 0.0, 1.0), (0.0, 1.0, 0.0)),)}
    p.write_text(MATRIX + "time_to: {sphre: [0.02]}\n")
    with pytest.raises(MatrixError) as e:
        parse_matrix(p)
    assert "time_to.sphre: no scene of the matrix is named 'sphre'. Did you mean 'sphere'?" in str(
        e.value
    )
    p.write_text(MATRIX + "time_to: {sphere: [-1]}\n")
    with pytest.raises(MatrixError, match=r"time_to.sphere\[0\]: -1 must be > 0"):
        parse_matrix(p)


# --- geometry against time, on a hand-built store ---

CURVES_MATRIX = """\
name: curves
variants:
  - {id: NG+P}
  - {id: AG, overrides: {grad.mode: analytic}}
reference: NG+P
scenes: [sphere]
seeds: [0, 1, 2]
metrics: [chamfer, f1]
charts: {metric: chamfer, plots: [time]}
"""


def _curve(*points):
    """[(train_s, chamfer or None)] -> metrics.json curve entries (None: a failed entry)."""
    out = []
    for i, (t, c) in enumerate(points):
        if c is None:
            out.append({"step": 10 * (i + 1), "train_s": t, "status": "failed", "chamfer": None})
        else:
            out.append({"step": 10 * (i + 1), "train_s": t, "chamfer": c, "f1": 0.5})
    return out


# (variant, seed) -> (status, curve, final chamfer, final train_s)
HAND = {
    ("NG+P", 0): ("ok", _curve((10, 0.05), (20, 0.03), (40, 0.02)), 0.015, 80.0),
    ("NG+P", 1): ("ok", _curve((12, 0.06), (24, 0.025), (48, 0.018)), 0.016, 90.0),
    ("NG+P", 2): ("ok", _curve((11, None), (22, 0.04), (44, 0.03)), 0.020, 85.0),
    ("AG", 0): ("diverged", [], None, 3.0),
    ("AG", 1): ("diverged", [], None, 3.0),
    ("AG", 2): ("ok", _curve((5, 0.02)), 0.01, 10.0),
}


def _hand_store(tmp_path: Path, extra: str = ""):
    (tmp_path / "m.yaml").write_text(CURVES_MATRIX + extra)
    plan = build_plan(tmp_path / "m.yaml", StubTrainer())
    out = tmp_path / "out"
    store = Store(out / "results.sqlite")
    for spec in plan.runs:
        status, curve, chamfer, train_s = HAND[(spec.variant, spec.seed)]
        metrics = {"curve": curve, "cost": {"train_s": train_s, "steps": 100}}
        if chamfer is not None:
            metrics |= {"chamfer": chamfer, "f1": 0.6, "tau": 0.01}
        outcome = RunOutcome(status, "loss is NaN" if status != "ok" else "", metrics)
        store.record_run(spec, outcome, "curves")
    return plan, store, out


def _results(plan, store):
    recs = store.runs()
    return [
        Result(s.variant, s.scene_key, s.seed, recs[s.run_id].status, recs[s.run_id].metrics,
               recs[s.run_id].cost)
        for s in plan.runs
    ]  # fmt: skip


def test_time_to_reach_by_hand(tmp_path):
    plan, store, out = _hand_store(tmp_path, "time_to: {sphere: [0.03, 0.017]}\n")
    res = _results(plan, store)
    ngp = [r for r in res if r.variant == "NG+P"]
    ag = [r for r in res if r.variant == "AG"]
    # X = 0.03: seed 0 reaches it at 20 s, seed 1 at 24 s (0.025), seed 2 at 44 s (0.03 <= X)
    assert [time_to_reach(r, 0.03).seconds for r in ngp] == [20, 24, 44]
    assert reach_cell(ngp, 0.03) == "24 s [20–44]"
    # X = 0.017: seeds 0 and 1 only at their final figures (80 s, 90 s); seed 2 never (0.02)
    assert time_to_reach(ngp[2], 0.017).reason == "not reached in 85 s"
    assert reach_cell(ngp, 0.017) == "90 s [80–90] (2/3 seeds)"
    # AG: two seeds diverged, the third reaches 0.03 at 5 s: the median seed did not
    assert reach_cell(ag, 0.03) == "— diverged; 1/3 seeds did"
    assert reach_cell(ngp, 0.001) == "— not reached in 90 s"
    with store:
        build_report(plan, store, out)
    md = (out / "tables" / "time_to.md").read_text()
    assert "| NG+P | **24 s [20–44]** | **90 s [80–90] (2/3 seeds)** | 0/3 |" in md
    assert "| AG | — diverged; 1/3 seeds did | — diverged; 1/3 seeds did | 2/3 |" in md
    csv = (out / "tables" / "time_to.csv").read_text().splitlines()
    assert csv[0] == "scope,variant,target,median_s,seeds,text"
    assert csv[1] == "sphere,NG+P,0.03,24.0,3,24 s [20–44]"
    assert (out / "charts" / "geometry-sphere.png").is_file()


def test_default_targets_are_the_references_final_quantiles(tmp_path):
    plan, store, _ = _hand_store(tmp_path)
    res = _results(plan, store)
    # NG+P's curves stop short of the final step, so they end at the final chamfers 0.015,
    # 0.016, 0.020: quantiles 1, 0.5, 0 = 0.020, 0.016, 0.015
    assert targets(plan.matrix, "sphere", "sphere", res) == [0.02, 0.016, 0.015]
    store.close()


def test_default_targets_are_in_the_curves_definition(tmp_path):
    from ablations.report.curves import curve_end

    (tmp_path / "m.yaml").write_text(CURVES_MATRIX)
    m = parse_matrix(tmp_path / "m.yaml")
    # two curves that reach the final step (100) above the final figure, as recon's do (a coarser
    # mesh, a GT subsample); one that stops short, whose end is its final figure
    runs = [
        Result("NG+P", "sphere", 0, "ok", {"chamfer": 0.020, "curve": _curve((10, 0.03))
               + [{"step": 100, "train_s": 50.0, "chamfer": 0.0214}]}, {"train_s": 50.0,
               "steps": 100}),
        Result("NG+P", "sphere", 1, "ok", {"chamfer": 0.030, "curve": [{"step": 100,
               "train_s": 60.0, "chamfer": 0.0321}]}, {"train_s": 60.0, "steps": 100}),
        Result("NG+P", "sphere", 2, "ok", {"chamfer": 0.025, "curve": _curve((10, 0.04))},
               {"train_s": 70.0, "steps": 100}),
    ]  # fmt: skip
    assert [curve_end(r) for r in runs] == [0.0214, 0.0321, 0.025]
    assert targets(m, "sphere", "sphere", runs) == [0.0321, 0.025, 0.0214]
    # each seed reaches its own end (by hand: the first point at or below the target)
    # 0.0321: seed 0 at 10 s (0.03), seed 1 at 60 s, seed 2 at 70 s: median 60
    # 0.025: seed 0 at 50 s, seed 2 at 70 s (its final 0.025), seed 1 never: median 70
    # 0.0214: seed 0 alone, at 50 s: the median seed does not
    cells = [reach_cell(runs, x) for x in (0.0321, 0.025, 0.0214)]
    assert cells == ["60 s [10–70]", "70 s [50–70] (2/3 seeds)",
                     "— not reached in 70 s; 1/3 seeds did"]  # fmt: skip


def test_target_columns_never_read_alike():
    from ablations.report.curves import target_labels

    # two seeds' curves ending 2e-6 apart (the paper matrix's NG+P on csg-object)
    assert target_labels([0.032324, 0.032322, 0.03046]) == ["0.032324", "0.032322", "0.03046"]
    assert target_labels([0.0321, 0.025]) == ["0.0321", "0.025"]


def test_the_geometry_chart_goes_logarithmic_where_the_curves_span_decades(tmp_path):
    from ablations.report import charts

    plan, store, _ = _hand_store(tmp_path)
    res = _results(plan, store)  # chamfer 0.06 at the start of NG+P's curves, 0.01 at AG's end
    scene = plan.matrix.scenes[0]
    fig = charts._geometry(res, plan.matrix, scene, None)
    assert fig.axes[0].get_yscale() == "log" and fig.axes[0].get_xscale() == "log"
    flat = [replace(r, metrics={**r.metrics, "curve": []}) for r in res]  # final points only
    fig = charts._geometry(flat, plan.matrix, scene, None)  # 0.01-0.02: stays linear
    assert fig.axes[0].get_yscale() == "linear"
    assert charts._spans_decades([0.3, 0.02]) and not charts._spans_decades([0.05, 0.02, 0.0])
    labels = [charts._log_minor_label(v) for v in (0.02, 0.03, 0.04, 0.05, 0.07, 0.2, 3.0)]
    assert labels == ["0.02", "0.03", "", "0.05", "", "0.2", "3"]
    store.close()


def test_band_is_the_median_and_range_entry_by_entry(tmp_path):
    plan, store, _ = _hand_store(tmp_path)
    b = band(_results(plan, store), "NG+P")
    store.close()
    # entry 0: seed 2 has no surface yet -> the median of seeds 0 and 1
    assert (b.t[0], b.median[0], b.lo[0], b.hi[0]) == (11.0, pytest.approx(0.055), 0.05, 0.06)
    assert (b.t[1], b.median[1], b.lo[1], b.hi[1]) == (22.0, 0.03, 0.025, 0.04)
    # the final figures come after the curves (steps 100 > 30): median time 85, chamfer 0.016
    assert (b.t[3], b.median[3], b.lo[3], b.hi[3]) == (85.0, 0.016, 0.015, 0.02)
    assert b.seeds == 3 and len(b.t) == 4


# --- summary and progress ---


@pytest.mark.parametrize(
    ("v", "ref", "hib", "expected"),
    [
        (Stat(0.0155, 0.0002, 3), Stat(0.0185, 0.0003, 3), False, "better"),  # 0.0030 > 0.0005
        (Stat(0.0188, 0.0004, 3), Stat(0.0185, 0.0003, 3), False, "within seed spread"),
        (Stat(0.0200, 0.0004, 3), Stat(0.0185, 0.0003, 3), False, "worse"),  # 0.0015 > 0.0007
        (Stat(0.60, 0.01, 3), Stat(0.70, 0.02, 3), True, "worse"),  # F1: higher is better
        (Stat(0.02, None, 1), Stat(0.0185, 0.0003, 3), False, "one seed: no spread"),
        (Stat(None, None, 0), Stat(0.0185, 0.0003, 3), False, "no result"),
    ],
)
def test_verdict_rule(v, ref, hib, expected):
    assert verdict(v, ref, hib) == expected


def test_progress_on_a_non_terminal_is_plain_lines():
    from types import SimpleNamespace as S

    buf = io.StringIO()
    p = Progress(total=3, initial=1, workers=2, enabled=True, stream=buf)
    spec = S(run_id="a", variant="NG+P", scene_key="bowl", seed=2)
    p.start(1, spec)
    p.finish(spec, RunOutcome("failed", "RuntimeError: boom", wall_s=12.4))
    p.say("report: tables")
    p.close()
    lines = buf.getvalue().splitlines()
    assert "\r" not in buf.getvalue()
    assert re.fullmatch(
        r"ablate: start NG\+P · bowl · seed 2 on worker 2 at \d\d:\d\d:\d\d", lines[0]
    )
    assert lines[1] == "ablate: [2/3] failed NG+P · bowl · seed 2 in 12 s (RuntimeError: boom)"
    assert lines[2] == "report: tables"


def test_progress_on_a_terminal_has_a_line_per_worker():
    from types import SimpleNamespace as S

    class Tty(io.StringIO):
        def isatty(self):
            return True

    buf = Tty()
    p = Progress(total=2, initial=0, workers=2, enabled=True, stream=buf)
    spec = S(run_id="a", variant="MS", scene_key="thin-rods", seed=1)
    p.start(1, spec)
    assert p.worker_bars[1].desc.startswith("worker 2: MS · thin-rods · seed 1 (since ")
    p.finish(spec, RunOutcome("ok"))
    assert p.worker_bars[1].desc == "worker 2: idle" and p.bar.n == 1
    p.close()
