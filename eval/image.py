"""Image metrics on held-out views: PSNR and SSIM on [0, 1] images (docs/metrics.md, "Images").

SSIM convention (pinned; implementations differ by several points on the same images):
scikit-image's `structural_similarity` with a Gaussian window (gaussian_weights=True, sigma=1.5,
truncate 3.5 → an 11×11 window), use_sample_covariance=False (population variances, as Wang et
al. 2004), data_range=1, K1 = 0.01, K2 = 0.03, computed per colour channel and averaged, with the
5-pixel border (where the window leaves the image) excluded from the mean. What changes the number:
the window (skimage's default is a 7×7 uniform one), the covariance normalisation (N vs N − 1),
data_range (inferred from the dtype when not given), grayscale conversion instead of per-channel,
border handling (zero/reflect padding vs cropping) and the 2× down-sampling of Wang's MATLAB code.
docs/metrics.md gives measured differences.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from skimage.metrics import structural_similarity

__all__ = ["MAX_PSNR", "psnr", "ssim", "image_metrics"]

MAX_PSNR = 100.0  # dB; identical images (MSE = 0) score this instead of +inf
_RANGE_TOL = 1e-4  # renderers may overshoot [0, 1] by float rounding; more is a user error


def _check(img: np.ndarray, what: str, view: int | None) -> np.ndarray:
    img = np.asarray(img, dtype=np.float64)
    where = f" (view {view})" if view is not None else ""
    if img.ndim not in (2, 3) or img.size == 0:
        raise ValueError(f"{what}{where}: expected an [H, W] or [H, W, C] image, got {img.shape}")
    if not np.isfinite(img).all():
        n = int((~np.isfinite(img)).sum())
        raise ValueError(f"{what}{where}: {n} NaN or inf values; fix the renderer output")
    lo, hi = float(img.min()), float(img.max())
    if lo < -_RANGE_TOL or hi > 1 + _RANGE_TOL:
        raise ValueError(f"{what}{where}: values in [{lo:.4g}, {hi:.4g}]; images must be in [0, 1]")
    return np.clip(img, 0.0, 1.0)


def _pair(pred, gt, view: int | None) -> tuple[np.ndarray, np.ndarray]:
    p, g = _check(pred, "pred", view), _check(gt, "gt", view)
    if p.shape != g.shape:
        where = f" (view {view})" if view is not None else ""
        raise ValueError(f"pred {p.shape} and gt {g.shape} differ in shape{where}")
    return p, g


def _psnr(p: np.ndarray, g: np.ndarray, mask, view: int | None) -> float:
    err = (p - g) ** 2  # [H, W, C] or [H, W]
    if mask is not None:
        m = np.asarray(mask).astype(bool)
        m = m.reshape(m.shape[:2]) if m.ndim == 3 and m.shape[2] == 1 else m
        if m.shape != p.shape[:2]:
            raise ValueError(f"mask {m.shape} does not match the image {p.shape[:2]} (view {view})")
        if not m.any():
            raise ValueError(f"mask selects no pixel (view {view}); PSNR is undefined")
        err = err[m]  # [K, C] or [K]
    mse = float(err.mean())
    return MAX_PSNR if mse <= 10 ** (-MAX_PSNR / 10) else -10.0 * math.log10(mse)


def psnr(pred: np.ndarray, gt: np.ndarray, mask: np.ndarray | None = None) -> float:
    """PSNR = 10 log10(1 / MSE) in dB for [0, 1] images, MSE over all pixels and channels (with a
    mask [H, W]: over the masked pixels only). Capped at `MAX_PSNR` when MSE ≤ 1e-10.

    >>> round(psnr(np.zeros((2, 2, 3)), np.full((2, 2, 3), 0.1)), 6)  # MSE = 0.01
    20.0
    """
    p, g = _pair(pred, gt, None)
    return _psnr(p, g, mask, None)


def _ssim(p: np.ndarray, g: np.ndarray, view: int | None) -> float:
    if min(p.shape[:2]) < 11:
        where = f" (view {view})" if view is not None else ""
        raise ValueError(f"SSIM needs images of at least 11x11 pixels, got {p.shape[:2]}{where}")
    value = structural_similarity(
        p, g, gaussian_weights=True, sigma=1.5, use_sample_covariance=False,
        data_range=1.0, channel_axis=-1 if p.ndim == 3 else None,
    )  # fmt: skip
    return float(value)


def ssim(pred: np.ndarray, gt: np.ndarray) -> float:
    """Mean SSIM (Wang et al. 2004) with the convention in the module docstring:

    SSIM(x, y) = (2 μx μy + C1)(2 σxy + C2) / ((μx² + μy² + C1)(σx² + σy² + C2)),
    C1 = (0.01·1)², C2 = (0.03·1)², local statistics under an 11×11 Gaussian window, σ = 1.5.
    Images must be at least 11 pixels on each side.
    """
    p, g = _pair(pred, gt, None)
    return _ssim(p, g, None)


def image_metrics(
    preds: Sequence[np.ndarray] | np.ndarray,
    gts: Sequence[np.ndarray] | np.ndarray,
    masks: Sequence[np.ndarray] | np.ndarray | None = None,
) -> dict:
    """PSNR and SSIM per view, and their means over views.

    Returns {"psnr", "ssim", "psnr_per_view", "ssim_per_view"}. Masks restrict PSNR only; SSIM is
    computed on the full images (its window statistics are not defined on a pixel subset).
    A NaN or inf raises ValueError naming the view index.
    """
    if len(preds) == 0 or len(preds) != len(gts):
        raise ValueError(f"need the same non-zero number of views, got {len(preds)} and {len(gts)}")
    if masks is not None and len(masks) != len(preds):
        raise ValueError(f"got {len(masks)} masks for {len(preds)} views")
    psnrs, ssims = [], []
    for i in range(len(preds)):
        p, g = _pair(preds[i], gts[i], i)
        psnrs.append(_psnr(p, g, None if masks is None else masks[i], i))
        ssims.append(_ssim(p, g, i))
    return {
        "psnr": float(np.mean(psnrs)),
        "ssim": float(np.mean(ssims)),
        "psnr_per_view": psnrs,
        "ssim_per_view": ssims,
    }
