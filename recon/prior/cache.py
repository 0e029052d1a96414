"""The MVS prior of a dataset, built once and cached on disk.

Key: the training images (bytes), intrinsics, poses and view ids, the MVS settings and
PRIOR_VERSION. Cache: `$SURFBENCH_CACHE/prior/<key>.npz` (default ~/.cache/surfbench; data.cache:
parallel runs of one scene build it once). The seconds it took to build are stored with it, so a
run that reads the cache still reports what the prior cost (metrics.json cost.prior_s).
"""

from __future__ import annotations

import hashlib
import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from data.cache import cache_root, cached_arrays
from data.dataset import Dataset
from recon.prior.mvs import MVSPrior, consistency_filter, mvs_prior
from recon.prior.patchmatch import KERNEL_REVISION, MVSConfig, uses_kernel
from recon.prior.sfm import triangulate
from schema import identity_dict

__all__ = [
    "PRIOR_VERSION",
    "prior_cache_dir",
    "prior_key",
    "prior_record",
    "load_or_build_prior",
    "mvs_config",
]

# bump when the prior's construction changes: old entries are then ignored. 2: the SfM is
# seeded and single-threaded (deterministic); version-1 priors came from a random SfM
PRIOR_VERSION = 2


def mvs_config(prior: Any) -> MVSConfig:
    """The MVSConfig of a run's `prior` config section (recon.config.PriorConfig)."""
    return MVSConfig(
        patch=prior.mvs_patch,
        dilation=prior.mvs_dilation,
        sigma_color=prior.mvs_sigma_color,
        distinct_range=prior.mvs_distinct_range,
        method=prior.mvs_method,
    )


def prior_cache_dir() -> Path:
    return cache_root() / "prior"


def prior_key(ds: Dataset, cfg: MVSConfig, views: list[int]) -> str:
    h = hashlib.sha1()
    train = list(ds.train_ids)
    images = ds.images[train]  # their own bytes: uint8 read from disk, float32 rendered
    h.update(np.ascontiguousarray(images, dtype=images.dtype).tobytes())
    h.update(np.ascontiguousarray(ds.K[train], dtype=np.float64).tobytes())
    h.update(np.ascontiguousarray(ds.c2w[train], dtype=np.float64).tobytes())
    meta = {
        "version": PRIOR_VERSION,
        "train": train,
        "views": list(views),
        # MVSConfig fields added later are Neutral at the value that reproduces the prior from
        # before them: left out there, so that the priors already cached stay valid
        "mvs": identity_dict(cfg),
        "bbox": np.asarray(ds.bbox, dtype=np.float64).tolist(),
    }
    if uses_kernel():  # the compiled cost sums in another order than the torch one
        meta["impl"] = f"compiled-{KERNEL_REVISION}"
    h.update(json.dumps(meta, sort_keys=True).encode())
    return h.hexdigest()[:20]


def prior_record(ds: Dataset, cfg: MVSConfig, view_every: int = 1) -> dict[str, Any]:
    """metrics.json `prior`: what a run's prior is (the code's PRIOR_VERSION and the cache key,
    which hashes the dataset's views, the MVS settings and the bbox), so that two runs on
    different priors never look alike."""
    views = list(ds.train_ids)[:: max(1, view_every)]
    return {
        "version": PRIOR_VERSION,
        "cache_key": prior_key(ds, cfg, views),
        "views": len(views),
        "impl": f"compiled-{KERNEL_REVISION}" if uses_kernel() else "torch",
    }


def load_or_build_prior(
    ds: Dataset,
    cfg: MVSConfig | None = None,
    view_every: int = 1,
    min_consistent: int = 0,
    use_cache: bool = True,
    progress: bool = False,
    key: str | None = None,
    report: Callable[[str], None] | None = None,
) -> tuple[MVSPrior, float]:
    """The prior on every `view_every`-th training view, and the seconds its construction took
    (SfM + MVS, measured when it was built). The cache holds the unfiltered prior;
    `min_consistent` > 0 applies `consistency_filter` after reading it. `progress`: bars over
    the SfM's steps and the MVS views while it is built. `key`: `prior_record`'s cache key of
    these arguments, when the caller has it (the key hashes every training image). `report`:
    mvs_prior's line per view while it is built."""
    cfg = cfg or MVSConfig()
    views = list(ds.train_ids)[:: max(1, view_every)]
    path = prior_cache_dir() / f"{key or prior_key(ds, cfg, views)}.npz"
    z = cached_arrays(
        path, lambda: _arrays(_build(ds, cfg, views, progress, report)), use_cache, compressed=True
    )
    prior = MVSPrior(
        views=[int(v) for v in z["views"]],
        depth=z["depth"],
        normal=z["normal"],
        cost=z["cost"],
        mask=z["mask"],
        accuracy=float(z["accuracy"]),
        info=json.loads(str(z["info"])),
    )
    if min_consistent > 0:
        consistency_filter(prior, ds, min_consistent)
    return prior, float(prior.info["build_s"])


def _build(
    ds: Dataset,
    cfg: MVSConfig,
    views: list[int],
    progress: bool = False,
    report: Callable[[str], None] | None = None,
) -> MVSPrior:
    t0 = time.perf_counter()
    # the heavy baseline starts from random planes: it needs no SfM points
    points = np.zeros((0, 3))
    if cfg.method == "light":
        points = triangulate(ds, progress=progress).filtered().xyz
    if report is not None:
        report(f"SfM: {len(points)} points in {time.perf_counter() - t0:.1f} s")
    prior = mvs_prior(ds, points, cfg, views=views, progress=progress, report=report)
    prior.info.update(build_s=time.perf_counter() - t0, sfm_points=len(points))
    return prior


def _arrays(prior: MVSPrior) -> dict[str, np.ndarray]:
    return dict(
        views=np.array(prior.views),
        depth=prior.depth,
        normal=prior.normal,
        cost=prior.cost,
        mask=prior.mask,
        accuracy=np.array(prior.accuracy),
        info=np.array(json.dumps(prior.info, default=int)),
    )
