"""Shared pieces of the dataset formats.

The error type, 8-bit image I/O, the split and bbox derived for foreign datasets (no
surfbench.json), and the atomic output folder.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np
from PIL import Image

from data.errors import FormatError

__all__ = [
    "FormatError",
    "SIDECAR",
    "TEST_EVERY",
    "write_rgb",
    "write_mask",
    "read_images",
    "read_masks",
    "every_nth_split",
    "bbox_from_points",
    "bbox_from_cameras",
    "staging_dir",
    "image_files",
]

SIDECAR = "surfbench.json"  # written beside every export (data/formats/sidecar.py)
TEST_EVERY = 8  # foreign datasets: every 8th view is held out (the LLFF / mip-NeRF 360 convention)
IMAGE_EXTS = (".png", ".jpg", ".jpeg", ".PNG", ".JPG", ".JPEG")


# --- 8-bit images -------------------------------------------------------------------------------


def to_uint8(x: np.ndarray) -> np.ndarray:
    """Quantise [0, 1] floats to 8 bit: q = round(255 · clip(x, 0, 1)), so |q/255 − x| ≤ 0.5/255."""
    return np.round(np.clip(x, 0.0, 1.0) * 255.0).astype(np.uint8)


def write_rgb(path: Path, image: np.ndarray) -> None:
    """Write an [H, W, 3] image (float in [0, 1], or uint8 as it is) as an 8-bit RGB PNG."""
    Image.fromarray(image if image.dtype == np.uint8 else to_uint8(image)).save(path)


def write_mask(path: Path, mask: np.ndarray) -> None:
    """Write an [H, W] bool mask as an 8-bit PNG: 255 on the object, 0 elsewhere."""
    Image.fromarray(np.where(mask, 255, 0).astype(np.uint8)).save(path)


def _open(path: Path) -> Image.Image:
    try:
        img = Image.open(path)
        img.load()
    except (OSError, ValueError) as e:
        raise FormatError(f"{path}: cannot read image ({e})") from e
    return img


class _Stack:
    """[N, H, W, ...] filled one image at a time, allocated at the first (a list of images and
    then np.stack would hold every image twice at the peak)."""

    def __init__(self, paths: list[Path], dtype: type) -> None:
        self.paths, self.dtype, self.array = paths, dtype, None

    def put(self, i: int, arr: np.ndarray) -> None:
        if self.array is None:
            self.array = np.empty((len(self.paths), *arr.shape), dtype=self.dtype)
        if arr.shape[:2] != self.array.shape[1:3]:
            (h0, w0), (h, w) = self.array.shape[1:3], arr.shape[:2]
            raise FormatError(
                f"{self.paths[0].parent}: images differ in size ({self.paths[i].name} is "
                f"{w}x{h}, {self.paths[0].name} {w0}x{h0}); a dataset needs one image size "
                "(resize or undistort them to a common size)"
            )
        self.array[i] = arr


def _progress(paths: list[Path], what: str, progress: bool) -> Iterator[tuple[int, Path]]:
    from tqdm import tqdm

    where = paths[0].parent.name if paths else ""
    bar = tqdm(paths, desc=f"read {what} ({where})", disable=not progress, dynamic_ncols=True)
    return enumerate(bar)


def read_images(
    paths: list[Path], white_background: bool = False, progress: bool = False
) -> tuple[np.ndarray, np.ndarray | None]:
    """Read 8-bit RGB(A) images -> ([N, H, W, 3] uint8, [N, H, W] alpha mask or None).

    The images stay 8-bit (Dataset.image(i) gives floats): a real capture at full resolution
    fits in memory that way. RGBA images (Blender NeRF renders) are composited on white when
    `white_background` (C = α·rgb + (1 − α)), else on black, and rounded back to 8 bit; the
    alpha > 0.5 becomes the mask. `progress`: a bar over the files.
    """
    if not paths:
        raise FormatError("no image paths given")
    rgbs, alphas = _Stack(paths, np.uint8), _Stack(paths, bool)
    n_alpha = 0
    for i, p in _progress(paths, "images", progress):
        img = _open(p)
        has_alpha = img.mode in ("RGBA", "LA") or "transparency" in img.info
        if has_alpha:
            arr = np.asarray(img.convert("RGBA"), dtype=np.float32) / 255.0
            a = arr[..., 3:]
            bg = 1.0 if white_background else 0.0
            rgbs.put(i, to_uint8(arr[..., :3] * a + bg * (1.0 - a)))
            alphas.put(n_alpha, a[..., 0] > 0.5)
            n_alpha += 1
        else:
            rgbs.put(i, np.asarray(img.convert("RGB"), dtype=np.uint8))
    if n_alpha and n_alpha != len(paths):
        raise FormatError(f"{paths[0].parent}: some images have alpha and some do not")
    return rgbs.array, (alphas.array if n_alpha else None)


def read_masks(paths: list[Path], progress: bool = False) -> np.ndarray:
    """Read 8-bit masks (grey or RGB; > 127 on the object in any channel) -> [N, H, W] bool."""
    masks = _Stack(paths, bool)
    for i, p in _progress(paths, "masks", progress):
        masks.put(i, np.any(np.asarray(_open(p).convert("RGB")) > 127, axis=-1))
    return masks.array


def image_files(folder: Path) -> list[Path]:
    """The image files of a folder, sorted by name (how NeuS and IDR pair images with cameras)."""
    if not folder.is_dir():
        raise FormatError(f"{folder}: image folder not found")
    files = sorted(p for p in folder.iterdir() if p.suffix in IMAGE_EXTS and p.is_file())
    if not files:
        raise FormatError(f"{folder}: no .png/.jpg images in the folder")
    return files


# --- derived split and bbox for foreign datasets ------------------------------------------------


def every_nth_split(n: int, every: int = TEST_EVERY) -> tuple[list[int], list[int]]:
    """(train_ids, test_ids) with views 0, every, 2·every, … held out; one view trains and tests."""
    if n <= 0:
        raise FormatError("dataset has no views")
    test = list(range(0, n, every)) if n > 1 else [0]
    train = [i for i in range(n) if i not in set(test)] or [0]
    return train, test


def bbox_from_points(
    points: np.ndarray, lo: float = 1.0, hi: float = 99.0, margin: float = 0.05
) -> np.ndarray:
    """Robust box of a point cloud: the [lo, hi] percentile box grown by `margin` × its extent.

    box = [p_lo − m·(p_hi − p_lo), p_hi + m·(p_hi − p_lo)] per axis (outlier SfM points dropped).
    """
    points = np.asarray(points, dtype=np.float64)  # [P, 3]
    if points.ndim != 2 or points.shape[0] == 0 or points.shape[1] != 3:
        raise FormatError(f"need a non-empty [P, 3] point set, got shape {points.shape}")
    p_lo, p_hi = np.percentile(points, [lo, hi], axis=0)
    ext = p_hi - p_lo
    return np.stack([p_lo - margin * ext, p_hi + margin * ext])


def bbox_from_cameras(c2w: np.ndarray) -> np.ndarray:
    """Box for an object-centred capture, from the cameras alone.

    Centre c = argmin_x Σ_i ‖(I − d_i d_iᵀ)(x − o_i)‖² (the point nearest every optical axis,
    o_i the camera centre, d_i its viewing direction); half-size = ½ · median_i ‖o_i − c‖.
    Falls back to the mean camera centre when the axes are (near) parallel.
    """
    c2w = np.asarray(c2w, dtype=np.float64)  # [N, 4, 4]
    o, d = c2w[:, :3, 3], c2w[:, :3, 2]  # [N, 3] centres, +z viewing directions (OpenCV)
    d = d / np.linalg.norm(d, axis=1, keepdims=True)
    proj = np.eye(3)[None] - d[:, :, None] * d[:, None, :]  # [N, 3, 3]
    a, b = proj.sum(0), np.einsum("nij,nj->i", proj, o)
    if len(o) < 2 or np.linalg.cond(a) > 1e8:
        centre = o.mean(0)
    else:
        centre = np.linalg.solve(a, b)
    half = 0.5 * float(np.median(np.linalg.norm(o - centre, axis=1)))
    half = half if half > 0 else 1.0
    return np.stack([centre - half, centre + half])


# --- atomic output folder -----------------------------------------------------------------------


@contextmanager
def staging_dir(out_dir: Path) -> Iterator[Path]:
    """Write into a temporary sibling folder, then swap it in: a failed export leaves no half copy.

    An existing `out_dir` is replaced only when it is empty or a previous export (has
    surfbench.json); anything else is refused so that user data is never deleted.
    """
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise FormatError(f"{out_dir}: exists and is not a folder; choose another output path")
    if out_dir.is_dir() and any(out_dir.iterdir()) and not (out_dir / SIDECAR).exists():
        raise FormatError(
            f"{out_dir}: folder is not empty and is not a surfbench export; refusing to "
            "overwrite it (choose an empty or new folder)"
        )
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.", dir=out_dir.parent))
    try:
        yield tmp
        if out_dir.exists():
            shutil.rmtree(out_dir)
        os.replace(tmp, out_dir)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp)
