from __future__ import annotations

import math

import pytest
import torch

from recon.losses import curvature_loss, eikonal_loss, mask_loss, psnr, rgb_loss


def test_rgb_loss_by_hand():
    pred = torch.tensor([[0.5, 0.5, 0.5], [1.0, 0.0, 0.0]])
    gt = torch.tensor([[0.4, 0.5, 0.8], [1.0, 0.2, 0.0]])
    # |d| = 0.1, 0, 0.3, 0, 0.2, 0 -> mean 0.1; d^2 -> (0.01 + 0.09 + 0.04) / 6
    assert rgb_loss(pred, gt, "l1").item() == pytest.approx(0.1)
    assert rgb_loss(pred, gt, "l2").item() == pytest.approx(0.14 / 6)
    with pytest.raises(ValueError, match="shapes differ"):
        rgb_loss(pred, gt[:1])
    with pytest.raises(ValueError, match="loss.rgb"):
        rgb_loss(pred, gt, "huber")


def test_eikonal_loss_by_hand():
    grad = torch.tensor([[3.0, 4.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.5, 0.0]])
    # norms 5, 1, 0.5 -> (16 + 0 + 0.25) / 3
    assert eikonal_loss(grad).item() == pytest.approx(16.25 / 3)


def test_curvature_loss_by_hand():
    assert curvature_loss(torch.tensor([2.0, -1.0, 0.0, -3.0])).item() == pytest.approx(1.5)


def test_mask_loss_by_hand():
    o = torch.tensor([0.9, 0.2])
    m = torch.tensor([True, False])
    assert mask_loss(o, m).item() == pytest.approx(-(math.log(0.9) + math.log(0.8)) / 2)


def test_empty_inputs_give_zero():
    assert eikonal_loss(torch.zeros(0, 3)).item() == 0.0
    assert curvature_loss(torch.zeros(0)).item() == 0.0
    assert rgb_loss(torch.zeros(0, 3), torch.zeros(0, 3)).item() == 0.0
    assert mask_loss(torch.zeros(0), torch.zeros(0, dtype=torch.bool)).item() == 0.0


def test_psnr():
    a = torch.zeros(4, 3)
    assert psnr(a, a + 0.1) == pytest.approx(20.0)
    assert psnr(a, a) == float("inf")
