from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from recon.extract import dense_sdf_grid, extract_mesh, grid_points, sparse_sdf_grid
from recon.fields import Frame


def sphere(x: torch.Tensor) -> torch.Tensor:
    return x.norm(dim=-1) - 0.6


def box(x: torch.Tensor) -> torch.Tensor:
    q = x.abs() - torch.tensor([0.5, 0.3, 0.4])
    return q.clamp_min(0).norm(dim=-1) + q.amax(-1).clamp_max(0)


def test_grid_points_order():
    p = grid_points(3)
    assert p.shape == (27, 3)
    torch.testing.assert_close(p[1], torch.tensor([-1.0, -1.0, 0.0]))  # z varies fastest
    torch.testing.assert_close(p[9], torch.tensor([0.0, -1.0, -1.0]))


@pytest.mark.parametrize("fn", [sphere, box])
@pytest.mark.parametrize("res", [33, 70])
def test_sparse_grid_equals_dense_near_the_surface(fn, res):
    a = dense_sdf_grid(fn, res)
    b = sparse_sdf_grid(fn, res, block=8)
    assert (np.sign(a) == np.sign(b)).all()
    near = np.abs(a) < 4 * 2 / (res - 1)
    np.testing.assert_array_equal(a[near], b[near])


def test_sphere_mesh_in_world_units():
    frame = Frame((1.0, -2.0, 0.5), 2.0)
    mesh = extract_mesh(sphere, frame, resolution=64)
    assert mesh.is_watertight and mesh.volume > 0  # outward normals
    r = np.linalg.norm(mesh.vertices - np.array([1.0, -2.0, 0.5]), axis=1)
    np.testing.assert_allclose(r, 1.2, atol=0.01)  # radius 0.6 in the MLP frame x scale 2
    assert mesh.volume == pytest.approx(4 / 3 * math.pi * 1.2**3, rel=0.01)


def test_largest_component_filter():
    def two(x):
        a = (x - torch.tensor([0.5, 0.0, 0.0])).norm(dim=-1) - 0.3
        b = (x + torch.tensor([0.5, 0.0, 0.0])).norm(dim=-1) - 0.1
        return torch.minimum(a, b)

    frame = Frame((0.0, 0.0, 0.0), 1.0)
    both = extract_mesh(two, frame, resolution=48, keep_largest=False)
    big = extract_mesh(two, frame, resolution=48, keep_largest=True)
    assert len(both.split(only_watertight=False)) == 2
    assert big.bounds[0][0] > 0.1  # only the sphere at x = +0.5 remains


def test_no_surface_raises():
    frame = Frame((0.0, 0.0, 0.0), 1.0)
    with pytest.raises(ValueError, match="no zero crossing"):
        extract_mesh(lambda x: x.norm(dim=-1) + 1.0, frame, resolution=16)
    with pytest.raises(ValueError, match="NaN"):
        extract_mesh(lambda x: x[:, 0] * float("nan"), frame, resolution=16)
