"""The MVS prior of a whole dataset (SfM points -> lightweight PatchMatch per training view); its
accuracy against the exact depth of a synthetic scene is measured by eval.depth_maps
(`prior_stats` hands it the prior's arrays).

    sparse = triangulate(ds).filtered()
    prior = mvs_prior(ds, sparse.xyz)
    stats = prior_stats(prior, ds)       # needs ds.depth (synthetic scenes)
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import torch
from tqdm import tqdm

from data.dataset import Dataset
from eval.depth_maps import confident_coverage, depth_accuracy
from recon.prior.fullpm import full_patchmatch_view
from recon.prior.patchmatch import MVSConfig, ViewDepth, make_views, propagate_view, select_sources

__all__ = [
    "MVSPrior",
    "consistency_filter",
    "mvs_prior",
    "prior_points",
    "prior_stats",
    "prior_coverage",
]


@dataclass
class MVSPrior:
    """Per training view: z-depth, world normals and the high-confidence mask."""

    views: list[int]  # dataset view ids, in the order of the arrays
    depth: np.ndarray  # [V, H, W] float32 z-depth (world units), nan outside mask
    normal: np.ndarray  # [V, H, W, 3] float32
    cost: np.ndarray  # [V, H, W] float32
    mask: np.ndarray  # [V, H, W] bool
    accuracy: float  # world units: the agreement threshold the propagation used
    info: dict = field(default_factory=dict)  # seeds, rounds, sources per view, seconds

    def ray_depth(self, ds: Dataset) -> np.ndarray:
        """Distance along the unit pixel rays [V, H, W] (what a volume renderer's t is)."""
        h, w = self.depth.shape[1:]
        v, u = np.meshgrid(np.arange(h) + 0.5, np.arange(w) + 0.5, indexing="ij")
        pix = np.stack([u, v, np.ones_like(u)], axis=-1)  # [H, W, 3]
        out = np.empty_like(self.depth)
        for j, i in enumerate(self.views):
            q = pix @ np.linalg.inv(ds.K[i]).T  # z = 1 rays
            out[j] = self.depth[j] * np.linalg.norm(q, axis=-1)
        return out


def mvs_prior(
    ds: Dataset,
    points: np.ndarray,
    cfg: MVSConfig | None = None,
    views: list[int] | None = None,
    device: str | torch.device = "cpu",
    progress: bool = False,
    report: Callable[[str], None] | None = None,
) -> MVSPrior:
    """Run the MVS on every training view (or `views`), sources among the training views:
    MegaSurf's lightweight growth from `points` [P, 3] (the SfM points, world units), or with
    `cfg.method == "full"` the heavy PatchMatch baseline (which ignores them). Unfiltered:
    `consistency_filter` is a separate step (recon.prior.cache applies it after the cache).
    `progress`: a bar over the reference views; `report(line)`, where given, gets one line
    per view ("MVS prior (light): view 7/21, 2.1 s/view"), also where no terminal shows a bar
    (recon.train writes them to the run folder's prior.log)."""
    cfg = cfg or MVSConfig()
    if cfg.method not in ("light", "full"):
        raise ValueError(f"MVS method must be 'light' or 'full', got {cfg.method!r}")
    train = list(ds.train_ids)
    views = train if views is None else list(views)
    bbox = np.asarray(ds.bbox, dtype=np.float64)
    accuracy = cfg.accuracy * float((bbox[1] - bbox[0]).max())
    all_views = make_views(ds.float_images(), ds.K, ds.c2w, device)
    centres = ds.c2w[:, :3, 3]
    pts = torch.as_tensor(points, dtype=torch.float32, device=device).reshape(-1, 3)
    h, w = ds.hw
    depth = np.full((len(views), h, w), np.nan, np.float32)
    normal = np.full((len(views), h, w, 3), np.nan, np.float32)
    cost = np.full((len(views), h, w), np.nan, np.float32)
    mask = np.zeros((len(views), h, w), bool)
    info: dict = {"seeds": [], "rounds": [], "sources": [], "seconds": 0.0}
    t0 = time.perf_counter()
    bar = tqdm(views, desc=f"MVS prior ({cfg.method})", disable=not progress)
    for j, i in enumerate(bar):
        src_ids = select_sources(centres, i, train, bbox.mean(0), cfg)
        info["sources"].append(src_ids)
        if len(src_ids) < cfg.best_k:
            info["seeds"].append(0)
            info["rounds"].append(0)
            continue
        ref, srcs = all_views[i], [all_views[s] for s in src_ids]
        if cfg.method == "full":
            vd: ViewDepth = full_patchmatch_view(ref, srcs, bbox, cfg, seed=i)
        else:
            vd = propagate_view(ref, srcs, pts, accuracy, cfg, seed=i)
        depth[j], normal[j], cost[j], mask[j] = vd.depth, vd.normal, vd.cost, vd.mask
        info["seeds"].append(vd.seeds)
        info["rounds"].append(vd.rounds)
        if report is not None:
            per_view = (time.perf_counter() - t0) / (j + 1)
            report(f"MVS prior ({cfg.method}): view {j + 1}/{len(views)}, {per_view:.1f} s/view")
    info["seconds"] = time.perf_counter() - t0
    return MVSPrior(views, depth, normal, cost, mask, accuracy, info)


def _unproject(ds: Dataset, i: int, depth: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """World points [M, 3] of the masked pixels of view i at z-depth `depth` [H, W]."""
    v, u = np.nonzero(mask)
    pix = np.stack([u + 0.5, v + 0.5, np.ones_like(u, dtype=np.float64)], axis=-1)
    q = pix @ np.linalg.inv(ds.K[i]).T * depth[v, u][:, None]
    return q @ ds.c2w[i][:3, :3].T + ds.c2w[i][:3, 3]


def prior_points(prior: MVSPrior, ds: Dataset) -> np.ndarray:
    """The confident pixels of every view as world points [M, 3] (MegaSurf's Table 1 compares
    priors as such point clouds)."""
    pts = [_unproject(ds, i, prior.depth[j], prior.mask[j]) for j, i in enumerate(prior.views)]
    return np.concatenate(pts) if pts else np.zeros((0, 3))


def consistency_filter(prior: MVSPrior, ds: Dataset, min_views: int) -> None:
    """Keep, in place, the confident pixels whose 3D point lands, in at least `min_views` of the
    other views of the prior, on a confident pixel with the same z-depth (within accuracy).

    Not in MegaSurf (which skips depth fusion): without it the planes grow 3-4 px past the
    silhouettes into the sky (a patch that straddles an edge matches on its textured half)."""
    h, w = prior.depth.shape[1:]
    index = {v: j for j, v in enumerate(prior.views)}
    keep = np.zeros_like(prior.mask)
    for j, i in enumerate(prior.views):
        m = prior.mask[j]
        if not m.any():
            continue
        x = _unproject(ds, i, prior.depth[j], m)
        count = np.zeros(len(x), np.int64)
        others = prior.info.get("sources", [[]] * len(prior.views))[j] or prior.views
        for k in others:
            if k == i or k not in index:
                continue
            kk = index[k]
            w2c = np.linalg.inv(ds.c2w[k])
            xc = x @ w2c[:3, :3].T + w2c[:3, 3]
            z = xc[:, 2]
            uvw = xc @ ds.K[k].T
            with np.errstate(divide="ignore", invalid="ignore"):
                u = np.floor(uvw[:, 0] / z).astype(np.int64, copy=False)
                v = np.floor(uvw[:, 1] / z).astype(np.int64, copy=False)
            ok = (z > 0) & (u >= 0) & (u < w) & (v >= 0) & (v < h)
            dk = np.full(len(x), np.nan)
            dk[ok] = np.where(prior.mask[kk][v[ok], u[ok]], prior.depth[kk][v[ok], u[ok]], np.nan)
            count += np.abs(dk - z) < prior.accuracy
        vv, uu = np.nonzero(m)
        keep[j][vv, uu] = count >= min_views
    drop = prior.mask & ~keep
    prior.depth[drop] = np.nan
    prior.normal[drop] = np.nan
    prior.cost[drop] = np.nan
    prior.mask &= keep
    prior.info["dropped_inconsistent"] = int(drop.sum())


def prior_stats(prior: MVSPrior, ds: Dataset, taus: tuple[float, ...] = (0.01, 0.02)) -> dict:
    """The prior against the exact z-depth of a synthetic scene (eval.depth_maps.depth_accuracy:
    coverage of the foreground, abs error median and mean, the share within each tau), per part
    when ds.scene is set, with the number of views and the seconds it took."""
    if ds.depth is None:
        raise ValueError(f"dataset {ds.name!r} has no exact depth: prior_stats needs one")
    gt = ds.depth[prior.views]
    fg = np.isfinite(gt)
    labels, names = _pixel_parts(prior, ds, gt, fg) if ds.scene is not None else (None, ())
    figures = depth_accuracy(prior.depth, prior.mask, gt, fg, taus, labels, names)
    parts = figures.pop("parts", None)
    out = {"views": len(prior.views), **figures, "seconds": prior.info.get("seconds")}
    if parts is not None:
        out["parts"] = parts
    return out


def prior_coverage(prior: MVSPrior, ds: Dataset) -> dict:
    """The prior of a capture without exact depth (eval.depth_maps.confident_coverage: the share
    of confident pixels over all pixels and over the masks), with the views and the seconds."""
    masks = None if ds.masks is None else ds.masks[prior.views]
    figures = confident_coverage(prior.mask, masks)
    return {"views": len(prior.views), **figures, "seconds": prior.info.get("seconds")}


def _pixel_parts(prior: MVSPrior, ds: Dataset, gt: np.ndarray, fg: np.ndarray) -> tuple:
    """The part of each foreground pixel [V, H, W] (-1 elsewhere): that of the exact surface point
    it sees (synthetic.parts), and the part names the labels index."""
    from synthetic.parts import part_names, surface_labels

    pts = [_unproject(ds, i, gt[j], fg[j]) for j, i in enumerate(prior.views)]
    labels = np.full(gt.shape, -1, np.int64)
    labels[fg] = surface_labels(ds.scene, np.concatenate(pts))
    return labels, part_names(ds.scene)
