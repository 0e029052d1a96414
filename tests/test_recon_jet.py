"""Forward-mode analytic gradients (HashGrid.jet, SDFNetwork.jet) against their reference twin,
autograd double backward: values, gradients, Laplacians and the parameter gradients of a loss on
them, to float64 round-off; and the rendered output of the two analytic implementations."""

from __future__ import annotations

import pytest
import torch

from recon.config import make_config
from recon.encoding import HashGrid
from recon.fields import SDFNetwork
from recon.gradients import sdf_grad_and_laplacian
from recon.model import SurfaceModel
from recon.schedule import step_state


def _rel(a: torch.Tensor, b: torch.Tensor) -> float:
    return float((a - b).abs().max() / b.abs().max().clamp_min(1e-30))


@pytest.mark.parametrize("active", [2, 6])
def test_encoding_jet_is_the_autograd_jacobian(active):
    torch.manual_seed(0)
    grid = HashGrid(6, 2, 9, 4, 64).double()  # levels 0-1 dense, the rest hashed
    with torch.no_grad():
        grid.table.uniform_(-1.0, 1.0)
    x = torch.rand(64, 3, dtype=torch.float64) * 1.2 - 0.1  # some points outside [0, 1]^3
    val, jac = grid.jet(x, active)
    xg = x.clone().requires_grad_(True)
    ref = grid(xg, active)
    cols = [torch.autograd.grad(ref[:, k].sum(), xg, retain_graph=True)[0] for k in range(12)]
    ref_jac = torch.stack(cols, dim=-1).permute(1, 0, 2)  # [3, N, L·F]
    assert torch.equal(val, ref.detach())
    assert _rel(jac, ref_jac) < 1e-12
    assert (jac[..., active * 2 :] == 0).all()  # inactive levels
    outside = (x < 0) | (x > 1)  # clamped axes have no derivative
    assert outside.any() and (jac.permute(1, 0, 2)[outside] == 0).all()


@pytest.mark.parametrize("layers", [1, 2])
@pytest.mark.parametrize("active", [3, 8])
def test_sdf_jet_matches_autograd_double_backward(layers, active):
    cfg = make_config({"sdf.layers": layers, "encoding.log2_table_size": 10})
    torch.manual_seed(1)
    net = SDFNetwork(cfg.encoding, cfg.sdf).double()
    with torch.no_grad():  # away from the sphere init, so that every term matters
        net.encoding.table.uniform_(-0.5, 0.5)
        for lin in net.layers:
            lin.weight.add_(0.3 * torch.randn_like(lin.weight))
    x = torch.rand(300, 3, dtype=torch.float64) * 2.0 - 1.0
    ref = sdf_grad_and_laplacian(lambda p: net(p, active), x, "analytic", need_laplacian=True)
    out, grad, lap = net.jet(x, active, need_laplacian=True)
    assert _rel(out[:, 0], ref.sdf) < 1e-13 and _rel(out[:, 1:], ref.feature) < 1e-13
    assert _rel(grad, ref.grad) < 1e-12 and _rel(lap, ref.laplacian) < 1e-12
    params = list(net.parameters())
    ga = torch.autograd.grad(
        ref.grad.square().sum() + ref.laplacian.abs().sum() + ref.feature.sum(), params
    )
    gb = torch.autograd.grad(grad.square().sum() + lap.abs().sum() + out[:, 1:].sum(), params)
    assert max(_rel(b, a) for a, b in zip(ga, gb)) < 1e-12
    _, _, none = net.jet(x, active, need_laplacian=False)
    assert none is None


def test_jet_agrees_with_central_differences_of_the_smooth_mlp():
    """An independent check: with no hash level active the SDF is a smooth MLP, and the jet's
    gradient and Laplacian equal 6-tap central differences to O(eps^2)."""
    cfg = make_config({"sdf.layers": 2, "sdf.softplus_beta": 10.0})
    torch.manual_seed(2)
    net = SDFNetwork(cfg.encoding, cfg.sdf).double()
    x = torch.rand(50, 3, dtype=torch.float64) * 1.6 - 0.8
    _, grad, lap = net.jet(x, 0)
    with torch.no_grad():
        fd = sdf_grad_and_laplacian(lambda p: net(p, 0), x, "numerical", 6, 1e-4, True)
    assert _rel(grad, fd.grad) < 1e-6 and _rel(lap, fd.laplacian) < 1e-4


def test_model_renders_the_same_with_either_analytic_implementation():
    torch.manual_seed(0)
    base = {"grad.mode": "analytic", "sampling.mode": "neus", "encoding.log2_table_size": 10}
    fwd = SurfaceModel.from_config(make_config({**base, "grad.analytic_impl": "forward"}))
    ref = SurfaceModel.from_config(make_config({**base, "grad.analytic_impl": "autograd"}))
    ref.load_state_dict(fwd.state_dict())
    with torch.no_grad():
        fwd.sdf_net.encoding.table.uniform_(-0.05, 0.05)
        ref.sdf_net.encoding.table.copy_(fwd.sdf_net.encoding.table)
    o = torch.tensor([[0.0, 0.0, -3.0], [0.5, 0.1, -3.0]])
    d = torch.nn.functional.normalize(-o, dim=-1)
    near, far = torch.full((2,), 1.5), torch.full((2,), 4.5)
    state = step_state(make_config({**base, "grad.analytic_impl": "forward"}), 400)
    outs = [
        m.render(o, d, near, far, state, torch.Generator().manual_seed(3), need_laplacian=True)
        for m in (fwd, ref)
    ]
    for a, b in zip(outs[0][:5], outs[1][:5]):
        assert torch.allclose(a, b, rtol=1e-4, atol=1e-5)
