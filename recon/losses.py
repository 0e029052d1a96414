"""Losses (docs/design.md, "Formulas"): L = L_rgb + w_eik L_eik + w_curv L_curv (+ an optional
mask term).

Each takes plain tensors and returns a scalar; empty inputs give 0 (not NaN), so a batch without
extra points still trains.
"""

from __future__ import annotations

from typing import Literal

import torch
from torch import Tensor

__all__ = [
    "rgb_loss",
    "eikonal_loss",
    "curvature_loss",
    "mask_loss",
    "prop_loss",
    "nocc_loss",
    "interlevel_loss",
    "psnr",
    "psnr_from_mse",
]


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


def prop_loss(mids: Tensor, weights: Tensor, t_prior: Tensor, eps: float) -> Tensor:
    """MegaSurf Eq. 5: L_prop = mean over rays of 1 - sum_{i: |t_i - t_prior| < eps} w_i.

    mids, weights: [R, S] sample distances and their weights; t_prior: [R] (rays without a prior
    are left out by the caller). Example: weights (0.2, 0.7, 0.1) at t = (1, 2, 3), t_prior = 2,
    eps = 0.5: 1 - 0.7 = 0.3."""
    if weights.numel() == 0:
        return weights.new_zeros(())
    inside = (mids - t_prior[:, None]).abs() < eps
    return (1.0 - (weights * inside).sum(-1)).mean()


def nocc_loss(mids: Tensor, weights: Tensor, rgb: Tensor, t_prior: Tensor, eps: float) -> Tensor:
    """MegaSurf Eq. 8: L_nocc = mean over rays of || sum_{i: t_i < t_prior - eps} w_i c_i ||_1.

    rgb: [R, S, 3] the colours of the samples. Example: one ray, w = (0.5, 0.5) at t = (1, 3),
    c = ((0.2, 0.4, 0.6), (1, 1, 1)), t_prior = 2.5, eps = 0.1: 0.5 (0.2 + 0.4 + 0.6) = 0.6."""
    if weights.numel() == 0:
        return weights.new_zeros(())
    front = (mids < (t_prior[:, None] - eps)).to(weights.dtype)
    return ((front * weights)[..., None] * rgb).sum(-2).abs().sum(-1).mean()


def interlevel_loss(t_fine: Tensor, w_fine: Tensor, t_coarse: Tensor, w_coarse: Tensor) -> Tensor:
    """mip-NeRF 360's proposal loss: the coarse weights must bound the fine ones.

    t_*: [R, S + 1] interval edges, w_*: [R, S] weights. For each fine interval the bound is the
    coarse weight mass of the coarse intervals that overlap it (the outer measure); the loss is
    mean sum max(0, w_fine - bound)^2 / (w_fine + 1e-7), with w_fine not back-propagated.
    Example: one fine interval [0, 1] of weight 1 inside a coarse [0, 2] of weight 0.5:
    (1 - 0.5)^2 / 1 = 0.25."""
    if w_fine.numel() == 0:
        return w_fine.new_zeros(())
    w_fine = w_fine.detach()
    cw = torch.cat([torch.zeros_like(w_coarse[:, :1]), torch.cumsum(w_coarse, dim=-1)], dim=-1)
    t_coarse = t_coarse.contiguous()
    lo = torch.searchsorted(t_coarse, t_fine[:, :-1].contiguous(), right=True) - 1
    hi = torch.searchsorted(t_coarse, t_fine[:, 1:].contiguous(), right=False)
    n = t_coarse.shape[1] - 1
    lo, hi = lo.clamp(0, n), hi.clamp(0, n)
    bound = cw.gather(1, hi) - cw.gather(1, lo)
    return ((w_fine - bound).clamp_min(0.0).square() / (w_fine + 1e-7)).sum(-1).mean()


def psnr(pred: Tensor, target: Tensor) -> float:
    """PSNR = -10 log10(mean (C - C_gt)^2) for images in [0, 1] (inf when equal)."""
    return psnr_from_mse(float((pred - target).square().mean()))


def psnr_from_mse(mse: float) -> float:
    """-10 log10(mse) (inf for 0)."""
    return float("inf") if mse == 0 else -10.0 * torch.log10(torch.tensor(mse)).item()
