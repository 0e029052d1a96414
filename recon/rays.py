"""Rays of a dataset in the MLP frame: the training ray bank and per-view rays for evaluation."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch import Tensor

from data.dataset import Dataset, pixel_rays
from recon.fields import Frame
from recon.sampling import ray_box

__all__ = ["RayBatch", "RayBank", "view_rays"]


@dataclass
class RayBatch:
    origins: Tensor  # [R, 3] MLP frame
    dirs: Tensor  # [R, 3] unit
    near: Tensor  # [R]
    far: Tensor  # [R]
    rgb: Tensor  # [R, 3]
    mask: Tensor | None  # [R] bool
    index: Tensor | None = None  # [R] rows of the ray bank they were drawn from
    prior_t: Tensor | None = None  # [R] MVS prior distance along the ray (MLP frame), nan: none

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
    """Every training ray that crosses the box (the others see only the background).

    `errors` [P] holds the last photometric error seen on each ray (1 until first drawn), for
    error-guided sampling: a fraction of every batch is drawn with probability proportional to
    it, so that the few pixels that carry thin parts, holes and concavities are revisited within
    a short budget instead of about once (Neuralangelo, Sec. 5, names better pixel sampling as the
    open problem of its uniform sampling).
    """

    rays: RayBatch
    errors: Tensor | None = None  # [P]

    def __post_init__(self) -> None:
        if self.errors is None:
            self.errors = torch.ones(len(self.rays), device=self.rays.origins.device)

    @classmethod
    def from_dataset(
        cls,
        dataset: Dataset,
        ids: list[int],
        frame: Frame,
        device: torch.device | str = "cpu",
        prior_ray_depth: dict[int, np.ndarray] | None = None,
    ) -> RayBank:
        """`prior_ray_depth`: per view id, the prior's distance along the unit rays [H, W] in
        world units (nan where the prior has none); stored in the MLP frame."""
        parts = [view_rays(dataset, v, frame, device) for v in ids]
        if prior_ray_depth is not None:
            nan = np.full(dataset.hw, np.nan, np.float32)
            for v, p in zip(ids, parts):
                d = np.asarray(prior_ray_depth.get(v, nan), np.float32).reshape(-1)
                p.prior_t = torch.from_numpy(d / frame.scale).to(device)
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
        prior_t = None
        if prior_ray_depth is not None:
            prior_t = torch.cat([p.prior_t[m] for p, m in zip(parts, keep)])
        return cls(RayBatch(*cat, mask, prior_t=prior_t))

    def __len__(self) -> int:
        return len(self.rays)

    def sample(self, n: int, generator: torch.Generator, error_frac: float = 0.0) -> RayBatch:
        """n rays with replacement: n * error_frac of them with probability proportional to their
        last error, the rest uniformly."""
        r = self.rays
        n_err = int(round(n * error_frac))
        idx = torch.randint(len(r), (n - n_err,), generator=generator, device=r.origins.device)
        if n_err > 0:
            by_err = torch.multinomial(self.errors, n_err, replacement=True, generator=generator)
            idx = torch.cat([idx, by_err])
        mask = None if r.mask is None else r.mask[idx]
        prior_t = None if r.prior_t is None else r.prior_t[idx]
        return RayBatch(
            r.origins[idx], r.dirs[idx], r.near[idx], r.far[idx], r.rgb[idx], mask, idx, prior_t
        )

    def update_errors(self, index: Tensor, err: Tensor) -> None:
        """Record the per-ray errors [R] of the rays drawn at rows `index` [R]."""
        self.errors[index] = err.detach().to(self.errors.dtype).clamp_min(1e-4)
