from __future__ import annotations

import numpy as np
import pytest
import torch

from recon.config import make_config
from recon.fields import Background, ColorNetwork, Frame, SDFNetwork
from recon.model import SurfaceModel, count_params
from recon.placement import ray_box
from recon.schedule import step_state

SMALL = {
    "encoding.levels": 4,
    "encoding.log2_table_size": 12,
    "encoding.finest_resolution": 64,
    "schedule.start_levels": 2,
    "sdf.hidden": 128,
    "sdf.layers": 2,
}


def test_frame_round_trip_and_cube():
    f = Frame.from_bbox(np.array([[0.0, -1.0, 2.0], [2.0, 3.0, 3.0]]), padding=0.1)
    assert f.center == (1.0, 1.0, 2.5) and f.scale == pytest.approx(2.2)
    x = torch.tensor([[0.0, -1.0, 2.0], [1.0, 1.0, 2.5]], dtype=torch.float64)
    torch.testing.assert_close(f.to_world(f.to_mlp(x)), x)
    torch.testing.assert_close(f.to_mlp(x)[1], torch.zeros(3, dtype=torch.float64))
    with pytest.raises(ValueError, match="bbox"):
        Frame.from_bbox(np.array([[0.0, 0.0, 0.0], [0.0, 1.0, 1.0]]))


def test_geometric_init_is_a_sphere_and_ignores_the_features():
    torch.manual_seed(0)
    cfg = make_config({**SMALL, "sdf.init_radius": 0.5})
    net = SDFNetwork(cfg.encoding, cfg.sdf)
    assert net.layers[0].weight[:, 3:].abs().max().item() == 0.0  # hash-feature columns
    d = torch.randn(2000, 3)
    d = d / d.norm(dim=-1, keepdim=True)
    for r in (0.3, 0.5, 0.8):
        f = net.sdf(d * r)
        # IDR's init is |x| - radius in expectation; a finite width adds a small spread
        assert f.mean().item() == pytest.approx(r - 0.5, abs=0.05)
    x = (d * 0.6).requires_grad_(True)
    (g,) = torch.autograd.grad(net.sdf(x).sum(), x)
    assert g.norm(dim=-1).mean().item() == pytest.approx(1.0, abs=0.15)
    radial = (g * d).sum(-1) / g.norm(dim=-1)
    assert radial.min().item() > 0.8  # the gradient points outwards


def test_sdf_network_shapes_and_active_levels():
    cfg = make_config(SMALL)
    net = SDFNetwork(cfg.encoding, cfg.sdf)
    out = net(torch.rand(7, 3) * 2 - 1, active_levels=2)
    assert out.shape == (7, 1 + cfg.sdf.feature_dim)
    assert net(torch.zeros(0, 3)).shape == (0, 1 + cfg.sdf.feature_dim)


def test_color_network_and_background_ranges():
    cfg = make_config({"background.kind": "mlp"})
    col = ColorNetwork(4, cfg.color)
    c = col(torch.rand(5, 3), torch.rand(5, 3), torch.rand(5, 3), torch.rand(5, 4))
    assert c.shape == (5, 3) and ((c > 0) & (c < 1)).all()
    d = torch.nn.functional.normalize(torch.randn(6, 3), dim=-1)
    for kind in ("constant", "mlp"):
        bg = Background(make_config({"background.kind": kind}).background)(d)
        assert bg.shape == (6, 3) and ((bg > 0) & (bg < 1)).all()
    const = Background(make_config({"background.kind": "constant"}).background)(d)
    torch.testing.assert_close(const, torch.full((6, 3), 0.5))


def test_appearance_grid_levels_follow_the_sdf_levels_by_resolution():
    # 8 SDF levels 16 -> 256; an appearance grid of 4 levels 16 -> 256 has every other one
    cfg = make_config({"color.grid_levels": 4, "color.grid_progressive": True})
    model = SurfaceModel.from_config(cfg)
    sdf_res = model.sdf_net.encoding.resolutions
    col_res = model.color_net.grid.resolutions
    assert col_res[0] == sdf_res[0] and col_res[-1] == sdf_res[-1]
    for active in range(1, 9):
        expect = sum(r <= sdf_res[active - 1] + 1e-9 for r in col_res)
        assert model.color_grid_levels(active) == max(1, expect)
    assert model.color_grid_levels(8) == 4 and model.color_grid_levels(1) == 1
    off = SurfaceModel.from_config(make_config({"color.grid_progressive": False}))
    assert off.color_grid_levels(2) is None  # all levels, whatever the SDF's


def test_progressive_appearance_grid_ignores_its_inactive_levels():
    cfg = make_config({"color.grid_progressive": True})
    model = SurfaceModel.from_config(cfg)
    x, n, d, f = torch.rand(64, 3) * 2 - 1, torch.rand(64, 3), torch.rand(64, 3), torch.rand(64, 15)
    grid = model.color_net.grid
    active = model.color_grid_levels(4)
    assert active == 4
    with torch.no_grad():
        grid.table.normal_(0, 1e-1)  # make every level matter
    before = model.color_net(x, n, d, f, active)
    with torch.no_grad():  # perturb only the inactive (finer) levels
        for level in range(active, grid.levels):
            grid.level_table(level).add_(1.0)
    torch.testing.assert_close(model.color_net(x, n, d, f, active), before)
    assert not torch.allclose(model.color_net(x, n, d, f, None), before)


@pytest.mark.parametrize("mode", ["grid", "neus"])
@pytest.mark.parametrize("density", ["neus", "volsdf"])
@pytest.mark.parametrize("grad", ["numerical", "analytic"])
def test_model_render_shapes_and_opacity(mode, density, grad):
    torch.manual_seed(0)
    cfg = make_config(
        {**SMALL, "sampling.mode": mode, "render.density": density, "grad.mode": grad,
         "sdf.init_radius": 0.5, "render.init_inv_s": 200.0, "sampling.grid_resolution": 32,
         "sampling.coarse_samples": 16, "sampling.importance_samples": 16}
    )  # fmt: skip
    model = SurfaceModel.from_config(cfg)
    state = step_state(cfg, 10_000)
    model.update_sampler(state, 0, force=True)
    o = torch.tensor([[-2.0, 0.0, 0.0], [-2.0, 0.9, 0.9]])  # through the init sphere / past it
    d = torch.tensor([[1.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    near, far, _ = ray_box(o, d)
    out = model.render(o, d, near, far, state, None, torch.zeros(5, 3), need_laplacian=True)
    n = out.weights.shape[1]
    assert out.rgb.shape == (2, 3) and out.grad.shape == (2 * n + 5, 3)
    assert out.laplacian.shape == (2 * n + 5,)
    assert out.opacity[0].item() > 0.95 and out.opacity[1].item() < 0.05
    # the expected depth is the network's own first zero crossing along the ray
    t = torch.linspace(0.0, 3.0, 30001)
    with torch.no_grad():
        f = model.sdf(o[0] + t[:, None] * d[0])
    t_hit = t[int(torch.nonzero(f < 0)[0])].item()
    assert t_hit == pytest.approx(1.5, abs=0.2)  # roughly the init sphere of radius 0.5
    assert out.depth[0].item() == pytest.approx(t_hit, abs=0.02)
    assert count_params(model) > 0
