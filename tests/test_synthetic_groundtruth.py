"""GT mesh (near-surface marching cubes vs dense), GT points on f = 0, the invisible cache."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

import synthetic
from synthetic import groundtruth
from synthetic.groundtruth import ground_truth, marching_cubes_sdf, project_to_surface


def dense_marching_cubes(sdf, bbox: np.ndarray, resolution: int) -> np.ndarray:
    """Slow twin: evaluate every grid vertex, one marching-cubes call. Returns vertices [V, 3]."""
    from skimage.measure import marching_cubes

    n, spacing = groundtruth._grid(bbox, resolution)
    axes = [bbox[0][i] + np.arange(n[i] + 1) * spacing[i] for i in range(3)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3).astype(np.float32)
    vol = groundtruth._eval(sdf, grid).reshape(*(n + 1))
    v, _, _, _ = marching_cubes(vol, 0.0, gradient_direction="descent")
    return bbox[0] + v * spacing


def sort_rows(a: np.ndarray) -> np.ndarray:
    return a[np.lexsort(a.T[::-1])]


def test_sphere_mesh_is_on_the_surface_and_outward():
    sphere = synthetic.load_scene("sphere", {"objects.0.radius": 0.7})
    v, f = marching_cubes_sdf(sphere.sdf, np.asarray(sphere.bbox), 64)
    assert np.abs(np.linalg.norm(v, axis=1) - 0.7).max() < 2e-3
    import trimesh

    mesh = trimesh.Trimesh(v, f, process=False)
    assert mesh.is_watertight  # slabs welded into one closed surface
    assert mesh.volume == pytest.approx(4 / 3 * math.pi * 0.7**3, rel=0.01)  # > 0: outward


def test_near_surface_marching_cubes_equals_the_dense_twin():
    scene = synthetic.load_scene("csg-object")
    bbox = np.asarray(scene.bbox)
    fast, _ = marching_cubes_sdf(scene.sdf, bbox, 48)
    slow = dense_marching_cubes(scene.sdf, bbox, 48)
    slow_unique = np.unique(np.round(slow, 9), axis=0)
    assert fast.shape == slow_unique.shape
    assert np.abs(sort_rows(np.round(fast, 9)) - sort_rows(slow_unique)).max() < 1e-9


def test_empty_scene_region_gives_an_empty_mesh():
    far = lambda p: p.norm(dim=-1) - 0.1 + 5.0  # noqa: E731 - a surface-free SDF
    v, f = marching_cubes_sdf(far, np.array([[-1.0] * 3, [1.0] * 3]), 16)
    assert v.shape == (0, 3) and f.shape == (0, 3)


def test_newton_projection_lands_on_the_zero_level_set():
    scene = synthetic.load_scene("csg-object")
    gen = np.random.default_rng(0)
    start = gen.uniform(-0.8, 0.8, size=(400, 3))
    with torch.no_grad():
        near = np.abs(scene.sdf(torch.from_numpy(start)).numpy()) < 0.05
    # Starts up to 0.05 off the surface, some in a thin wall between two cuts where the CSG
    # distance is only a bound: 20 steps bring every point within 1e-5 (GT starts are ~1e-6 off).
    pts, res = project_to_surface(scene.sdf, start[near], 20)
    assert near.sum() > 20 and res.max() < 1e-5
    sphere = lambda p: p.norm(dim=-1) - 1.0  # noqa: E731
    one, res1 = project_to_surface(sphere, np.array([[2.0, 0.0, 0.0]]), 1)
    assert np.allclose(one, [[1.0, 0.0, 0.0]]) and res1[0] < 1e-12


def test_ground_truth_is_cached_and_the_cache_is_invisible(tmp_path, monkeypatch):
    monkeypatch.setenv("SURFBENCH_CACHE", str(tmp_path))
    scene = synthetic.load_scene("csg-object", {"gt.mesh_resolution": 32, "gt.points": 500})
    mesh, pts, info = ground_truth(scene)
    assert list(tmp_path.glob("gt/*.npz")) and info["gt_points"] + info["gt_points_dropped"] == 500
    with torch.no_grad():
        assert scene.sdf(torch.from_numpy(pts)).abs().max() < 1e-5
    monkeypatch.setattr(groundtruth, "_build", lambda s: pytest.fail("cache not used"))
    mesh2, pts2, info2 = ground_truth(scene)
    assert info2 == info and pts2.dtype == pts.dtype and np.array_equal(pts, pts2)
    assert np.array_equal(mesh.vertices, mesh2.vertices) and np.array_equal(mesh.faces, mesh2.faces)
    other = synthetic.load_scene("csg-object", {"gt.mesh_resolution": 40, "gt.points": 500})
    assert other.geometry_key() != scene.geometry_key()


@pytest.mark.scan
def test_mesh_scene_gt_is_the_normalised_input_mesh(tmp_path, monkeypatch):
    monkeypatch.setenv("SURFBENCH_CACHE", str(tmp_path))
    scene = synthetic.load_scene("bunny", {"gt.points": 200})
    mesh, pts, info = ground_truth(scene)
    assert info["gt_mesh_source"] == "input_mesh" and info["gt_mesh_resolution"] is None
    assert len(mesh.vertices) == 35947 and len(mesh.faces) == 69451
    assert np.abs(mesh.vertices).max() == pytest.approx(0.9)  # margin 0.1 in [-1, 1]^3
    assert len(pts) == 200
