from __future__ import annotations

import numpy as np
import pytest

from eval.image import MAX_PSNR, image_metrics, psnr, ssim

C1, C2 = 0.01**2, 0.03**2


def test_psnr_of_constant_images_with_known_mse():
    pred, gt = np.full((4, 5, 3), 0.5), np.full((4, 5, 3), 0.6)  # MSE = 0.1² = 0.01
    assert psnr(pred, gt) == pytest.approx(20.0)
    assert psnr(np.zeros((4, 4)), np.full((4, 4), 0.5)) == pytest.approx(10 * np.log10(1 / 0.25))


def test_psnr_of_identical_images_is_capped():
    img = np.random.default_rng(0).random((8, 8, 3))
    assert psnr(img, img) == MAX_PSNR


def test_psnr_with_a_mask_uses_the_masked_pixels_only():
    pred = np.zeros((4, 4, 3))
    gt = np.ones((4, 4, 3))
    gt[:2] = 0.1  # the top half is off by 0.1 (MSE 0.01), the bottom half by 1
    mask = np.zeros((4, 4), dtype=bool)
    mask[:2] = True
    assert psnr(pred, gt, mask) == pytest.approx(20.0)
    assert psnr(pred, gt, mask[..., None]) == pytest.approx(20.0)
    # unmasked: MSE = (0.01 + 1) / 2
    assert psnr(pred, gt) == pytest.approx(-10 * np.log10(0.505))
    with pytest.raises(ValueError, match="no pixel"):
        psnr(pred, gt, np.zeros((4, 4), dtype=bool))
    with pytest.raises(ValueError, match="does not match"):
        psnr(pred, gt, np.ones((3, 4), dtype=bool))


def test_ssim_of_identical_images_is_one():
    img = np.random.default_rng(1).random((16, 16, 3))
    assert ssim(img, img) == pytest.approx(1.0, abs=1e-12)


def test_ssim_of_constant_images_is_the_luminance_term():
    # σx = σy = σxy = 0: SSIM = (2ab + C1)/(a² + b² + C1) · C2/C2
    a, b = 0.2, 0.4
    expected = (2 * a * b + C1) / (a * a + b * b + C1)
    assert ssim(np.full((12, 12, 3), a), np.full((12, 12, 3), b)) == pytest.approx(expected)


def _ssim_numpy(x: np.ndarray, y: np.ndarray) -> float:
    """The formula directly: an 11×11 Gaussian (σ = 1.5) window at every position where it fits,
    population statistics, mean over positions and channels."""
    r = np.arange(-5, 6)
    g = np.exp(-(r**2) / (2 * 1.5**2))
    w = np.outer(g, g) / np.outer(g, g).sum()  # [11, 11]
    h, wd, c = x.shape
    vals = []
    for ch in range(c):
        for i in range(h - 10):
            for j in range(wd - 10):
                px, py = x[i : i + 11, j : j + 11, ch], y[i : i + 11, j : j + 11, ch]
                mx, my = (w * px).sum(), (w * py).sum()
                vx, vy = (w * px * px).sum() - mx**2, (w * py * py).sum() - my**2
                cxy = (w * px * py).sum() - mx * my
                num = (2 * mx * my + C1) * (2 * cxy + C2)
                vals.append(num / ((mx**2 + my**2 + C1) * (vx + vy + C2)))
    return float(np.mean(vals))


def test_ssim_matches_a_direct_numpy_computation():
    rng = np.random.default_rng(2)
    x = rng.random((16, 17, 3))
    y = np.clip(x + rng.normal(scale=0.1, size=x.shape), 0, 1)
    assert ssim(x, y) == pytest.approx(_ssim_numpy(x, y), abs=1e-9)
    gray = ssim(x[..., 0], y[..., 0])
    assert gray == pytest.approx(_ssim_numpy(x[..., :1], y[..., :1]), abs=1e-9)


def test_ssim_needs_an_11_pixel_window():
    with pytest.raises(ValueError, match="11x11"):
        ssim(np.zeros((10, 20, 3)), np.zeros((10, 20, 3)))


def test_image_metrics_means_and_per_view_lists():
    gts = [np.full((12, 12, 3), 0.5), np.full((12, 12, 3), 0.5)]
    preds = [np.full((12, 12, 3), 0.6), np.full((12, 12, 3), 0.5 + 0.1 / np.sqrt(10))]
    out = image_metrics(preds, gts)
    assert set(out) == {"psnr", "ssim", "psnr_per_view", "ssim_per_view"}
    np.testing.assert_allclose(out["psnr_per_view"], [20.0, 30.0])  # MSE 0.01 and 0.001
    assert out["psnr"] == pytest.approx(25.0)
    assert len(out["ssim_per_view"]) == 2
    assert out["ssim"] == pytest.approx(np.mean(out["ssim_per_view"]))
    masked = image_metrics(preds, gts, masks=[np.ones((12, 12), bool)] * 2)
    assert masked["psnr"] == pytest.approx(25.0)


def test_image_metrics_names_the_view_with_nan_or_inf():
    good = np.full((12, 12, 3), 0.5)
    bad = good.copy()
    bad[3, 4, 1] = np.nan
    with pytest.raises(ValueError, match=r"view 1"):
        image_metrics([good, bad], [good, good])
    bad[3, 4, 1] = np.inf
    with pytest.raises(ValueError, match=r"gt \(view 0\)"):
        image_metrics([good], [bad])


def test_image_metrics_rejects_bad_inputs():
    img = np.full((12, 12, 3), 0.5)
    with pytest.raises(ValueError, match="same non-zero number"):
        image_metrics([], [])
    with pytest.raises(ValueError, match="same non-zero number"):
        image_metrics([img], [img, img])
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        image_metrics([img * 255], [img])
    with pytest.raises(ValueError, match="differ in shape"):
        image_metrics([img], [img[:11]])
    with pytest.raises(ValueError, match="masks"):
        image_metrics([img], [img], masks=[])
