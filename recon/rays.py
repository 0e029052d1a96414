"""Rays of a dataset in the MLP frame: the training ray bank and per-view rays for evaluation."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch import Tensor

from recon.fields import Frame
from recon.sampling import ray_box
from synthetic.dataset import Dataset, pixel_rays

__all__ = ["RayBatch", "RayBank", "view_rays"]


@dataclass
class RayBatch:
    origins: Tensor  # [R, 3] MLP frame
    dirs: Tensor  # [R, 3] unit
    near: Tensor  # [R]
    far: Tensor  # [R]
    rgb: Tensor  # [R, 3]
    mask: Tensor | None  # [R] bool

    def __len__(self) -> int:
        return int(self.origins.shape[0])


def view_rays(
    dataset: Dataset, view: int, frame: Frame, device: torch.device | str = "cpu"
) -> RayBatch:
    """All h*w rays of one view (row-major), in the MLP frame, with their box interval."""
    h, w = dataset.hw
    K = torch.as_tensor(dataset.K[view], dtype=torch.float64)
    c2w = torch.as_tensor(dataset.c2w[view], dtype=torch.float64)
    o, d = pixel_rays(K, c2w, h, w)
    o = frame.to_mlp(o).float().to(device)
    d = d.float().to(device)
    near, far, _ = ray_box(o, d)
    rgb = torch.as_tensor(np.asarray(dataset.images[view]), dtype=torch.float32).reshape(-1, 3)
    mask = None
    if dataset.masks is not None:
        mask = torch.as_tensor(np.asarray(dataset.masks[view])).reshape(-1).to(device)
    return RayBatch(o, d, near, far, rgb.to(device), mask)


@dataclass
class RayBank:
    """Every training ray that crosses the box (the others see only the background)."""

    rays: RayBatch

    @classmethod
    def from_dataset(
        cls, dataset: Dataset, ids: list[int], frame: Frame, device: torch.device | str = "cpu"
    ) -> RayBank:
        parts = [view_rays(dataset, v, frame, device) for v in ids]
        keep = [p.far > p.near for p in parts]
        cat = [
            torch.cat([getattr(p, k)[m] for p, m in zip(parts, keep)])
            for k in ("origins", "dirs", "near", "far", "rgb")
        ]
        mask = None
        if all(p.mask is not None for p in parts):
            mask = torch.cat([p.mask[m] for p, m in zip(parts, keep)])
        if cat[0].shape[0] == 0:
            raise ValueError(
                f"dataset {dataset.name!r}: no training ray crosses the bbox "
                f"{np.asarray(dataset.bbox).tolist()}; check the cameras and the bbox"
            )
        return cls(RayBatch(*cat, mask))

    def __len__(self) -> int:
        return len(self.rays)

    def sample(self, n: int, generator: torch.Generator) -> RayBatch:
        """n rays drawn uniformly with replacement."""
        r = self.rays
        idx = torch.randint(len(r), (n,), generator=generator, device=r.origins.device)
        mask = None if r.mask is None else r.mask[idx]
        return RayBatch(r.origins[idx], r.dirs[idx], r.near[idx], r.far[idx], r.rgb[idx], mask)
