"""Rays of a dataset in the MLP frame: the training ray bank and per-view rays for evaluation.

Two stores behind one bank: a rendered dataset (float images, a few hundred thousand rays)
keeps every ray precomputed (`RayBatch`, 44 bytes a ray); a dataset read from disk (8-bit
images, up to ~10^8 rays for 49 views of 1600 x 1200) keeps one int32/int64 row per ray, the
flat pixel index into its images, and makes origins, directions, the box interval and the float
colour per batch (`PixelRays`; `tests/test_recon_rays.py` checks the two against each other).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch import Tensor

from data.dataset import Dataset, pixel_rays
from recon.fields import Frame
from recon.placement import ray_box

__all__ = ["RayBatch", "PixelRays", "RayBank", "view_rays"]

# torch.multinomial takes at most 2^24 categories; above, rows are drawn by inverse CDF
MULTINOMIAL_MAX = 2**24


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

    @property
    def device(self) -> torch.device:
        return self.origins.device

    def take(self, idx: Tensor) -> RayBatch:
        """The rows `idx` [B] (their index recorded)."""
        mask = None if self.mask is None else self.mask[idx]
        prior_t = None if self.prior_t is None else self.prior_t[idx]
        return RayBatch(
            self.origins[idx], self.dirs[idx], self.near[idx], self.far[idx], self.rgb[idx], mask,
            idx, prior_t,
        )  # fmt: skip


def _view_geometry(
    dataset: Dataset, view: int, frame: Frame, device: torch.device | str
) -> tuple[Tensor, Tensor, Tensor, Tensor]:
    """origins, dirs [h*w, 3] (MLP frame, float32) and near, far [h*w] of one view's rays."""
    h, w = dataset.hw
    K = torch.as_tensor(dataset.K[view], dtype=torch.float64)
    c2w = torch.as_tensor(dataset.c2w[view], dtype=torch.float64)
    o, d = pixel_rays(K, c2w, h, w)
    o = frame.to_mlp(o).float().to(device)
    d = d.float().to(device)
    near, far, _ = ray_box(o, d)
    return o, d, near, far


def view_rays(
    dataset: Dataset, view: int, frame: Frame, device: torch.device | str = "cpu"
) -> RayBatch:
    """All h*w rays of one view (row-major), in the MLP frame, with their box interval."""
    o, d, near, far = _view_geometry(dataset, view, frame, device)
    rgb = torch.as_tensor(dataset.image(view), dtype=torch.float32).reshape(-1, 3)
    mask = None
    if dataset.masks is not None:
        mask = torch.as_tensor(np.asarray(dataset.masks[view])).reshape(-1).to(device)
    return RayBatch(o, d, near, far, rgb.to(device), mask)


@dataclass
class PixelRays:
    """The training rays of an 8-bit dataset as flat pixel rows (view · H·W + v · W + u), made
    into a RayBatch per batch: the same rays as view_rays (pixel centres, float64 until the MLP
    frame), with the colour converted to float only for the rows drawn."""

    rows: Tensor  # [P] int32 (int64 beyond 2^31 pixels): flat index into the images
    images: Tensor  # [N * H * W, 3] uint8 (the dataset's own array, not a copy)
    masks: Tensor | None  # [N * H * W] bool
    Kinv: Tensor  # [N, 3, 3] float64
    c2w: Tensor  # [N, 4, 4] float64
    frame: Frame
    hw: tuple[int, int]
    prior: Tensor | None = None  # [V, H * W] float32 prior distance (MLP frame), nan: none
    prior_slot: Tensor | None = None  # [N] int64: row of `prior` of each view, -1: none

    def __len__(self) -> int:
        return int(self.rows.shape[0])

    @property
    def device(self) -> torch.device:
        return self.rows.device

    @classmethod
    def from_dataset(
        cls,
        dataset: Dataset,
        ids: list[int],
        frame: Frame,
        device: torch.device | str = "cpu",
        prior_ray_depth: dict[int, np.ndarray] | None = None,
    ) -> PixelRays:
        """The pixels of views `ids` whose ray crosses the box, one view's rays at a time."""
        h, w = dataset.hw
        n_pix = h * w
        dtype = torch.int32 if dataset.num_views * n_pix < 2**31 else torch.int64
        rows = []
        for v in ids:
            _, _, near, far = _view_geometry(dataset, v, frame, device)
            keep = torch.nonzero(far > near).reshape(-1)
            rows.append((keep + v * n_pix).to(dtype))
        K = torch.as_tensor(np.asarray(dataset.K), dtype=torch.float64)
        images = torch.from_numpy(np.ascontiguousarray(dataset.images)).reshape(-1, 3)
        masks = None
        if dataset.masks is not None:
            masks = torch.from_numpy(np.ascontiguousarray(dataset.masks)).reshape(-1).to(device)
        out = cls(
            torch.cat(rows), images.to(device), masks, torch.linalg.inv(K).to(device),
            torch.as_tensor(np.asarray(dataset.c2w), dtype=torch.float64).to(device), frame, (h, w),
        )  # fmt: skip
        if prior_ray_depth is not None:
            slot = torch.full((dataset.num_views,), -1, dtype=torch.int64)
            nan = np.full(dataset.hw, np.nan, np.float32)
            depth = [np.asarray(prior_ray_depth.get(v, nan), np.float32).reshape(-1) for v in ids]
            slot[torch.as_tensor(ids)] = torch.arange(len(ids))
            out.prior = torch.from_numpy(np.stack(depth) / frame.scale).to(device)
            out.prior_slot = slot.to(device)
        return out

    def take(self, idx: Tensor) -> RayBatch:
        """The RayBatch of rows `idx` [B]."""
        flat = self.rows[idx].long()
        h, w = self.hw
        view, pixel = flat // (h * w), flat % (h * w)
        u, v = (pixel % w).double() + 0.5, (pixel // w).double() + 0.5
        pix = torch.stack([u, v, torch.ones_like(u)], dim=-1)  # [B, 3]
        c2w = self.c2w[view]  # [B, 4, 4]
        dirs = torch.einsum("bij,bjk,bk->bi", c2w[:, :3, :3], self.Kinv[view], pix)
        dirs = dirs / dirs.norm(dim=-1, keepdim=True)
        o = self.frame.to_mlp(c2w[:, :3, 3]).float()
        d = dirs.float()
        near, far, _ = ray_box(o, d)
        rgb = self.images[flat].float() / 255.0
        mask = None if self.masks is None else self.masks[flat]
        prior_t = None
        if self.prior is not None:
            slot = self.prior_slot[view]
            prior_t = self.prior[slot.clamp_min(0), pixel]
            prior_t = torch.where(slot >= 0, prior_t, torch.full_like(prior_t, float("nan")))
        return RayBatch(o, d, near, far, rgb, mask, idx, prior_t)


@dataclass
class RayBank:
    """Every training ray that crosses the box (the others see only the background).

    `errors` [P] holds the last photometric error seen on each ray (1 until first drawn), for
    error-guided sampling: a fraction of every batch is drawn with probability proportional to
    it, so that the few pixels that carry thin parts, holes and concavities are revisited within
    a short budget instead of about once (Neuralangelo, Sec. 5, names better pixel sampling as the
    open problem of its uniform sampling).
    """

    rays: RayBatch | PixelRays
    errors: Tensor | None = None  # [P]

    def __post_init__(self) -> None:
        if self.errors is None:
            self.errors = torch.ones(len(self.rays), device=self.rays.device)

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
        world units (nan where the prior has none); stored in the MLP frame. 8-bit images
        (a dataset read from disk) give a bank of PixelRays, float ones precomputed rays."""
        if dataset.images.dtype == np.uint8:
            rays = PixelRays.from_dataset(dataset, ids, frame, device, prior_ray_depth)
            if len(rays) == 0:
                raise ValueError(_no_rays(dataset))
            return cls(rays)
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
            raise ValueError(_no_rays(dataset))
        prior_t = None
        if prior_ray_depth is not None:
            prior_t = torch.cat([p.prior_t[m] for p, m in zip(parts, keep)])
        return cls(RayBatch(*cat, mask, prior_t=prior_t))

    def __len__(self) -> int:
        return len(self.rays)

    def sample(self, n: int, generator: torch.Generator, error_frac: float = 0.0) -> RayBatch:
        """n rays with replacement: n * error_frac of them with probability proportional to their
        last error, the rest uniformly."""
        n_err = int(round(n * error_frac))
        dev = self.rays.device
        idx = torch.randint(len(self.rays), (n - n_err,), generator=generator, device=dev)
        if n_err > 0:
            idx = torch.cat([idx, _weighted_rows(self.errors, n_err, generator)])
        return self.rays.take(idx)

    def update_errors(self, index: Tensor, err: Tensor) -> None:
        """Record the per-ray errors [R] of the rays drawn at rows `index` [R]."""
        self.errors[index] = err.detach().to(self.errors.dtype).clamp_min(1e-4)


def _no_rays(dataset: Dataset) -> str:
    return (
        f"dataset {dataset.name!r}: no training ray crosses the bbox "
        f"{np.asarray(dataset.bbox).tolist()}; check the cameras and the bbox"
    )


def _weighted_rows(weights: Tensor, n: int, generator: torch.Generator) -> Tensor:
    """n rows drawn with replacement with probability proportional to `weights` [P]:
    torch.multinomial up to its 2^24 categories, an inverse CDF (searchsorted on the cumulative
    sum, float64) beyond."""
    if weights.shape[0] <= MULTINOMIAL_MAX:
        return torch.multinomial(weights, n, replacement=True, generator=generator)
    cdf = torch.cumsum(weights.double(), 0)
    u = torch.rand(n, generator=generator, device=weights.device, dtype=torch.float64)
    rows = torch.searchsorted(cdf, u * cdf[-1], right=True)
    return rows.clamp_max(weights.shape[0] - 1)
