"""Empty-space skipping: occupancy bits from an SDF grid, point lookup, sections inside occupied
stretches, and the model's rendering of rays that cross no occupied cell."""

from __future__ import annotations

import torch

import synthetic
from recon.config import make_config
from recon.model import SurfaceModel
from recon.occupancy import occupancy_from_sdf_grid, occupied_points, occupied_sections
from recon.placement import SDFGrid, ray_box
from recon.schedule import step_state


def _grid_of(fn, res: int) -> SDFGrid:
    grid = SDFGrid(res)
    grid.refresh(fn)
    return grid


def test_plane_cells_are_the_ones_the_plane_crosses_then_dilated():
    # f = z - 0.01 on 9 vertices per axis: cells of height 0.25; the plane crosses cell layer 4
    # (z in [0, 0.25]); diag = sqrt(3) * 0.25 = 0.433, so layers whose nearest corner is within
    # 0.433 of the plane count too: layer 3 (corner z = 0) and layer 5 (corner z = 0.25)
    grid = _grid_of(lambda x: x[:, 2] - 0.01, 9)
    occ = occupancy_from_sdf_grid(grid.values, width=0.0, dilation=0)
    layers = occ.any(-1).any(-1)  # per z layer
    assert layers.tolist() == [False, False, True, True, True, True, False, False]
    # layer 2 (z in [-0.5, -0.25]): nearest corner at -0.25, |f| = 0.26 < 0.433 -> in as well
    assert occ[2].all() and not occ[1].any()
    dil = occupancy_from_sdf_grid(grid.values, width=0.0, dilation=1)
    assert dil.any(-1).any(-1).tolist() == [False, True, True, True, True, True, True, False]


def test_width_widens_the_band():
    grid = _grid_of(lambda x: x[:, 2], 17)
    narrow = occupancy_from_sdf_grid(grid.values, width=0.0, dilation=0)
    wide = occupancy_from_sdf_grid(grid.values, width=0.6, dilation=0)
    assert narrow.sum() < wide.sum()
    # every cell whose nearest corner is within 0.6 of z = 0
    z_lo = torch.linspace(-1, 1, 17)[:-1]
    near = torch.minimum(z_lo.abs(), (z_lo + 0.125).abs()) < 0.6
    assert wide.any(-1).any(-1).tolist() == near.tolist()


def test_points_lookup_and_outside_the_box():
    occ = torch.zeros(4, 4, 4, dtype=torch.bool)
    occ[3, 0, 1] = (
        True  # z index 3, y index 0, x index 1: x in [-0.5, 0], y in [-1, -0.5], z in [0.5, 1]
    )
    pts = torch.tensor([[-0.25, -0.75, 0.75], [0.25, -0.75, 0.75], [-0.25, -0.75, 1.5]])
    assert occupied_points(occ, pts).tolist() == [True, False, False]


def test_thin_rods_keep_every_cell_their_surface_touches():
    # the exact SDF of thin-rods on the sampler's 64^3 grid: rods far thinner than a cell
    small = {"image.width": 16, "image.height": 16, "cameras.views": 2, "cameras.test_views": 0}
    scene = synthetic.load_scene("thin-rods", small)
    ds = synthetic.render(scene)
    from recon.fields import Frame

    frame = Frame.from_bbox(ds.bbox, 0.05)

    def sdf_mlp(x):  # the scene's SDF in the MLP frame ([-1, 1]^3), in MLP units
        return scene.sdf(frame.to_world(x.double())).float() / frame.scale

    grid = _grid_of(sdf_mlp, 64)
    occ = occupancy_from_sdf_grid(grid.values, width=0.0, dilation=1)
    gt = frame.to_mlp(torch.as_tensor(ds.gt_points)).float()
    assert occupied_points(occ, gt).all()  # no GT point falls into a dropped cell
    assert occ.float().mean() < 0.35  # and most of the box is skipped


def test_sections_stay_inside_occupied_stretches():
    # two occupied slabs along x (x in [-0.75, -0.5] and [0.5, 0.75]); rays along +x
    occ = torch.zeros(8, 8, 8, dtype=torch.bool)
    occ[:, :, 1] = True
    occ[:, :, 6] = True
    grid = _grid_of(lambda x: (x[:, 0].abs() - 0.6).abs(), 17)
    o = torch.tensor([[-2.0, 0.1, 0.1], [-2.0, 0.3, -0.2], [0.1, 0.1, -2.0]])
    d = torch.tensor([[1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    near, far, _ = ray_box(o, d)
    gen = torch.Generator().manual_seed(0)
    starts, ends, rays, valid = occupied_sections(grid, occ, o, d, near, far, 4, 12, 64, 64.0, gen)
    assert valid is None
    assert rays.tolist() == [0, 1]  # the third ray (x = 0.1) crosses no occupied cell
    assert starts.shape == ends.shape == (2, 16)
    x_s, x_e = o[rays, 0, None] + starts, o[rays, 0, None] + ends  # positions along x
    in_slab = lambda x: ((x >= -0.8) & (x <= -0.45)) | ((x >= 0.45) & (x <= 0.8))  # noqa: E731
    assert in_slab(x_s).all() and in_slab(x_e).all()  # one march bin of slack each side
    assert (ends > starts).all() and (ends[:, :-1] <= starts[:, 1:] + 1e-6).all()
    # no section spans the gap between the slabs
    assert not ((x_s < 0) & (x_e > 0)).any()


def test_render_with_occupancy_gives_background_to_empty_rays():
    torch.manual_seed(0)
    over = {"sampling.occupancy": True, "sampling.occupancy_start": 0, "sdf.init_radius": 0.3,
            "render.init_inv_s": 400.0, "encoding.log2_table_size": 10}  # fmt: skip
    cfg = make_config(over)
    model = SurfaceModel.from_config(cfg)
    state = step_state(cfg, 0)
    model.update_sampler(state, 0, force=True)
    o = torch.tensor([[-2.0, 0.0, 0.0], [-2.0, 0.9, 0.9]])  # through the sphere / far past it
    d = torch.tensor([[1.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    near, far, _ = ray_box(o, d)
    out = model.render(o, d, near, far, state, torch.Generator().manual_seed(1), torch.zeros(3, 3))
    assert out.rays.tolist() == [0]
    assert out.rgb.shape == (2, 3) and out.opacity.shape == (2,)
    assert out.opacity[1] == 0 and out.opacity[0] > 0.9
    torch.testing.assert_close(out.rgb[1], model.background(d[1:])[0])
    # gradients flow to the background through the empty ray and to the SDF through the other
    out.rgb.sum().backward()
    assert model.background.mlp[0].weight.grad.abs().sum() > 0
    assert model.sdf_net.layers[0].weight.grad.abs().sum() > 0


def test_rays_drawn_grow_with_the_empty_share():
    from recon.train import _rays_to_draw

    class R:
        hit_frac = 0.5

    on = make_config({"sampling.occupancy": True, "train.rays_per_batch": 100})
    off = make_config({"sampling.occupancy": False, "train.rays_per_batch": 100})
    assert _rays_to_draw(off, R()) == 100
    assert _rays_to_draw(on, R()) == 200
    R.hit_frac = 0.01
    assert _rays_to_draw(on, R()) == 400  # at most 4x


def test_span_runs_from_the_first_to_the_last_occupied_bin():
    from recon.occupancy import occupied_span

    occ = torch.zeros(8, 8, 8, dtype=torch.bool)
    occ[:, :, 1] = True  # x in [-0.75, -0.5]
    occ[:, :, 6] = True  # x in [0.5, 0.75]
    o = torch.tensor([[-2.0, 0.1, 0.1], [0.1, 0.1, -2.0]])
    d = torch.tensor([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    near, far, _ = ray_box(o, d)  # the first ray: t in [1, 3], x = t - 2
    rays, lo, hi, _ = occupied_span(occ, o, d, near, far, 64)
    assert rays.tolist() == [0]
    # bins of 2/64: the span covers both slabs, to within one bin
    assert abs((o[0, 0] + lo[0]).item() - (-0.75)) <= 2 / 64 + 1e-6
    assert abs((o[0, 0] + hi[0]).item() - 0.75) <= 2 / 64 + 1e-6


def test_proposal_sampling_with_occupancy_keeps_only_rays_through_occupied_space():
    torch.manual_seed(0)
    over = {"prior.enabled": True, "sampling.mode": "proposal", "sampling.occupancy": True,
            "sampling.occupancy_start": 0, "sdf.init_radius": 0.3, "render.init_inv_s": 400.0,
            "prior.proposal_samples": [8, 8], "encoding.log2_table_size": 10}  # fmt: skip
    cfg = make_config(over)
    model = SurfaceModel.from_config(cfg)
    state = step_state(cfg, 0)
    model.update_sampler(state, 0, force=True)
    o = torch.tensor([[-2.0, 0.0, 0.0], [-2.0, 0.9, 0.9]])
    d = torch.tensor([[1.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    near, far, _ = ray_box(o, d)
    out = model.render(
        o, d, near, far, state, torch.Generator().manual_seed(1), train_proposal=True
    )
    assert out.rays.tolist() == [0] and len(out.proposal) == 2
    assert out.proposal[0].t.shape[0] == 1 and out.weights.shape[0] == 1
    # the cascade sampled only the occupied span around the sphere (radius 0.3), not [1, 3]
    x = o[0, 0] + out.proposal[0].t
    assert (x > -0.45).all() and (x < 0.45).all()


def test_uncompacted_sections_match_the_compacted_ones():
    # on CUDA rays are not compacted (no host-device sync): same sections for the hit rays
    occ = torch.zeros(8, 8, 8, dtype=torch.bool)
    occ[:, :, 1] = True
    occ[:, :, 6] = True
    grid = _grid_of(lambda x: (x[:, 0].abs() - 0.6).abs(), 17)
    o = torch.tensor([[-2.0, 0.1, 0.1], [0.1, 0.1, -2.0], [-2.0, 0.3, -0.2]])
    d = torch.tensor([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])
    near, far, _ = ray_box(o, d)
    a = occupied_sections(grid, occ, o, d, near, far, 4, 12, 64, 64.0, None, compact=True)
    b = occupied_sections(grid, occ, o, d, near, far, 4, 12, 64, 64.0, None, compact=False)
    assert a[2].tolist() == [0, 2] and b[2] is None and b[3].tolist() == [True, False, True]
    torch.testing.assert_close(b[0][[0, 2]], a[0])
    torch.testing.assert_close(b[1][[0, 2]], a[1])
    from recon.occupancy import occupied_span

    sa = occupied_span(occ, o, d, near, far, 64, compact=True)
    sb = occupied_span(occ, o, d, near, far, 64, compact=False)
    torch.testing.assert_close(sb[1][[0, 2]], sa[1])
    torch.testing.assert_close(sb[2][[0, 2]], sa[2])
    assert sb[1][1] == near[1] and sb[2][1] == far[1]  # an empty ray keeps its interval


def test_an_invalid_ray_renders_as_empty_space(monkeypatch):
    # the model's handling of uncompacted samples: alphas of invalid rays are zeroed
    import recon.samplers as rs

    torch.manual_seed(0)
    over = {"sampling.occupancy": True, "sampling.occupancy_start": 0, "sdf.init_radius": 0.3,
            "render.init_inv_s": 400.0, "encoding.log2_table_size": 10}  # fmt: skip
    cfg = make_config(over)
    model = SurfaceModel.from_config(cfg)
    state = step_state(cfg, 0)
    model.update_sampler(state, 0, force=True)
    o = torch.tensor([[-2.0, 0.0, 0.0], [-2.0, 0.9, 0.9]])
    d = torch.tensor([[1.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    near, far, _ = ray_box(o, d)
    compacted = model.render(o, d, near, far, state, None)
    real = rs.occupied_sections
    monkeypatch.setattr(rs, "occupied_sections", lambda *a: real(*a[:-1], False))
    kept = model.render(o, d, near, far, state, None)
    assert kept.rays is None and kept.valid.tolist() == [True, False]
    torch.testing.assert_close(kept.rgb, compacted.rgb)
    torch.testing.assert_close(kept.opacity, compacted.opacity)


def test_a_chunk_without_a_ray_through_occupied_space_renders_the_background():
    # held-out rendering goes in chunks: a chunk of image corners may have no occupied ray at all
    torch.manual_seed(0)
    over = {"sampling.occupancy": True, "sampling.occupancy_start": 0, "sdf.init_radius": 0.3,
            "render.init_inv_s": 400.0, "encoding.log2_table_size": 10}  # fmt: skip
    for extra in ({}, {"grad.mode": "analytic"}):
        cfg = make_config({**over, **extra})
        model = SurfaceModel.from_config(cfg)
        state = step_state(cfg, 0)
        model.update_sampler(state, 0, force=True)
        o = torch.tensor([[-2.0, 0.9, 0.9], [-2.0, -0.9, 0.9]])
        d = torch.tensor([[1.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
        near, far, _ = ray_box(o, d)
        with torch.no_grad():
            out = model.render(o, d, near, far, state, None, create_graph=False)
        assert out.rays.numel() == 0 and out.weights.shape[0] == 0
        torch.testing.assert_close(out.rgb, model.background(d))
        assert (out.opacity == 0).all()
