"""Downscaling a dataset as it is read: `load_dataset(path, downscale=4)` or `max_side=400`.

Images are resized with an area filter (PIL's BOX: every output pixel is the area-weighted mean
of the input pixels it covers), masks with the same filter on 0/1 values and a cut at 0.5 (the
pixel is on the object when more than half its area is). With pixel (u, v) centred at
(u + 0.5, v + 0.5) (data/dataset.py), an image of W x H resized to W' x H' maps the continuous
pixel coordinate x to x · W'/W and y to y · H'/H, so the intrinsics scale by
K' = diag(W'/W, H'/H, 1) · K: f_x, the skew and c_x by W'/W, f_y and c_y by H'/H, with no
half-pixel shift (that shift belongs to the convention with centres at integers).

Per-pixel ground truth (depth, ray depth, normals) has no area average that stays exact at a
depth edge, so a downscaled dataset drops it; the GT mesh and points are kept.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from PIL import Image

from data.dataset import Dataset
from data.errors import FormatError

__all__ = ["scaled_size", "scale_intrinsics", "resize_image", "resize_mask", "downscale_dataset"]


def scaled_size(hw: tuple[int, int], downscale: float = 1.0, max_side: int | None = None) -> tuple:
    """(H', W'): H / downscale and W / downscale rounded, made smaller still when the longer side
    would exceed `max_side`; each at least 1 px."""
    if not downscale >= 1.0:
        raise FormatError(f"downscale must be a number >= 1, got {downscale!r}")
    if max_side is not None and max_side < 1:
        raise FormatError(f"max_side must be a whole number >= 1, got {max_side!r}")
    h, w = hw
    s = 1.0 / float(downscale)
    if max_side is not None:
        s = min(s, max_side / max(h, w))
    return max(1, round(h * s)), max(1, round(w * s))


def scale_intrinsics(K: np.ndarray, hw: tuple[int, int], new_hw: tuple[int, int]) -> np.ndarray:
    """K [..., 3, 3] of images of size hw resized to new_hw: diag(W'/W, H'/H, 1) · K."""
    sy, sx = new_hw[0] / hw[0], new_hw[1] / hw[1]
    return np.diag([sx, sy, 1.0]) @ np.asarray(K, dtype=np.float64)


def _area(channel: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """One [H, W] channel area-resized in float32 (PIL's mode F: no rounding in between)."""
    img = Image.fromarray(np.ascontiguousarray(channel, dtype=np.float32), "F")
    return np.asarray(img.resize(size, Image.Resampling.BOX))


def resize_image(image: np.ndarray, new_hw: tuple[int, int]) -> np.ndarray:
    """[H, W, 3] uint8 or float32 image area-resized to new_hw, dtype kept (uint8 rounded
    once at the end; PIL's own 8-bit path rounds after each of its two passes)."""
    size = (new_hw[1], new_hw[0])  # PIL takes (width, height)
    out = np.stack([_area(image[..., c], size) for c in range(image.shape[-1])], axis=-1)
    if image.dtype == np.uint8:
        return np.clip(np.round(out), 0, 255).astype(np.uint8)
    return out.astype(np.float32)


def resize_mask(mask: np.ndarray, new_hw: tuple[int, int]) -> np.ndarray:
    """[H, W] bool mask area-resized to new_hw: covered area > 0.5."""
    return _area(mask, (new_hw[1], new_hw[0])) > 0.5


def downscale_dataset(ds: Dataset, downscale: float = 1.0, max_side: int | None = None) -> Dataset:
    """`ds` with its images, masks and intrinsics at scaled_size(ds.hw, downscale, max_side);
    `ds` itself when that is its size."""
    hw = ds.hw
    new_hw = scaled_size(hw, downscale, max_side)
    if new_hw == hw:
        return ds
    images = np.empty((ds.num_views, *new_hw, 3), dtype=ds.images.dtype)
    for i in range(ds.num_views):
        images[i] = resize_image(ds.images[i], new_hw)
    masks = None
    if ds.masks is not None:
        masks = np.stack([resize_mask(m, new_hw) for m in ds.masks])
    return dataclasses.replace(
        ds,
        images=images,
        masks=masks,
        K=scale_intrinsics(ds.K, hw, new_hw),
        depth=None,
        ray_depth=None,
        normals=None,
    )
