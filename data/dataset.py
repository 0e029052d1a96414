"""The in-memory multi-view dataset shared by the renderer, the format importers and recon.

Conventions (fixed for the whole project):
- Cameras are pinhole, OpenCV axes: x right, y down, z forward (the camera looks along +z).
- `c2w` maps camera to world coordinates; `K` is the 3×3 intrinsic matrix in pixels; a pixel
  (u, v) has its centre at (u + 0.5, v + 0.5).
- Images are RGB: float32 in [0, 1] when rendered in memory, uint8 (value / 255) when read from
  disk, which keeps a real capture small (49 views of 1600 x 1200 are 282 MB as uint8, four
  times that as float32); `image(i)` / `float_images()` give float32 in [0, 1] for either.
  Depth is the z-depth in world units (inf on background); `ray_depth` is the distance along
  the unit ray.
- `bbox` is the world-space box that holds the surface to reconstruct (recon normalises it);
  `sphere`, when set, is the region of interest inside it (IDR/NeuS's unit sphere).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch

__all__ = ["Dataset", "pixel_rays", "to_float"]


def to_float(images: np.ndarray) -> np.ndarray:
    """uint8 images as float32 value / 255 (what reading them as floats gave); float32 images
    unchanged (the same array)."""
    if images.dtype == np.uint8:
        return images.astype(np.float32) / np.float32(255.0)
    return images


@dataclass
class Dataset:
    """A set of posed images with (optional) exact ground truth."""

    name: str
    images: np.ndarray  # [N, H, W, 3] float32 in [0, 1], or uint8 (read from disk)
    K: np.ndarray  # [N, 3, 3] float64 intrinsics
    c2w: np.ndarray  # [N, 4, 4] float64 camera-to-world, OpenCV axes
    train_ids: list[int]
    test_ids: list[int]
    bbox: np.ndarray  # [2, 3] world-space min / max corner of the region to reconstruct
    masks: np.ndarray | None = None  # [N, H, W] bool, True on the object
    depth: np.ndarray | None = None  # [N, H, W] float32 z-depth, inf on background
    ray_depth: np.ndarray | None = None  # [N, H, W] float32 distance along the ray
    normals: np.ndarray | None = None  # [N, H, W, 3] float32 world-space unit normals
    gt_mesh: Any = None  # trimesh.Trimesh of the exact surface (dense marching cubes or a scan)
    gt_points: np.ndarray | None = None  # [M, 3] points sampled on the exact surface
    gt_sdf: Callable[[torch.Tensor], torch.Tensor] | None = None  # [P, 3] -> [P], exact SDF
    # how the GT is measured: an eval protocol (docs/metrics.md) and its parameters, e.g.
    # "dtu" with {"obs_mask": "ObsMask24_10.mat", "plane": "Plane24.mat"} for DTU's points
    gt_protocol: str = "synthetic"
    gt_params: dict[str, Any] = field(default_factory=dict)
    meta: dict[str, Any] = field(default_factory=dict)  # provenance: scene, resolution, seed, ...
    scene: Any = (
        None  # the synthetic.Scene it was rendered from (per-part metrics); None if imported
    )
    # [4] world centre (x, y, z) and radius of the region of interest when it is a ball inside
    # the bbox (IDR/NeuS: scale_mat maps the unit sphere to it); None: the bbox is the region
    sphere: np.ndarray | None = None
    # how it was read from disk (data.load_dataset): {path, format, downscale, max_side,
    # read_hw: the size of its files}; None for a dataset rendered in memory
    source: dict[str, Any] | None = None

    @property
    def num_views(self) -> int:
        return int(self.images.shape[0])

    @property
    def hw(self) -> tuple[int, int]:
        return int(self.images.shape[1]), int(self.images.shape[2])

    def image(self, i: int) -> np.ndarray:
        """View i as float32 [H, W, 3] in [0, 1] (uint8 images / 255, float ones as they are)."""
        return to_float(self.images[i])

    def float_images(self, ids: list[int] | None = None) -> np.ndarray:
        """The images (or those of `ids`) as float32 [N, H, W, 3] in [0, 1]; float images are
        returned as they are (no copy without `ids`)."""
        return to_float(self.images if ids is None else self.images[ids])

    def validate(self) -> None:
        """Raise ValueError with a clear message when shapes or values are inconsistent."""
        n, h, w = self.images.shape[:3]
        dtype = self.images.dtype
        finite = dtype == np.uint8 or bool(np.isfinite(self.images).all())
        checks = [
            (self.images.ndim == 4 and self.images.shape[3] == 3, "images must be [N, H, W, 3]"),
            (dtype in (np.float32, np.uint8), f"images must be float32 or uint8, got {dtype}"),
            (self.K.shape == (n, 3, 3), f"K must be [{n}, 3, 3], got {self.K.shape}"),
            (self.c2w.shape == (n, 4, 4), f"c2w must be [{n}, 4, 4], got {self.c2w.shape}"),
            (np.asarray(self.bbox).shape == (2, 3), "bbox must be [2, 3] (min corner, max corner)"),
            (finite, "images contain NaN or inf"),
            (all(0 <= i < n for i in self.train_ids + self.test_ids), "view ids out of range"),
            (len(self.train_ids) > 0, "no training views"),
        ]
        if self.masks is not None:
            checks.append((self.masks.shape == (n, h, w), f"masks must be [{n}, {h}, {w}]"))
        if self.sphere is not None:
            ok = np.shape(self.sphere) == (4,) and float(self.sphere[3]) > 0
            checks.append((ok, "sphere must be [x, y, z, radius] with radius > 0"))
        for ok, msg in checks:
            if not ok:
                raise ValueError(f"dataset {self.name!r}: {msg}")


def pixel_rays(
    K: torch.Tensor, c2w: torch.Tensor, h: int, w: int
) -> tuple[torch.Tensor, torch.Tensor]:
    """World-space rays through every pixel centre of one camera.

    K: [3, 3], c2w: [4, 4]. Returns origins [h*w, 3] and unit directions [h*w, 3], row-major
    (pixel (u, v) is at index v*w + u).
    """
    v, u = torch.meshgrid(
        torch.arange(h, dtype=c2w.dtype, device=c2w.device),
        torch.arange(w, dtype=c2w.dtype, device=c2w.device),
        indexing="ij",
    )
    pix = torch.stack([u + 0.5, v + 0.5, torch.ones_like(u)], dim=-1).reshape(-1, 3)
    dirs_cam = pix @ torch.linalg.inv(K.to(c2w.dtype)).T  # [h*w, 3]
    dirs = dirs_cam @ c2w[:3, :3].T
    dirs = dirs / dirs.norm(dim=-1, keepdim=True)
    origins = c2w[:3, 3].expand_as(dirs)
    return origins, dirs
