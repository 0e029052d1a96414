"""The fused MLP kernel (kernels/mlp.cpp) against torch's layers, its reference twin."""

from __future__ import annotations

import os

import pytest
import torch
import torch.nn.functional as F
from torch import nn

import kernels
from recon.config import make_config
from recon.fields import ColorNetwork, SDFNetwork
from recon.fused_mlp import RELU, SOFTPLUS, fused_mlp, usable

pytestmark = pytest.mark.skipif(
    os.environ.get("SURFBENCH_KERNELS", "on").lower() in ("off", "0", "no"),
    reason="SURFBENCH_KERNELS=off",
)


def torch_mlp(parts, linears, activation, beta=100.0, threshold=20.0):
    h = torch.cat(parts, -1)
    for i, lin in enumerate(linears):
        h = lin(h)
        if i + 1 < len(linears):
            h = F.softplus(h, beta, threshold) if activation == SOFTPLUS else torch.relu(h)
    return h


def make(widths, n, parts_w, seed=0, scale=0.3):
    gen = torch.Generator().manual_seed(seed)
    torch.manual_seed(seed)
    linears = [nn.Linear(a, b) for a, b in zip(widths[:-1], widths[1:])]
    parts = [torch.randn(n, w, generator=gen) * scale for w in parts_w]
    return parts, linears


# (layer widths, input part widths, N): the SDF MLP (19 -> 64 -> 16), the colour MLP
# (40 -> 64 -> 64 -> 3), widths that are not multiples of 8, N not a multiple of the block of 32,
# N = 0 and 1, one layer (no hidden), three hidden layers.
CASES = {
    "sdf": ((19, 64, 16), (3, 16), 1000),
    "color": ((40, 64, 64, 3), (3, 3, 3, 15, 16), 777),
    "odd": ((7, 13, 5), (2, 5), 65),
    "n=1": ((19, 64, 16), (3, 16), 1),
    "n=0": ((19, 64, 16), (3, 16), 0),
    "linear": ((10, 4), (10,), 50),
    "deep": ((6, 24, 24, 24, 2), (6,), 100),
}


@pytest.mark.parametrize("activation", [SOFTPLUS, RELU], ids=["softplus", "relu"])
@pytest.mark.parametrize("case", sorted(CASES))
def test_forward_and_every_gradient_equal_torchs(case, activation):
    widths, parts_w, n = CASES[case]
    parts, linears = make(widths, n, parts_w)
    for p in parts[1:]:  # the first part without grad (x in numerical mode), the others with
        p.requires_grad_()
    assert usable(parts, linears)
    got = fused_mlp(parts, linears, activation, 100.0, 20.0)
    want = torch_mlp(parts, linears, activation)
    torch.testing.assert_close(got, want, rtol=1e-5, atol=1e-6)
    if n == 0:
        return
    g_out = torch.randn(want.shape, generator=torch.Generator().manual_seed(1))
    wrt = [*parts[1:], *(p for lin in linears for p in (lin.weight, lin.bias))]
    g_got = torch.autograd.grad(got, wrt, g_out)
    g_want = torch.autograd.grad(want, wrt, g_out)
    for a, b in zip(g_got, g_want):
        scale = b.abs().max().clamp_min(1e-12)
        torch.testing.assert_close(a / scale, b / scale, rtol=0, atol=2e-5)


def test_no_grad_forward_equals_the_training_forward():
    parts, linears = make((19, 64, 16), 300, (3, 16))
    with torch.no_grad():
        inference = fused_mlp(parts, linears, SOFTPLUS, 100.0, 20.0)
    parts[1].requires_grad_()
    assert torch.equal(inference, fused_mlp(parts, linears, SOFTPLUS, 100.0, 20.0))


def test_weight_gradients_are_fixed_at_a_thread_count():
    """Each thread sums a fixed range of the points and the ranges are added in order: the same
    bits twice at 2 threads, and within rounding of 1 thread."""
    parts, linears = make((19, 64, 16), 5000, (3, 16))
    parts[1].requires_grad_()
    g_out = torch.randn(5000, 16, generator=torch.Generator().manual_seed(2))
    before = torch.get_num_threads()
    grads = []
    try:
        for threads in (2, 2, 1):
            torch.set_num_threads(threads)
            out = fused_mlp(parts, linears, SOFTPLUS, 100.0, 20.0)
            grads.append(torch.autograd.grad(out, [parts[1], linears[0].weight], g_out))
    finally:
        torch.set_num_threads(before)
    assert all(torch.equal(a, b) for a, b in zip(grads[0], grads[1]))
    scale = grads[0][1].abs().max()
    torch.testing.assert_close(grads[0][1] / scale, grads[2][1] / scale, rtol=0, atol=1e-5)
    assert torch.equal(grads[0][0], grads[2][0])  # input gradients: per point, no sums across


def test_the_fields_take_the_kernel_and_match_their_torch_layers():
    """SDFNetwork and ColorNetwork with encoding.impl=auto run the fused MLP; with impl=fast the
    torch layers; same figures from the same weights."""
    cfg = make_config({})
    torch.manual_seed(0)
    sdf = SDFNetwork(cfg.encoding, cfg.sdf)
    ref = SDFNetwork(cfg.encoding.model_copy(update={"impl": "fast"}), cfg.sdf)
    ref.load_state_dict(sdf.state_dict())
    x = torch.rand(500, 3) * 1.8 - 0.9
    torch.testing.assert_close(sdf(x), ref(x), rtol=1e-5, atol=1e-6)
    col = ColorNetwork(cfg.sdf.feature_dim, cfg.color, 16, "auto")
    col_ref = ColorNetwork(cfg.sdf.feature_dim, cfg.color, 16, "fast")
    col_ref.load_state_dict(col.state_dict())
    args = [torch.rand(4, 5, 3), torch.randn(4, 5, 3), torch.randn(4, 5, 3), torch.randn(4, 5, 15)]
    torch.testing.assert_close(col(*args), col_ref(*args), rtol=1e-5, atol=1e-6)


def test_x_requiring_grad_takes_torchs_layers_for_double_backward():
    cfg = make_config({})
    sdf = SDFNetwork(cfg.encoding, cfg.sdf)
    x = (torch.rand(20, 3) - 0.5).requires_grad_()
    out = sdf(x)[:, 0]
    (g,) = torch.autograd.grad(out.sum(), x, create_graph=True)
    g.square().sum().backward()  # a second derivative through softplus and the layers
    assert sdf.layers[0].weight.grad is not None


def test_inputs_the_kernel_does_not_cover_are_refused_by_usable():
    parts, linears = make((19, 64, 16), 10, (3, 16))
    assert not usable([p.double() for p in parts], linears)
    assert kernels.load("mlp") is not None
