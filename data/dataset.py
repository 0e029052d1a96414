"""The in-memory multi-view dataset shared by the renderer, the format importers and recon.

Conventions (fixed for the whole project):
- Cameras are pinhole, OpenCV axes: x right, y down, z forward (the camera looks along +z).
- `c2w` maps camera to world coordinates; `K` is the 3×3 intrinsic matrix in pixels; a pixel
  (u, v) has its centre at (u + 0.5, v + 0.5).
- Images are float32 RGB in [0, 1]; depth is the z-depth in world units (inf on background);
  `ray_depth` is the distance along the unit ray.
- `bbox` is the world-space box that holds the surface to reconstruct (recon normalises it).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch

__all__ = ["Dataset", "pixel_rays"]


@dataclass
class Dataset:
    """A set of posed images with (optional) exact ground truth."""

    name: str
    images: np.ndarray  # [N, H, W, 3] float32 in [0, 1]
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
    meta: dict[str, Any] = field(default_factory=dict)  # provenance: scene, resolution, seed, ...
    scene: Any = (
        None  # the synthetic.Scene it was rendered from (per-part metrics); None if imported
    )

    @property
    def num_views(self) -> int:
        return int(self.images.shape[0])

    @property
    def hw(self) -> tuple[int, int]:
        return int(self.images.shape[1]), int(self.images.shape[2])

    def validate(self) -> None:
        """Raise ValueError with a clear message when shapes or values are inconsistent."""
        n, h, w = self.images.shape[:3]
        checks = [
            (self.images.ndim == 4 and self.images.shape[3] == 3, "images must be [N, H, W, 3]"),
            (self.K.shape == (n, 3, 3), f"K must be [{n}, 3, 3], got {self.K.shape}"),
            (self.c2w.shape == (n, 4, 4), f"c2w must be [{n}, 4, 4], got {self.c2w.shape}"),
            (np.asarray(self.bbox).shape == (2, 3), "bbox must be [2, 3] (min corner, max corner)"),
            (bool(np.all(np.isfinite(self.images))), "images contain NaN or inf"),
            (all(0 <= i < n for i in self.train_ids + self.test_ids), "view ids out of range"),
            (len(self.train_ids) > 0, "no training views"),
        ]
        if self.masks is not None:
            checks.append((self.masks.shape == (n, h, w), f"masks must be [{n}, {h}, {w}]"))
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
