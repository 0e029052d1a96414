from __future__ import annotations

import math

import pytest
import torch

from recon.rendering import (
    composite,
    laplace_cdf,
    neus_alphas,
    volsdf_alphas,
    weights_from_alphas,
)


def sig(x: float) -> float:
    return 1.0 / (1.0 + math.exp(-x))


def test_weights_by_hand():
    w, t_end = weights_from_alphas(torch.tensor([[0.5, 0.5, 1.0], [0.2, 0.0, 0.5]]))
    # ray 0: 0.5, 0.5*0.5, 0.25*1; ray 1: 0.2, 0, 0.8*0.5
    torch.testing.assert_close(w, torch.tensor([[0.5, 0.25, 0.25], [0.2, 0.0, 0.4]]))
    torch.testing.assert_close(t_end, torch.tensor([0.0, 0.4]))


def test_weights_sum_at_most_one():
    alphas = torch.rand(64, 7, generator=torch.Generator().manual_seed(0))
    w, t_end = weights_from_alphas(alphas)
    assert (w >= 0).all() and (w.sum(-1) <= 1 + 1e-6).all()
    torch.testing.assert_close(w.sum(-1) + t_end, torch.ones(64))


def test_neus_alphas_by_hand():
    # three samples crossing a plane head-on (cos = -1), delta 0.2, s = 10, true cos (anneal 1):
    # f_prev = f + 0.1, f_next = f - 0.1, alpha = (sig(s f_prev) - sig(s f_next)) / sig(s f_prev)
    sdf = torch.tensor([[0.2, 0.0, -0.2]])
    cos = torch.full((1, 3), -1.0)
    deltas = torch.full((1, 3), 0.2)
    a = neus_alphas(sdf, cos, deltas, 10.0, 1.0)
    expected = [
        (sig(10 * (f + 0.1)) - sig(10 * (f - 0.1)) + 1e-5) / (sig(10 * (f + 0.1)) + 1e-5)
        for f in (0.2, 0.0, -0.2)
    ]
    torch.testing.assert_close(a, torch.tensor([expected]))
    assert a[0, 1].item() == pytest.approx(1 - math.exp(-1), abs=1e-4)  # Phi ratio = e^-1
    w, _ = weights_from_alphas(a)
    assert w.sum() <= 1


def test_neus_cos_anneal_start_is_half_visible():
    # a = 0: iter_cos = -relu(-cos/2 + 1/2); for a grazing ray (cos = 0) that is -1/2
    sdf, cos, d = torch.tensor([[0.0]]), torch.tensor([[0.0]]), torch.tensor([[0.2]])
    a0 = neus_alphas(sdf, cos, d, 10.0, 0.0)
    expected = (sig(0.5) - sig(-0.5) + 1e-5) / (sig(0.5) + 1e-5)
    assert a0.item() == pytest.approx(expected, rel=1e-5)
    a1 = neus_alphas(sdf, cos, d, 10.0, 1.0)  # true cos 0: no opacity at all (up to the 1e-5)
    assert a1.item() == pytest.approx(1e-5 / (0.5 + 1e-5), rel=1e-4)


def test_neus_weights_peak_at_the_plane():
    # a plane at distance d along the ray, hit at 60 degrees: f(t) = (d - t) cos60
    d, c = 0.73, 0.5
    t = torch.linspace(0.0, 2.0, 401)[None]  # section starts, spacing 0.005
    delta = torch.full_like(t, 0.005)
    mid = t + 0.0025
    sdf = (d - mid) * c
    w, _ = weights_from_alphas(neus_alphas(sdf, torch.full_like(t, -c), delta, 200.0, 1.0))
    peak = mid[0, w[0].argmax()].item()
    assert abs(peak - d) <= 0.005
    depth = (w * mid).sum().item() / w.sum().item()
    assert depth == pytest.approx(d, abs=2e-3)
    assert w.sum().item() == pytest.approx(1.0, abs=1e-3)


def test_laplace_cdf_and_volsdf_alphas():
    x = torch.tensor([-1.0, 0.0, 2.0])
    torch.testing.assert_close(
        laplace_cdf(x, 0.5), torch.tensor([0.5 * math.exp(-2), 0.5, 1 - 0.5 * math.exp(-4)])
    )
    # on the surface sigma = s / 2; with delta = 2 / s alpha = 1 - e^-1
    a = volsdf_alphas(torch.tensor([[0.0, -10.0, 10.0]]), torch.full((1, 3), 0.2), 10.0)
    assert a[0, 0].item() == pytest.approx(1 - math.exp(-1), rel=1e-6)
    assert a[0, 1].item() == pytest.approx(1 - math.exp(-2), rel=1e-4)  # deep inside: sigma = s
    assert a[0, 2].item() < 1e-20  # far outside: no opacity


def test_composite_by_hand():
    w = torch.tensor([[0.5, 0.25, 0.0]])
    c = torch.tensor([[[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]])
    bg = torch.tensor([0.2, 0.2, 0.2])
    out = composite(w, c, torch.tensor([0.25]), bg)
    torch.testing.assert_close(out, torch.tensor([[0.55, 0.30, 0.05]]))
    torch.testing.assert_close(composite(w, c), torch.tensor([[0.5, 0.25, 0.0]]))
    # T_end inferred as 1 - sum w when not given
    torch.testing.assert_close(composite(w, c, None, bg), out)


def test_empty_batch():
    w, t_end = weights_from_alphas(torch.zeros(0, 4))
    assert w.shape == (0, 4) and t_end.shape == (0,)
    assert composite(w, torch.zeros(0, 4, 3)).shape == (0, 3)
