"""The compiled softplus (kernels/softplus.cpp) against torch's and against float64."""

from __future__ import annotations

import math
import os

import pytest
import torch
import torch.nn.functional as F

import kernels
from recon.activations import Softplus

pytestmark = pytest.mark.skipif(
    os.environ.get("SURFBENCH_KERNELS", "on").lower() in ("off", "0", "no"),
    reason="SURFBENCH_KERNELS=off",
)
BETA, THRESHOLD = 100.0, 20.0


def inputs() -> torch.Tensor:
    """The SDF MLP's range (|z| ~ 0.05), both sides of the threshold, far tails, exact 0."""
    gen = torch.Generator().manual_seed(0)
    return torch.cat(
        [
            torch.randn(200_003, generator=gen) * 0.05,
            torch.linspace(-0.9, 0.3, 20_001),
            torch.tensor([0.0, -0.0, 0.2, 0.2 + 1e-7, 0.2 - 1e-7, -0.87, -0.88, -5.0, 3.0]),
        ]
    )


def test_forward_equals_torch_and_float64_within_float_rounding():
    z = inputs()
    got = Softplus(BETA)(z)
    want64 = F.softplus(z.double(), BETA, THRESHOLD)
    torch.testing.assert_close(got, F.softplus(z, BETA, THRESHOLD), rtol=4e-6, atol=1e-37)
    torch.testing.assert_close(got.double(), want64, rtol=4e-6, atol=1e-37)
    # hand values: softplus(0) = ln 2 / beta; above the threshold it is the identity
    assert got[-9].item() == pytest.approx(math.log(2) / BETA, rel=1e-7)
    assert got[-6].item() == z[-6].item()


def test_backward_is_sigmoid_below_the_threshold_and_one_above():
    z = inputs().requires_grad_()
    g = torch.randn(z.shape, generator=torch.Generator().manual_seed(1))
    (got,) = torch.autograd.grad(Softplus(BETA)(z), z, g)
    (want,) = torch.autograd.grad(F.softplus(z, BETA, THRESHOLD), z, g)
    torch.testing.assert_close(got, want, rtol=2e-6, atol=1e-7)
    above = z.detach() * BETA > THRESHOLD
    assert torch.equal(got[above], g[above])


def test_double_backward_takes_torchs_ops():
    """The autograd twin of analytic gradients differentiates the backward again."""
    z = (torch.randn(64, generator=torch.Generator().manual_seed(2)) * 0.02).requires_grad_()

    def second(act):
        (g1,) = torch.autograd.grad(act(z).square().sum(), z, create_graph=True)
        return torch.autograd.grad(g1.sum(), z)[0]

    torch.testing.assert_close(
        second(Softplus(BETA)), second(torch.nn.Softplus(BETA)), rtol=1e-5, atol=1e-6
    )


def test_non_finite_inputs_stay_non_finite():
    z = torch.tensor([float("nan"), float("inf"), -float("inf")])
    out = Softplus(BETA)(z)
    assert math.isnan(out[0]) and out[1] == float("inf") and 0 <= out[2] < 1e-30


def test_other_dtypes_and_the_switch_take_torchs_softplus():
    z = torch.randn(10, dtype=torch.float64) * 0.05
    assert torch.equal(Softplus(BETA)(z), F.softplus(z, BETA, THRESHOLD))
    z32 = z.float()
    assert torch.equal(Softplus(BETA, compiled=False)(z32), F.softplus(z32, BETA, THRESHOLD))


def test_the_kernel_is_the_same_at_one_and_two_threads():
    z = inputs()
    before = torch.get_num_threads()
    try:
        outs = []
        for threads in (1, 2):
            torch.set_num_threads(threads)
            outs.append(kernels.load("softplus").forward(z, BETA, THRESHOLD))
    finally:
        torch.set_num_threads(before)
    assert torch.equal(outs[0], outs[1])
