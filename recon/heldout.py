"""After training, what needs the trained model: choosing the held-out views and rendering them.

Held-out views are evaluated at the dataset's (training) resolution, or `eval.downscale` times
smaller (`held_out_set`). Their figures (PSNR / SSIM, mask IoU), and those of the mesh, need no
model: eval/run_figures.py computes them.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import torch
from tqdm import tqdm

from data.dataset import Dataset
from data.downscale import downscale_dataset
from recon.config import EvalConfig
from recon.fields import Frame
from recon.model import SurfaceModel
from recon.rays import view_rays
from recon.schedule import StepState

__all__ = ["held_out_views", "held_out_set", "render_view", "render_views"]


def held_out_views(dataset: Dataset, cfg: EvalConfig) -> list[int]:
    """The test views to render: all of them, or `cfg.test_views` evenly spread over them (the
    first and the last included)."""
    ids = list(dataset.test_ids)
    n = cfg.test_views
    if n is None or n >= len(ids):
        return ids
    return [ids[round(i * (len(ids) - 1) / max(n - 1, 1))] for i in range(n)]


def held_out_set(dataset: Dataset, views: list[int], downscale: float = 1.0) -> Dataset:
    """The views `views` of `dataset` as a dataset of their own (views 0, 1, ...), area-
    downscaled by `downscale` (data/downscale.py; 1: the training resolution, as they are)."""
    ids = list(views)
    sub = dataclasses.replace(
        dataset, images=dataset.images[ids], K=dataset.K[ids], c2w=dataset.c2w[ids],
        masks=None if dataset.masks is None else dataset.masks[ids], depth=None, ray_depth=None,
        normals=None, train_ids=list(range(len(ids))), test_ids=list(range(len(ids))),
    )  # fmt: skip
    return downscale_dataset(sub, downscale)


def render_view(
    model: SurfaceModel,
    dataset: Dataset,
    view: int,
    frame: Frame,
    state: StepState,
    chunk: int = 4096,
) -> np.ndarray:
    """One full-resolution image [H, W, 3] rendered in chunks of rays (deterministic samples)."""
    device = model.log_inv_s.device
    rays = view_rays(dataset, view, frame, device)
    out = torch.empty(len(rays), 3, device=device)
    gc = model.grad_cfg
    analytic = gc.mode == "analytic" and gc.analytic_impl == "autograd"
    for s in range(0, len(rays), chunk):
        sl = slice(s, s + chunk)
        # autograd-analytic normals need grad even here (forward jets do not); no graph kept
        with torch.set_grad_enabled(analytic):
            r = model.render(
                rays.origins[sl],
                rays.dirs[sl],
                rays.near[sl],
                rays.far[sl],
                state,
                None,
                None,
                False,
                create_graph=False,
            )
        out[sl] = r.rgb.detach()
    h, w = dataset.hw
    return out.reshape(h, w, 3).clamp(0, 1).cpu().numpy()


def render_views(
    model: SurfaceModel,
    dataset: Dataset,
    views: list[int],
    frame: Frame,
    state: StepState,
    chunk: int = 4096,
    progress: bool = False,
) -> np.ndarray:
    """Renders of several views [V, H, W, 3]; `progress`: a bar over the views."""
    h, w = dataset.hw
    if not views:
        return np.zeros((0, h, w, 3), np.float32)
    bar = tqdm(views, desc=f"render {len(views)} held-out views at {w}x{h}", disable=not progress)
    return np.stack([render_view(model, dataset, v, frame, state, chunk) for v in bar])
