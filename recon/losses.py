"""Losses (DESIGN.md "Formulas"): L = L_rgb + w_eik L_eik + w_curv L_curv (+ an optional mask term).

Each takes plain tensors and returns a scalar; empty inputs give 0 (not NaN), so a batch without
extra points still trains.
"""

from __future__ import annotations

from typing import Literal

import torch
from torch import Tensor

__all__ = ["rgb_loss", "eikonal_loss", "curvature_loss", "mask_loss", "psnr"]


def rgb_loss(pred: Tensor, target: Tensor, kind: Literal["l1", "l2"] = "l1") -> Tensor:
    """L_rgb = mean |C - C_gt| (l1) or mean (C - C_gt)^2 (l2) over rays and channels."""
    if pred.shape != target.shape:
        raise ValueError(f"rgb_loss: shapes differ, {tuple(pred.shape)} vs {tuple(target.shape)}")
    if pred.numel() == 0:
        return pred.new_zeros(())
    diff = pred - target
    if kind == "l1":
        return diff.abs().mean()
    if kind == "l2":
        return diff.square().mean()
    raise ValueError(f"loss.rgb must be 'l1' or 'l2', got {kind!r}")


def eikonal_loss(grad: Tensor) -> Tensor:
    """L_eik = mean_i (||grad f(x_i)|| - 1)^2. grad: [N, 3]."""
    if grad.numel() == 0:
        return grad.new_zeros(())
    return (grad.norm(dim=-1) - 1.0).square().mean()


def curvature_loss(laplacian: Tensor) -> Tensor:
    """L_curv = mean_i |Lap f(x_i)|. laplacian: [N]."""
    if laplacian.numel() == 0:
        return laplacian.new_zeros(())
    return laplacian.abs().mean()


def mask_loss(opacity: Tensor, mask: Tensor) -> Tensor:
    """Binary cross-entropy between the ray opacity sum_i w_i [R] and the object mask [R]."""
    if opacity.numel() == 0:
        return opacity.new_zeros(())
    o = opacity.clamp(1e-4, 1.0 - 1e-4)
    m = mask.to(o.dtype)
    return -(m * torch.log(o) + (1.0 - m) * torch.log(1.0 - o)).mean()


def psnr(pred: Tensor, target: Tensor) -> float:
    """PSNR = -10 log10(mean (C - C_gt)^2) for images in [0, 1] (inf when equal)."""
    mse = float((pred - target).square().mean())
    return float("inf") if mse == 0 else -10.0 * torch.log10(torch.tensor(mse)).item()
