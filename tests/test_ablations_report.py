"""The report: files, --report-only rebuilding identical files from the store alone, the page in
headless Chromium (every table and image loads), and the normal-shaded pictures."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
import trimesh
from test_ablations_stub import StubTrainer

from ablations import run_matrix
from ablations.matrix import PictureSpec
from ablations.report.pictures import (
    camera_rays,
    frame_camera,
    preview_mesh,
    preview_path,
    render_normals,
    scene_picture,
)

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


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    root = tmp_path_factory.mktemp("report")
    (root / "m.yaml").write_text(MATRIX)
    summary = run_matrix(root / "m.yaml", root / "out", trainer=StubTrainer(), progress=False)
    return root, summary


def _report_files(out: Path) -> dict[str, bytes]:
    files = [p for d in REPORT_DIRS for p in (out / d).rglob("*") if p.is_file()]
    files += [out / "index.md", out / "index.html"]
    return {str(p.relative_to(out)): p.read_bytes() for p in files}


def test_report_files(report):
    root, summary = report
    out = root / "out"
    assert summary.report == out / "index.html" and summary.counts == {"ok": 8, "failed": 4}
    names = set(_report_files(out))
    for t in ("main", "cost"):
        assert {f"tables/{t}.md", f"tables/{t}.tex", f"tables/{t}.csv"} <= names
    bowl = summary.plan[-1].spec.scene_key
    charts = {"time", "params", "seeds", "curves-sphere", f"curves-{bowl}"}
    assert {f"charts/{c}.{ext}" for c in charts for ext in ("png", "svg")} <= names
    assert {"pictures/sphere.png", f"pictures/{bowl}.png"} <= names
    assert (out / "gt" / "sphere.ply").is_file()
    md = (out / "index.md").read_text()
    assert "| FAIL | — | — | — | — | 4/4 |" in md  # failures counted, not averaged
    assert re.search(r"- matrix: rep \(m\.yaml, sha256 [0-9a-f]{16}\)", md)
    assert "- runs: 12 planned; recorded: ok 8, failed 4; not run: 0" in md
    assert re.search(r"- git revision: ([0-9a-f]{40}|unknown)( \(dirty\))? \(12 runs\)", md)
    assert "![Training curves: sphere](charts/curves-sphere.png)" in md
    paired = (out / "tables" / "paired.md").read_text()
    assert "### All scenes (pairs of 2 scenes pooled): against NG+P" in paired
    assert "| FAIL | — | — | 4/4 |" in paired and "tables/paired.csv" in names
    parts = (out / "tables" / "parts.md").read_text()
    assert "### sphere: completeness per part (mean GT → prediction distance)" in parts
    assert "| objects[0]:sphere ↓ | fail |" in parts and (out / "tables" / "parts.csv").is_file()


def test_report_only_rebuilds_the_same_files_from_the_store(report, tmp_path, monkeypatch):
    root, _ = report
    out = tmp_path / "out"
    shutil.copytree(root / "out", out)
    before = _report_files(out)
    for d in REPORT_DIRS:
        shutil.rmtree(out / d)
    (out / "index.md").unlink()
    (out / "index.html").unlink()
    # as in a fresh checkout of a committed report: the full meshes are gone, the previews stay
    meshes = [p for p in out.rglob("*.ply") if not p.name.endswith(".preview.ply")]
    assert len(meshes) == 8 + 2  # 8 ok runs, 2 GT meshes
    previews = sorted(p.relative_to(out) for p in out.rglob("*.preview.ply"))
    assert len(previews) == 2 * 2 + 2  # seed 0 of each ok variant per scene, and each GT
    for p in meshes:
        p.unlink()
    calls = tmp_path / "calls.log"
    monkeypatch.setenv("SURFBENCH_STUB_CALLS", str(calls))
    s = run_matrix(root / "m.yaml", out, trainer=StubTrainer(), progress=False, report_only=True)
    assert (s.ran, s.skipped, s.left) == (0, 8, 4) and not calls.exists()  # 4 failed: due
    assert _report_files(out) == before


CHROMIUM = "/usr/bin/chromium"


def test_index_html_loads_every_table_and_image_in_chromium(report, tmp_path):
    if shutil.which(CHROMIUM) is None:
        # scripts/setup.sh installs it, so on CI a missing browser is a failure, not a skip
        if os.environ.get("CI"):
            pytest.fail(f"{CHROMIUM} is not installed (scripts/setup.sh should install it)")
        pytest.skip(f"{CHROMIUM} is not installed")
    root, _ = report
    page = root / "out" / "index.html"
    flags = [
        "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync",
        f"--user-data-dir={tmp_path / 'profile'}", "--virtual-time-budget=10000", "--dump-dom",
    ]  # fmt: skip
    dom = subprocess.run(
        [CHROMIUM, *flags, page.as_uri()], capture_output=True, text=True, timeout=120
    ).stdout
    n_img = len(re.findall(r"<img ", page.read_text()))
    assert n_img == 7  # time, params, seeds, 2 curves, 2 pictures
    assert f'data-images-loaded="{n_img}/{n_img}"' in dom
    # 3 tables (main, cost, paired) x (all scenes + 2 scenes) + parts (2 scenes x comp,
    # F1) + the runs table
    assert dom.count("<table") == 14 and dom.count("<tbody>") == 14
    assert "0.0103 ± 0.0004" in dom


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
    assert img[9, 16, 1] > 0.75 and img[22, 16, 1] < 0.25


def test_camera_rays_are_unit_and_an_empty_mesh_is_background():
    spec = PictureSpec(16, (1.0, 0.0, 0.0), (1.0, 0.0, 0.0))  # up parallel: a fallback up
    cam = frame_camera(np.zeros(3), np.ones(3), spec)
    origins, dirs = camera_rays(cam)
    assert origins.shape == dirs.shape == (16, 16, 3)
    assert np.allclose(np.linalg.norm(dirs, axis=-1), 1.0)
    assert abs(float(cam.up @ cam.forward)) < 1e-9
    empty = render_normals(np.zeros((0, 3)), np.zeros((0, 3), dtype=int), cam)
    assert np.all(empty == 1.0)


def test_scene_picture_without_any_mesh_writes_nothing(tmp_path):
    spec = PictureSpec(16, (1.0, -1.0, 1.0), (0.0, 0.0, 1.0))
    out = tmp_path / "p.png"
    assert not scene_picture([("A", None), ("B", tmp_path / "missing.ply")], None, spec, out)
    assert not out.exists()
    bad = tmp_path / "bad.ply"
    bad.write_text("not a mesh")
    mesh = tmp_path / "m.ply"
    trimesh.creation.box().export(mesh)
    assert scene_picture([("A", bad), ("B", mesh)], None, spec, out) and out.stat().st_size > 0


def test_preview_is_a_decimated_copy_written_once(tmp_path):
    sphere = trimesh.creation.icosphere(subdivisions=5, radius=0.5)  # 20480 faces
    full = tmp_path / "mesh.ply"
    sphere.export(full)
    prev = preview_mesh(full, max_faces=2000)
    assert prev == preview_path(full) == tmp_path / "mesh.preview.ply"
    small = trimesh.load(prev, process=False)
    assert 1000 < len(small.faces) <= 2000
    r = np.linalg.norm(small.vertices, axis=1)
    assert np.abs(r - 0.5).max() < 0.01  # decimation keeps the surface
    stamp = prev.stat().st_mtime_ns
    full.unlink()  # a fresh checkout: only the preview is there
    assert preview_mesh(full, max_faces=2000) == prev and prev.stat().st_mtime_ns == stamp
    tiny = tmp_path / "tiny.ply"
    trimesh.creation.box().export(tiny)
    assert len(trimesh.load(preview_mesh(tiny), process=False).faces) == 12  # copied as it is
    assert preview_mesh(tmp_path / "missing.ply") is None and preview_mesh(None) is None
    (tmp_path / "bad.ply").write_text("not a mesh")
    assert preview_mesh(tmp_path / "bad.ply") is None


def test_charts_of_a_partial_matrix_mark_the_empty_scenes(tmp_path, monkeypatch):
    from ablations.matrix import parse_matrix
    from ablations.report import charts
    from ablations.report.tables import Result

    (tmp_path / "m.yaml").write_text(MATRIX)
    m = parse_matrix(tmp_path / "m.yaml")
    cost = {"train_s": 2.0, "params": 10}
    runs = [(Result("NG+P", "sphere", s, "ok", {"chamfer": 0.01 + s}, cost), None) for s in (0, 1)]
    empty = []
    monkeypatch.setattr(charts, "_no_runs", empty.append)
    made = charts.make_charts(runs, m, tmp_path)
    assert [c.stem for c in made] == ["charts/time", "charts/params", "charts/seeds"]
    assert len(empty) == 3  # the bowl panel of each of the three charts, and nothing else
    assert (tmp_path / "charts" / "seeds.png").is_file()


def test_time_points_add_the_prior_build_where_it_is_recorded(tmp_path):
    from ablations.matrix import parse_matrix
    from ablations.report import charts
    from ablations.report.tables import Result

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
    # without `extra` the total is x; on x + prior AG no longer dominates NG+P
    assert [p[4] for p in charts._points(runs, m, "sphere", "train_s", "chamfer")] == [110.0, 90.0]
    assert charts.pareto_front([110.0, 140.0], [0.03, 0.01]) == [0, 1]
    assert charts.pareto_front([110.0, 90.0], [0.03, 0.01]) == [1]


def test_a_picture_shows_the_median_seed():
    from types import SimpleNamespace as R

    from ablations.report import representative

    def rec(seed, chamfer, f1=0.5):
        return R(seed=seed, metrics={"chamfer": chamfer, "f1": f1}, cost={})

    runs = [rec(0, 0.03), rec(1, 0.01), rec(2, 0.02)]
    assert representative(runs, "chamfer").seed == 2  # 0.01 < 0.02 < 0.03
    assert representative(runs[:2], "chamfer").seed == 1  # even count: the better middle one
    f1 = [rec(0, 0.0, 0.9), rec(1, 0.0, 0.5), rec(2, 0.0, 0.7)]
    assert representative(f1, "f1").seed == 2  # higher is better: 0.9 > 0.7 > 0.5
    assert representative([rec(3, float("nan")), rec(4, 0.02)], "chamfer").seed == 4
    assert representative([], "chamfer") is None
