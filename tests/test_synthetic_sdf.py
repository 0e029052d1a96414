"""Analytic SDF primitives, placement and CSG against hand-computed distances and normals."""

from __future__ import annotations

import math

import pytest
import torch

from synthetic import sdf
from synthetic.shapes import Box, Sphere, Subtraction, Torus

S2, S3, S5 = math.sqrt(2.0), math.sqrt(3.0), math.sqrt(5.0)


def pts(*rows: tuple[float, float, float]) -> torch.Tensor:
    return torch.tensor(rows, dtype=torch.float64)


def grad(fn, p: torch.Tensor) -> torch.Tensor:
    p = p.clone().requires_grad_(True)
    (g,) = torch.autograd.grad(fn(p).sum(), p)
    return g


def close(a: torch.Tensor, b, tol: float = 1e-9) -> bool:
    return torch.allclose(a, torch.as_tensor(b, dtype=a.dtype), atol=tol, rtol=0)


def test_sphere_values_and_normals():
    p = pts((2, 0, 0), (0, 0, 0), (0.6, 0.8, 0), (0, -3, 4))
    assert close(sdf.sphere(p, 1.0), [1.0, -1.0, 0.0, 4.0])
    q = pts((2, 0, 0), (0, -3, 4))
    assert close(grad(lambda x: sdf.sphere(x, 1.0), q), q / q.norm(dim=-1, keepdim=True))


def test_box_inside_outside_edge_corner():
    b = (1.0, 2.0, 3.0)
    p = pts((2, 0, 0), (0, 0, 0), (0.5, 0, 0), (2, 3, 0), (2, 3, 4), (1, 0, 0))
    assert close(sdf.box(p, b), [1.0, -1.0, -0.5, S2, S3, 0.0])
    g = grad(lambda x: sdf.box(x, b), pts((2, 0.1, 0.1), (2, 3, 0), (0, 0, 2.5)))
    assert close(g, [[1, 0, 0], [1 / S2, 1 / S2, 0], [0, 0, 1]])


def test_rounded_box():
    p = pts((2, 0, 0), (1, 0, 0), (2, 2, 2), (0, 0, 0))
    expected = [1.0, 0.0, S3 * 1.25 - 0.25, -1.0]
    assert close(sdf.rounded_box(p, (1, 1, 1), 0.25), expected)
    # Around a rounded edge the normal is radial from the edge's centre line (0.75, 0.75, z).
    g = grad(lambda x: sdf.rounded_box(x, (1, 1, 1), 0.25), pts((1.5, 1.5, 0)))
    assert close(g, [[1 / S2, 1 / S2, 0]])


def test_torus():
    p = pts((1, 0, 0), (0, 0, 0), (2, 0, 0), (1, 0, 1), (0, 0, 1))
    assert close(sdf.torus(p, 1.0, 0.25), [-0.25, 0.75, 0.75, 0.75, S2 - 0.25])
    g = grad(lambda x: sdf.torus(x, 1.0, 0.25), pts((2, 0, 0), (1, 0, 1), (0, -1.5, 0)))
    assert close(g, [[1, 0, 0], [0, 0, 1], [0, -1, 0]])


def test_capsule():
    a, b = (0, 0, 0), (0, 0, 2)
    p = pts((1, 0, 1), (0, 0, 3), (0, 0, -1), (0, 0, 1), (3, 0, -4))
    assert close(sdf.capsule(p, a, b, 0.5), [0.5, 0.5, 0.5, -0.5, 4.5])
    g = grad(lambda x: sdf.capsule(x, a, b, 0.5), pts((1, 0, 1), (0, 0, 3)))
    assert close(g, [[1, 0, 0], [0, 0, 1]])


def test_cylinder():
    p = pts((2, 0, 0), (0, 0, 2), (2, 0, 2), (0, 0, 0), (0.5, 0, 0.9), (1, 0, 0.5))
    assert close(sdf.cylinder(p, 1.0, 1.0), [1.0, 1.0, S2, -1.0, -0.1, 0.0])
    g = grad(lambda x: sdf.cylinder(x, 1.0, 1.0), pts((0.2, 0, 2), (0, 3, 0), (2, 0, 2)))
    assert close(g, [[0, 0, 1], [0, 1, 0], [1 / S2, 0, 1 / S2]])


def test_cone_caps_apex_rim_and_slant():
    # radius 1 at z = -1, apex (radius 0) at z = +1; slant normal in (rho, z) is (2, 1)/sqrt 5.
    def f(x):
        return sdf.cone(x, 1.0, 0.0, 1.0)

    off = 0.3
    slant_out = (0.5 + off * 2 / S5, 0, off / S5)
    p = pts((0, 0, 2), (0, 0, -2), (0, 0, 0), (2, 0, -1), (0.5, 0, 0), slant_out)
    assert close(f(p), [1.0, 1.0, -1 / S5, 1.0, 0.0, off])
    g = grad(f, pts(slant_out, (0, 0, -2), (0, 0, 2)))
    assert close(g, [[2 / S5, 0, 1 / S5], [0, 0, -1], [0, 0, 1]])


def test_plane_normalises_its_normal():
    p = pts((0, 0, 3), (5, 5, 0))
    assert close(sdf.plane(p, (0, 0, 2), 1.0), [2.0, -1.0])
    assert close(grad(lambda x: sdf.plane(x, (1, 1, 0), 0.0), p), [[1 / S2, 1 / S2, 0]] * 2)


def test_rotation_matrix_xyz_order():
    r = sdf.rotation_matrix((0, 0, 90))
    assert close(r @ torch.tensor([1.0, 0, 0], dtype=torch.float64), [0, 1, 0])
    r = sdf.rotation_matrix((90, 0, 90))  # x first: y -> z; then z about z stays z
    assert close(r @ torch.tensor([0, 1.0, 0], dtype=torch.float64), [0, 0, 1])
    assert close(r @ r.T, torch.eye(3, dtype=torch.float64))


def test_translated_rotated_scaled_shapes_keep_exact_distances():
    moved = Sphere(radius=0.5, translate=(1.0, 0.0, 0.0))
    assert close(moved(pts((2, 0, 0), (1, 0, 0))), [0.5, -0.5])
    turned = Box(half_size=(1.0, 0.5, 0.5), rotate=(0.0, 0.0, 90.0))  # long axis now along y
    assert close(turned(pts((0, 1.5, 0), (1.5, 0, 0))), [0.5, 1.0])
    scaled = Sphere(radius=1.0, scale=2.0)  # a radius-2 sphere: distance 1 at |p| = 3
    assert close(scaled(pts((3, 0, 0), (0, 0, 0))), [1.0, -2.0])
    g = grad(scaled, pts((0, 3, 0)))
    assert close(g, [[0, 1, 0]])


def test_csg_ops_on_hand_values():
    a = torch.tensor([1.0, -2.0, 0.5])
    b = torch.tensor([-2.0, 1.0, 0.5])
    assert close(sdf.union(a, b), [-2.0, -2.0, 0.5])
    assert close(sdf.intersection(a, b), [1.0, 1.0, 0.5])
    assert close(sdf.subtraction(a, b), [2.0, -1.0, 0.5])


def test_smooth_union_blends_only_within_k():
    a = torch.tensor([0.0, 0.0, 1.0, 0.3])
    b = torch.tensor([0.0, 1.0, 0.0, 0.1])
    k = 0.4
    # a = b: min - k/4; |a - b| >= k: plain min; inside the band: h = 1/2 + (b - a)/2k.
    h = 0.5 + 0.5 * (0.1 - 0.3) / k
    inner = 0.1 * (1 - h) + 0.3 * h - k * h * (1 - h)
    assert close(sdf.smooth_union(a, b, k), [-0.1, 0.0, 0.0, inner], 1e-7)
    assert close(sdf.smooth_union(a, b, 0.0), torch.minimum(a, b))


def test_csg_tree_zero_level_set_is_exact():
    # Box minus a sphere: the distance is a bound inside the dent but zero exactly on the surface.
    cut = Subtraction(children=(Box(half_size=(1, 1, 1)), Sphere(radius=0.5, translate=(0, 0, 1))))
    on_dent = pts((0, 0, 0.5), (0.5, 0, 1.0))
    assert close(cut(on_dent), [0.0, 0.0])
    assert cut(pts((0, 0, 0.75))).item() > 0  # inside the removed ball: outside the solid


def test_empty_batch_single_point_and_float32():
    empty = torch.zeros(0, 3)
    for fn in (
        lambda p: sdf.sphere(p, 1.0),
        lambda p: sdf.box(p, (1, 1, 1)),
        lambda p: sdf.cone(p, 1.0, 0.5, 1.0),
        Torus(major_radius=1.0, minor_radius=0.1),
    ):
        assert fn(empty).shape == (0,)
        out = fn(torch.tensor([[0.1, 0.2, 0.3]]))
        assert out.shape == (1,) and out.dtype == torch.float32


def test_normals_are_finite_at_the_centre_of_symmetric_shapes():
    # sqrt at 0 would give NaN gradients through the unselected branch of a max().
    for fn in (lambda p: sdf.box(p, (1, 1, 1)), lambda p: sdf.cylinder(p, 1.0, 1.0)):
        g = grad(fn, pts((0.0, 0.0, 0.0), (0.3, 0.0, 0.0)))
        assert torch.isfinite(g).all()


@pytest.mark.parametrize("bad", [dict(radius=-1.0), dict(radius=0.0)])
def test_shape_parameters_are_checked_by_the_scene_parser(bad):
    from synthetic.schema import SceneError, build_tagged
    from synthetic.shapes import SHAPES

    with pytest.raises(SceneError, match=r"objects\[0\]\.radius"):
        build_tagged(SHAPES, {"type": "sphere", **bad}, "objects[0]", "f.yaml")


def test_a_node_equals_and_hashes_by_its_fields_after_it_was_called():
    a, b = Sphere(radius=0.5, translate=(1, 0, 0)), Sphere(radius=0.5, translate=(1.0, 0.0, 0.0))
    a(torch.zeros(4, 3, dtype=torch.float64))  # caches its rotation and constants
    a(torch.zeros(4, 3, dtype=torch.float32))
    assert a == b and hash(a) == hash(b) and repr(a) == repr(b)
    assert (
        repr(a)
        == "Sphere(translate=(1.0, 0.0, 0.0), rotate=(0.0, 0.0, 0.0), scale=1.0, radius=0.5)"
    )
    assert a != Sphere(radius=0.6, translate=(1, 0, 0))
    with pytest.raises(ValueError, match="radius"):
        Sphere(radius=-1.0)
