from __future__ import annotations

import pytest
import torch

from recon.placement import (
    SDFGrid,
    grid_samples,
    neus_samples,
    ray_box,
    sample_pdf,
    sections,
    stratified,
    upsample_weights,
)


def test_ray_box_by_hand():
    o = torch.tensor([[-3.0, 0.0, 0.0], [-3.0, 5.0, 0.0], [0.0, 0.0, 0.0], [-3.0, -3.0, 0.0]])
    d = torch.tensor([[1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.6, 0.8, 0.0]])
    near, far, hit = ray_box(o, d)
    assert hit.tolist() == [True, False, True, True]
    # ray 3: x slab [2/0.6, 4/0.6], y slab [2/0.8, 4/0.8] -> [10/3, 5]
    torch.testing.assert_close(near[[0, 2, 3]], torch.tensor([2.0, 0.0, 10.0 / 3.0]))
    torch.testing.assert_close(far[[0, 2, 3]], torch.tensor([4.0, 1.0, 5.0]))
    assert far[1] == near[1]  # a miss gets an empty interval


def test_stratified_centres_and_jitter():
    near, far = torch.tensor([0.0, 1.0]), torch.tensor([1.0, 3.0])
    t = stratified(near, far, 4)
    torch.testing.assert_close(
        t, torch.tensor([[0.125, 0.375, 0.625, 0.875], [1.25, 1.75, 2.25, 2.75]])
    )
    tj = stratified(near, far, 4, torch.Generator().manual_seed(0))
    edges = torch.linspace(0, 1, 5)
    assert ((tj[0] >= edges[:-1]) & (tj[0] <= edges[1:])).all()


def test_sample_pdf_follows_the_weights():
    bins = torch.tensor([[0.0, 1.0, 2.0, 3.0, 4.0]])
    s = sample_pdf(bins, torch.tensor([[0.0, 0.0, 1.0, 0.0]]), 8)
    assert ((s > 2.0 - 1e-3) & (s < 3.0 + 1e-3)).all()
    # deterministic quantiles of one full bin are the evenly spaced points inside it
    torch.testing.assert_close(s[0], 2.0 + (torch.arange(8) + 0.5) / 8, atol=1e-3, rtol=0)
    u = sample_pdf(bins, torch.zeros(1, 4), 4)  # no weight: uniform over the bins
    torch.testing.assert_close(u[0], torch.tensor([0.5, 1.5, 2.5, 3.5]), atol=1e-4, rtol=0)
    r = sample_pdf(
        bins, torch.tensor([[1.0, 0.0, 0.0, 3.0]]), 400, torch.Generator().manual_seed(1)
    )
    assert (r <= 1.0).float().mean().item() == pytest.approx(0.25, abs=0.02)


def test_sections_by_hand():
    t = torch.tensor([[0.0, 0.5, 1.5]])
    mids, deltas = sections(t, torch.tensor([2.5]))
    torch.testing.assert_close(deltas, torch.tensor([[0.5, 1.0, 1.0]]))
    torch.testing.assert_close(mids, torch.tensor([[0.25, 1.0, 2.0]]))


def test_sdf_grid_is_exact_on_linear_functions():
    grid = SDFGrid(9)
    grid.refresh(lambda x: x[:, 0] + 2.0 * x[:, 1] - 3.0 * x[:, 2] + 0.25)
    x = torch.rand(100, 3, generator=torch.Generator().manual_seed(0)) * 2 - 1
    torch.testing.assert_close(grid.query(x), x[:, 0] + 2 * x[:, 1] - 3 * x[:, 2] + 0.25)
    assert grid.has_surface()
    grid.refresh(lambda x: x.norm(dim=-1) + 5.0)
    assert not grid.has_surface()


def sphere(x: torch.Tensor) -> torch.Tensor:
    return x.norm(dim=-1) - 0.5


def test_upsample_weights_peak_at_the_first_crossing():
    t = torch.linspace(0.0, 4.0, 201)[None]  # ray from x = -2 along +x through a sphere r = 0.5
    sdf = (t - 2.0).abs() - 0.5
    w = upsample_weights(t, sdf, 256.0)
    assert w.shape == (1, 200)
    peak = 0.5 * (t[0, w[0].argmax()] + t[0, w[0].argmax() + 1])
    assert peak.item() == pytest.approx(1.5, abs=0.02)  # the front surface, not the back one
    assert w.sum().item() == pytest.approx(1.0, abs=1e-3)


def test_grid_samples_concentrate_at_the_surface():
    grid = SDFGrid(65)
    grid.refresh(sphere)
    o = torch.tensor([[-2.0, 0.0, 0.0], [-2.0, 0.9, 0.0]])  # one hits, one misses
    d = torch.tensor([[1.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    near, far, _ = ray_box(o, d)
    t = grid_samples(grid, o, d, near, far, 4, 16, 128, 256.0, torch.Generator().manual_seed(0))
    assert t.shape == (2, 20) and (t[:, 1:] >= t[:, :-1]).all()
    imp = t[0][(t[0] - 1.5).abs() < 0.1]
    assert len(imp) >= 16  # all importance samples within 0.1 of the front surface (t = 1.5)
    assert t[1].min() >= near[1] and t[1].max() <= far[1]


def test_neus_samples_find_the_surface():
    o, d = torch.tensor([[-2.0, 0.0, 0.0]]), torch.tensor([[1.0, 0.0, 0.0]])
    near, far, _ = ray_box(o, d)
    t = neus_samples(sphere, o, d, near, far, 16, 16, 2)
    assert t.shape == (1, 32)
    assert ((t[0] - 1.5).abs() < 0.07).sum() >= 12


def test_empty_ray_batch():
    z = torch.zeros(0, 3)
    near, far, hit = ray_box(z, z)
    assert near.shape == (0,) and hit.shape == (0,)
    grid = SDFGrid(8)
    assert grid_samples(grid, z, z, near, far, 2, 4, 16, 64.0).shape == (0, 6)
