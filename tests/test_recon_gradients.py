from __future__ import annotations

import math

import pytest
import torch

from recon.gradients import GradOut, sdf_grad_and_laplacian, tetra_offsets


def sphere(x: torch.Tensor) -> torch.Tensor:
    return x.norm(dim=-1) - 1.0


def _errors(points: torch.Tensor, taps: int, eps: float) -> tuple[float, float]:
    g = sdf_grad_and_laplacian(sphere, points, "numerical", taps, eps, need_laplacian=True)
    r = points.norm(dim=-1)
    grad_err = (g.grad - points / r[:, None]).norm(dim=-1).max().item()
    lap_err = (g.laplacian - 2.0 / r).abs().max().item()
    return grad_err, lap_err


GENERIC = torch.tensor([[0.9, -0.5, 0.7], [-0.4, 1.1, 0.6], [0.8, 0.3, -1.2]], dtype=torch.float64)
ON_AXES = torch.tensor([[1.3, 0.0, 0.0], [0.0, -0.8, 0.0], [0.0, 0.0, 1.6]], dtype=torch.float64)


def test_six_tap_is_second_order_on_a_sphere():
    e1, l1 = _errors(GENERIC, 6, 1e-2)
    e2, l2 = _errors(GENERIC, 6, 5e-3)
    assert e1 < 1e-3 and l1 < 1e-3
    assert e1 / e2 == pytest.approx(4.0, rel=0.05)
    assert l1 / l2 == pytest.approx(4.0, rel=0.05)


def test_four_tap_is_second_order_where_mixed_derivatives_vanish():
    # on the axes the sphere's Hessian is diagonal and f_xyz = 3xyz/r^5 = 0
    e1, l1 = _errors(ON_AXES, 4, 1e-2)
    e2, l2 = _errors(ON_AXES, 4, 5e-3)
    assert e1 / e2 == pytest.approx(4.0, rel=0.05)
    assert l1 / l2 == pytest.approx(4.0, rel=0.05)


def test_four_tap_is_first_order_at_generic_points():
    # sum_k k_x k_y k_z = 4 for the tetrahedron: the errors eps' H_yz and 2 eps' f_xyz are O(eps)
    e1, l1 = _errors(GENERIC, 4, 1e-2)
    e2, l2 = _errors(GENERIC, 4, 5e-3)
    assert e1 / e2 == pytest.approx(2.0, rel=0.1)
    assert l1 / l2 == pytest.approx(2.0, rel=0.1)
    assert e1 < 2e-2 and l1 < 5e-2


def test_analytic_sphere_gradient_and_laplacian():
    g = sdf_grad_and_laplacian(sphere, GENERIC, "analytic", need_laplacian=True)
    r = GENERIC.norm(dim=-1)
    torch.testing.assert_close(g.sdf, r - 1.0)
    torch.testing.assert_close(g.grad, GENERIC / r[:, None])
    torch.testing.assert_close(g.laplacian, 2.0 / r)


def quadratic(x: torch.Tensor) -> torch.Tensor:
    a = torch.tensor([[1.0, 0.5, -0.3], [0.5, 2.0, 0.2], [-0.3, 0.2, -0.5]], dtype=x.dtype)
    b = torch.tensor([0.3, -1.0, 2.0], dtype=x.dtype)
    return ((x @ a) * x).sum(-1) + x @ b + 0.7


@pytest.mark.parametrize("taps", [4, 6])
@pytest.mark.parametrize("eps", [0.3, 1e-2])
def test_laplacian_is_exact_on_a_quadratic(taps, eps):
    # f = x^T A x + b^T x + c: Lap f = 2 tr A = 2 (1 + 2 - 0.5) = 5 everywhere, whatever eps
    g = sdf_grad_and_laplacian(quadratic, GENERIC, "numerical", taps, eps, need_laplacian=True)
    torch.testing.assert_close(g.laplacian, torch.full((3,), 5.0, dtype=torch.float64))


def test_six_tap_gradient_is_exact_on_a_quadratic():
    a = torch.tensor([[1.0, 0.5, -0.3], [0.5, 2.0, 0.2], [-0.3, 0.2, -0.5]], dtype=torch.float64)
    b = torch.tensor([0.3, -1.0, 2.0], dtype=torch.float64)
    g = sdf_grad_and_laplacian(quadratic, GENERIC, "numerical", 6, 0.3)
    torch.testing.assert_close(g.grad, 2.0 * GENERIC @ a + b)


def test_four_tap_gradient_error_on_a_quadratic_is_eps_times_the_mixed_term():
    # hand-derived: grad_i error = eps' * 2 A_jk, {j, k} the other two axes, eps' = eps / sqrt 3
    eps = 0.3
    g = sdf_grad_and_laplacian(quadratic, GENERIC, "numerical", 4, eps)
    a = torch.tensor([[1.0, 0.5, -0.3], [0.5, 2.0, 0.2], [-0.3, 0.2, -0.5]], dtype=torch.float64)
    b = torch.tensor([0.3, -1.0, 2.0], dtype=torch.float64)
    bias = eps / math.sqrt(3.0) * 2.0 * torch.tensor([a[1, 2], a[0, 2], a[0, 1]])
    torch.testing.assert_close(g.grad, 2.0 * GENERIC @ a + b + bias.double())


def test_analytic_laplacian_is_the_trace_not_the_hessian_sum():
    # f = x y + z^2: tr H = 2, while 1^T H 1 = 2 + 2 (the two off-diagonal ones) = 4
    def f(x):
        return x[:, 0] * x[:, 1] + x[:, 2] ** 2

    g = sdf_grad_and_laplacian(f, GENERIC, "analytic", need_laplacian=True)
    torch.testing.assert_close(g.laplacian, torch.full((3,), 2.0, dtype=torch.float64))


def test_feature_columns_pass_through_and_shapes_are_fixed():
    def fn(x):
        return torch.stack([sphere(x), x[:, 0] * 2.0, x[:, 1]], dim=-1)  # [N, 3]

    for mode in ("numerical", "analytic"):
        g = sdf_grad_and_laplacian(fn, GENERIC, mode, 4, 1e-3)
        assert isinstance(g, GradOut) and g.laplacian is None
        torch.testing.assert_close(g.feature, torch.stack([GENERIC[:, 0] * 2, GENERIC[:, 1]], -1))
    g = sdf_grad_and_laplacian(sphere, GENERIC, "numerical", 6, 1e-3)
    assert g.feature.shape == (3, 0)


@pytest.mark.parametrize("mode", ["numerical", "analytic"])
def test_empty_and_single_point(mode):
    g = sdf_grad_and_laplacian(sphere, torch.zeros(0, 3), mode, 4, 1e-2, need_laplacian=True)
    assert g.sdf.shape == (0,) and g.grad.shape == (0, 3) and g.laplacian.shape == (0,)
    g = sdf_grad_and_laplacian(sphere, ON_AXES[:1], mode, 6, 1e-4, need_laplacian=True)
    torch.testing.assert_close(g.grad, torch.tensor([[1.0, 0.0, 0.0]], dtype=torch.float64))


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"mode": "symbolic"}, "grad.mode"),
        ({"taps": 5}, "taps"),
        ({"eps": 0.0}, "eps"),
        ({"eps": -1.0}, "eps"),
    ],
)
def test_bad_arguments_raise(kwargs, match):
    with pytest.raises(ValueError, match=match):
        sdf_grad_and_laplacian(sphere, GENERIC, **kwargs)
    with pytest.raises(ValueError, match=r"\[N, 3\]"):
        sdf_grad_and_laplacian(sphere, GENERIC[:, :2])


def test_numerical_losses_backpropagate_to_parameters():
    lin = torch.nn.Linear(3, 1)
    pts = GENERIC.float()

    def fn(x):
        return torch.tanh(lin(x))[:, 0]

    for mode in ("numerical", "analytic"):
        lin.zero_grad()
        g = sdf_grad_and_laplacian(fn, pts, mode, 4, 1e-2, need_laplacian=True)
        ((g.grad.norm(dim=-1) - 1).square().mean() + g.laplacian.abs().mean()).backward()
        assert lin.weight.grad is not None and lin.weight.grad.abs().sum() > 0


def test_tetrahedron_directions():
    k = tetra_offsets(torch.float64)
    torch.testing.assert_close(k.T @ k, 4.0 * torch.eye(3, dtype=torch.float64))
    torch.testing.assert_close(k.sum(0), torch.zeros(3, dtype=torch.float64))
