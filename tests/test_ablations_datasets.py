"""Datasets as matrix scenes: entries with `data`, where their paths are found, what a missing
folder does (exit 2 before anything runs; --dry-run lists it), the data's part in the run id,
the bundled DTU matrix, and the whole DTU path on a DTU-shaped fixture with the real trainer."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import scipy.io
import trimesh
from test_ablations_stub import StubTrainer

from ablations.cli import main
from ablations.matrix.model import BUNDLED_DIR, MatrixError, parse_matrix
from ablations.matrix.plan import NO_DATA_ID, build_plan
from ablations.run.runner import run_matrix
from ablations.store import Store

STUB = "test_ablations_stub:StubTrainer"


def matrix(scenes: str, name: str = "ds", variants: str = "  - {id: NG+P}\n  - {id: NG, "
           "overrides: {schedule.progressive: false}}\n") -> str:  # fmt: skip
    return (
        f"name: {name}\nbase: {{train.steps: 3}}\nvariants:\n{variants}reference: NG+P\n"
        f"scenes:\n{scenes}seeds: [0]\nmetrics: [chamfer, mask_iou]\n"
    )


def idr_folder(root: Path, name: str = "scan24") -> Path:
    """A folder the stub takes as IDR (its run ignores the contents)."""
    folder = root / name
    (folder / "image").mkdir(parents=True)
    np.savez(folder / "cameras_sphere.npz", world_mat_0=np.eye(4))
    (folder / "image" / "000000.png").write_bytes(b"png")
    return folder


def write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "m.yaml"
    p.write_text(text)
    return p


# --- the entry and its paths --------------------------------------------------------------------


def test_paths_are_relative_to_the_matrix_file_or_to_surfbench_data(tmp_path, monkeypatch):
    idr_folder(tmp_path / "here")
    idr_folder(tmp_path / "root", "scan37")
    monkeypatch.setenv("SURFBENCH_DATA", str(tmp_path / "root"))
    text = matrix(
        "  - {name: dtu24, data: here/scan24, format: idr, image: {downscale: 4}}\n"
        "  - {name: dtu37, data: scan37, image: {max_side: 400}}\n  - sphere\n"
    )
    m = parse_matrix(write(tmp_path, text))
    a, b, c = m.scenes
    assert a.data.path == (tmp_path / "here" / "scan24").resolve() and a.data.downscale == 4
    assert b.data.path == (tmp_path / "root" / "scan37").resolve() and b.data.max_side == 400
    assert a.key == "dtu24" and a.data.format == "idr" and b.data.format is None
    assert c.data is None and a.data.protocol == "synthetic"
    plan = build_plan(m.path, StubTrainer())
    assert plan.runs[0].data["path"] == str(a.data.path) and plan.runs[0].data["downscale"] == 4
    assert plan.runs[-1].data is None and len(plan.runs) == 6


def test_a_missing_folder_fails_the_whole_matrix_before_anything_runs(
    tmp_path, capsys, monkeypatch
):
    calls = tmp_path / "calls.txt"
    monkeypatch.setenv("SURFBENCH_STUB_CALLS", str(calls))
    path = write(tmp_path, matrix("  - sphere\n  - {name: dtu24, data: nowhere/scan24}\n"))
    rc = main(["--matrix", str(path), "--out", str(tmp_path / "out"), "--trainer", STUB,
               "--no-progress"])  # fmt: skip
    err = capsys.readouterr().err
    assert rc == 2 and not calls.exists()  # nothing ran, not even the synthetic scene
    assert "scenes[1] (dtu24): data 'nowhere/scan24': no such folder" in err
    assert str(tmp_path / "nowhere" / "scan24") in err and "Traceback" not in err


def test_dry_run_without_the_data_says_what_is_missing(tmp_path, capsys, monkeypatch):
    monkeypatch.delenv("SURFBENCH_DATA", raising=False)
    text = matrix(
        "  - {name: dtu24, data: scan24, protocol: dtu, gt: {points: stl024_total.ply, "
        "obs_mask: ObsMask24_10.mat, plane: Plane24.mat}}\n"
    )
    path = write(tmp_path, text)
    rc = main(["--matrix", str(path), "--out", str(tmp_path / "o"), "--trainer", STUB, "--dry-run"])
    out = capsys.readouterr().out
    assert rc == 0 and f"{NO_DATA_ID}" in out and "missing data (4;" in out
    assert "scenes[0] (dtu24): data 'scan24': no such folder" in out
    assert "gt.obs_mask: no such file" in out and "$SURFBENCH_DATA is not set" in out


def test_narrowed_to_scenes_that_are_there(tmp_path):
    idr_folder(tmp_path)
    text = matrix("  - {name: dtu24, data: scan24}\n  - {name: dtu37, data: scan37}\n")
    with pytest.raises(MatrixError, match="dtu37"):
        build_plan(write(tmp_path, text), StubTrainer())
    plan = build_plan(tmp_path / "m.yaml", StubTrainer(), scenes=["dtu24"])
    assert [r.scene for r in plan.selected] == ["dtu24", "dtu24"]
    assert plan.missing and "dtu37" in plan.missing[0]


@pytest.mark.parametrize(
    ("entry", "match"),
    [
        ("{name: sphere, image: {downscale: 2}}", r"scenes\[0\]\.image: applies to a dataset"),
        ("{name: d, data: x, overrides: {image.width: 8}}", r"scenes\[0\]\.overrides: a dataset"),
        ("{name: d, data: x, protocol: dtu}", r"scenes\[0\]\.gt: protocol dtu needs gt.points"),
        ("{name: d, data: x, gt: {points: p.ply, plane: P.mat}}", r"gt\.plane: belongs to"),
        ("{name: d, data: x, image: {downscale: 0.5}}", r"image\.downscale"),
        ("{name: d, data: x, format: ply}", r"scenes\[0\]\.format"),
        ("{name: d, data: x, gt: {}}", r"scenes\[0\]\.gt: needs `points` or `mesh`"),
        ("{name: 'd d', data: x}", r"scenes\[0\]\.name: 'd d' must be a word"),
    ],
)
def test_entry_problems_name_their_yaml_path(tmp_path, entry, match):
    with pytest.raises(MatrixError, match=match):
        parse_matrix(write(tmp_path, matrix(f"  - {entry}\n")))


def test_a_layout_the_trainer_cannot_read_is_a_problem_before_running(tmp_path):
    (tmp_path / "scan24").mkdir()  # no cameras
    with pytest.raises(MatrixError, match=r"scenes\[0\]\.data: .*reads IDR folders"):
        build_plan(write(tmp_path, matrix("  - {name: dtu24, data: scan24}\n")), StubTrainer())


def test_a_trainer_that_does_not_read_datasets(tmp_path):
    class Plain(StubTrainer):
        validate_data = None

    idr_folder(tmp_path)
    with pytest.raises(MatrixError, match=r"dtu24\): this trainer does not read datasets"):
        build_plan(write(tmp_path, matrix("  - {name: dtu24, data: scan24}\n")), Plain())


def test_the_run_id_follows_the_data(tmp_path):
    folder = idr_folder(tmp_path)
    path = write(tmp_path, matrix("  - {name: dtu24, data: scan24}\n  - sphere\n"))
    first = [r.run_id for r in build_plan(path, StubTrainer()).runs]
    assert first == [r.run_id for r in build_plan(path, StubTrainer()).runs]
    np.savez(folder / "cameras_sphere.npz", world_mat_0=2 * np.eye(4))  # a new calibration
    second = [r.run_id for r in build_plan(path, StubTrainer()).runs]
    assert second[:2] != first[:2] and second[2:] == first[2:]  # the synthetic scene keeps its ids
    path.write_text(matrix("  - {name: dtu24, data: scan24, image: {downscale: 2}}\n  - sphere\n"))
    third = [r.run_id for r in build_plan(path, StubTrainer()).runs]
    assert third[:2] != second[:2] and third[2:] == first[2:]
    assert "fingerprint" in build_plan(path, StubTrainer()).runs[0].context["data"]


def test_the_bundled_dtu_matrix_dry_runs_without_the_data(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("SURFBENCH_DATA", str(tmp_path / "empty"))
    rc = main(["--matrix", "dtu", "--out", str(tmp_path / "o"), "--dry-run"])
    out = capsys.readouterr().out
    m = parse_matrix(BUNDLED_DIR / "dtu.yaml")
    scans = [24, 37, 40, 55, 63, 65, 69, 83, 97, 105, 106, 110, 114, 118, 122]
    assert rc == 0 and [s.name for s in m.scenes] == [f"dtu{n}" for n in scans]
    assert all(s.data.downscale == 4 and s.data.protocol == "dtu" for s in m.scenes)
    rows = [line for line in out.splitlines() if line.startswith(NO_DATA_ID)]
    assert len(rows) == len(m.variants) * len(m.scenes) * len(m.seeds)
    assert "missing data (60;" in out  # 15 folders and 45 GT files
    assert {v.id for v in m.variants} >= {"NG+P", "NG", "AG+P", "AG", "MS", "MS-nocc"}


# --- the whole path on a DTU-shaped fixture -----------------------------------------------------


MM = 10.0  # the fixture's world unit in millimetres


@pytest.fixture(scope="module")
def dtu_root(tmp_path_factory) -> Path:
    """DTU's layout from a synthetic scene, in mm: the NeuS folder scan24/ (an IDR export
    without surfbench.json), Points/stl/stl024_total.ply, ObsMask/ObsMask24_10.mat (ObsMask,
    BB, Res) and ObsMask/Plane24.mat (P) with every GT point above the plane."""
    import synthetic
    from data import save_dataset

    root = tmp_path_factory.mktemp("dtu")
    scene = synthetic.load_scene(
        "sphere", {"image.width": 32, "image.height": 32, "cameras.views": 10,
                   "cameras.test_views": 2, "gt.mesh_resolution": 64},
    )  # fmt: skip
    ds = synthetic.render(scene)
    ds.c2w[:, :3, 3] *= MM
    ds.bbox = ds.bbox * MM
    gt = np.asarray(ds.gt_points, dtype=np.float64) * MM
    ds.gt_mesh, ds.gt_points, ds.depth, ds.ray_depth, ds.normals = None, None, None, None, None
    folder = save_dataset(ds, root / "scan24", "idr")
    (folder / "surfbench.json").unlink()
    (root / "Points" / "stl").mkdir(parents=True)
    trimesh.PointCloud(gt).export(root / "Points" / "stl" / "stl024_total.ply")
    (root / "ObsMask").mkdir()
    res = 0.5  # mm
    bb = np.stack([gt.min(0) - 2.0, gt.max(0) + 2.0])
    shape = np.ceil((bb[1] - bb[0]) / res).astype(int) + 1
    obs = np.ones(shape, dtype=np.uint8)
    obs[:, :, : shape[2] // 2] = 0  # the lower half unobserved: accuracy drops what lies there
    scipy.io.savemat(root / "ObsMask" / "ObsMask24_10.mat", {"ObsMask": obs, "BB": bb, "Res": res})
    plane = np.array([[0.0], [0.0], [1.0], [-(gt[:, 2].min() - 1.0)]])
    scipy.io.savemat(root / "ObsMask" / "Plane24.mat", {"P": plane})
    return root


TINY = (
    "{device: cpu, encoding.levels: 4, encoding.log2_table_size: 12, encoding.finest_resolution: "
    "128, schedule.start_levels: 2, schedule.level_every: 2, sdf.init_radius: 0.5, "
    "sampling.grid_resolution: 16, sampling.march_steps: 32, train.steps: 6, "
    "train.rays_per_batch: 64, extract.resolution: 48, curve.enabled: false, "
    "eval.test_views: 1, eval.chunk_rays: 512}"
)


def test_dtu_figures_in_mm_end_to_end(dtu_root, tmp_path, monkeypatch):
    """A dataset entry with DTU's GT through the real trainer: metrics.json holds the dtu
    protocol's figures, equal to recon-eval --protocol dtu on the run's mesh with the same
    files; the mesh lies inside the NeuS sphere; the report says the masks went unused."""
    from eval.geometry import evaluate_mesh

    monkeypatch.setenv("SURFBENCH_DATA", str(dtu_root))
    text = (
        f"name: dtu-fixture\nbase: {TINY}\nvariants:\n  - {{id: NG+P}}\n"
        "scenes:\n  - {name: dtu24, data: scan24, format: idr, image: {downscale: 2}, "
        "protocol: dtu, gt: {points: Points/stl/stl024_total.ply, "
        "obs_mask: ObsMask/ObsMask24_10.mat, plane: ObsMask/Plane24.mat}}\n"
        "seeds: [0]\nmetrics: [chamfer, acc, comp, mask_iou]\n"
    )
    out = tmp_path / "out"
    summary = run_matrix(write(tmp_path, text), out, progress=False)
    assert summary.counts == {"ok": 1}
    with Store(out / "results.sqlite", readonly=True) as store:
        (rec,) = store.runs().values()
    m = rec.metrics
    assert m["protocol"] == "dtu" and m["protocol_params"]["obs_mask"]["res"] == 0.5
    assert m["status"] == "ok" and m["masks"] == "unused" and 0 <= m["mask_iou"] <= 1
    assert m["data"]["hw"] == [16, 16] and m["data"]["read_hw"] == [32, 32]
    mesh = trimesh.load(out / rec.run_dir / "mesh.ply", process=False)
    direct = evaluate_mesh(
        mesh, str(dtu_root / "Points" / "stl" / "stl024_total.ply"), protocol="dtu",
        obs_mask=str(dtu_root / "ObsMask" / "ObsMask24_10.mat"),
        plane=str(dtu_root / "ObsMask" / "Plane24.mat"),
    )  # fmt: skip
    for k in ("acc", "comp", "chamfer", "f1"):  # mesh.ply holds float32 vertices: 1e-6
        assert m[k] == pytest.approx(direct[k], rel=1e-6), k
    recorded = json.loads((out / rec.run_dir / "metrics.json").read_text())["data"]
    assert recorded["path"] == str((dtu_root / "scan24").resolve())
    cams = np.load(dtu_root / "scan24" / "cameras_sphere.npz")
    scale = cams["scale_mat_0"]
    r = np.linalg.norm(mesh.vertices - scale[:3, 3], axis=1)
    assert r.max() <= scale[0, 0] * (1 + 1e-6) + 2 * 2 * scale[0, 0] * 1.05 / 47
    index = (out / "index.md").read_text()
    assert "Masks of the datasets' runs" in index and "dtu24 unused ×1" in index
