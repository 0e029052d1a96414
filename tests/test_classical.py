"""The classical baselines (classical/) against a sphere's analytic surface: the visual hull of
its masks, TSDF fusion and screened Poisson of its exact depths, and the command line."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

import synthetic
from classical import poisson_mesh, tsdf_mesh, visual_hull
from classical.fusion import FusionConfig
from data import save_dataset
from recon.prior.mvs import MVSPrior

R = 0.8  # the sphere scene's radius
SMALL = {"image.width": 96, "image.height": 96, "cameras.views": 16, "cameras.test_views": 2,
         "gt.mesh_resolution": 96, "gt.points": 20000}  # fmt: skip


@pytest.fixture(scope="module")
def sphere():
    return synthetic.render(synthetic.load_scene("sphere", SMALL))


def radial_error(mesh) -> np.ndarray:
    """|‖x‖ − R| at 20k points on the mesh: the distance to the exact sphere."""
    return np.abs(np.linalg.norm(mesh.sample(20_000, seed=0), axis=1) - R)


def exact_prior(ds) -> MVSPrior:
    """The exact z-depth and normals of every other training view, as an MVS prior."""
    views = list(ds.train_ids)[::2]
    depth = ds.depth[views]
    mask = np.isfinite(depth)
    normal = ds.normals[views] if ds.normals is not None else np.zeros((*depth.shape, 3))
    return MVSPrior(views, np.where(mask, depth, np.nan).astype(np.float32),
                    normal.astype(np.float32), np.zeros_like(depth), mask, 0.01)  # fmt: skip


def test_the_visual_hull_contains_the_sphere_and_lies_close_to_it(sphere):
    mesh = visual_hull(sphere, resolution=96)
    assert mesh.is_watertight and mesh.volume > 0  # closed, facing outwards
    # a hull holds the object: its volume is at least the sphere's, to the voxels' rounding
    assert mesh.volume > 0.98 * (4 / 3) * np.pi * R**3
    err = radial_error(mesh)
    assert err.mean() < 0.02 and np.median(err) < 0.015, (err.mean(), np.median(err))


def test_the_visual_hull_needs_masks(sphere):
    import dataclasses

    with pytest.raises(ValueError, match="no masks"):
        visual_hull(dataclasses.replace(sphere, masks=None))


def test_tsdf_fusion_of_exact_depths_is_the_sphere(sphere):
    mesh = tsdf_mesh(sphere, exact_prior(sphere), FusionConfig(voxels=128))
    err = radial_error(mesh)
    assert err.mean() < 0.01 and np.percentile(err, 95) < 0.03, (err.mean(), np.percentile(err, 95))
    lo, hi = sphere.bbox
    assert (mesh.vertices >= lo).all() and (mesh.vertices <= hi).all()


def test_poisson_of_exact_points_and_normals_is_the_sphere(sphere):
    mesh = poisson_mesh(sphere, exact_prior(sphere), FusionConfig(poisson_depth=7))
    err = radial_error(mesh)
    assert err.mean() < 0.01 and np.percentile(err, 95) < 0.03, (err.mean(), np.percentile(err, 95))


def test_poisson_refuses_an_empty_prior(sphere):
    prior = exact_prior(sphere)
    prior.mask[:] = False
    with pytest.raises(ValueError, match="too few"):
        poisson_mesh(sphere, prior, FusionConfig())


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "classical", *args], capture_output=True,
                          text=True, timeout=300)  # fmt: skip


def test_the_command_line_writes_the_mesh_and_its_own_seconds(sphere, tmp_path):
    data = save_dataset(sphere, tmp_path / "data", "nerf")
    out = tmp_path / "out"
    done = _cli("hull", "--data", str(data), "--out", str(out), "--hull-resolution", "64")
    assert done.returncode == 0, done.stderr
    assert (out / "mesh.ply").is_file()
    assert json.loads((out / "method.json").read_text())["train_s"] > 0


def test_the_command_line_says_what_is_wrong_in_one_line(tmp_path):
    done = _cli("hull", "--data", str(tmp_path / "nothing"), "--out", str(tmp_path / "o"))
    assert done.returncode == 2 and "Traceback" not in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1


@pytest.mark.slow
def test_light_mvs_and_tsdf_reconstruct_csg_object(tmp_path):
    """The whole baseline on the bundled default: the light prior from SfM, TSDF fused (the
    figure docs/methods.md quotes is its accuracy on the default views)."""
    from classical.fusion import mvs_depths
    from eval.geometry import evaluate_mesh

    ds = synthetic.render(synthetic.load_scene("csg-object"))
    prior, _build_s = mvs_depths(ds, FusionConfig())
    rec = evaluate_mesh(tsdf_mesh(ds, prior, FusionConfig()), ds.gt_mesh, protocol="synthetic")
    assert rec["acc"] < 0.05 and rec["f1"] > 0.3, rec


def test_the_matrices_name_the_baselines_current_version():
    """A matrix runs `python -m classical` under classical.VERSION (its run ids hash it): a
    change that moves a result raises the version, and every matrix follows."""
    from pathlib import Path

    from ablations.matrix.model import parse_matrix
    from classical import VERSION

    root = Path(__file__).resolve().parents[1]
    files = [*(root / "ablations" / "matrices").glob("*.yaml"), root / "examples" / "methods.yaml"]
    named = [v for f in files for v in parse_matrix(f).variants
             if v.method is not None and "-m classical" in v.method.run]  # fmt: skip
    assert len(named) >= 5 and {v.method.version for v in named} == {VERSION}
