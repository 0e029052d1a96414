"""Doctored priors for synthetic scenes: what MegaSurf's second stage would reach with a better
MVS. Each oracle keeps the views of a real prior and replaces its depth and/or mask using the
exact z-depth of the scene, so that coverage and accuracy can be separated:

    exact         the exact depth on every foreground pixel (a perfect, complete MVS)
    exact_on_mvs  the exact depth on the MVS's own confident pixels (perfect accuracy, the MVS's
                  coverage)
    mvs_within    the MVS depth, only on the confident pixels within `tol` of the truth (the
                  MVS's accurate part, nothing else)

`python -m bench prior_oracle` trains MS with each of them (docs/findings.md, "The ceiling of MS:
an exact prior").
"""

from __future__ import annotations

import numpy as np

from data.dataset import Dataset
from recon.prior.mvs import MVSPrior

ORACLES = ("exact", "exact_on_mvs", "mvs_within")

__all__ = ["ORACLES", "oracle_prior"]


def oracle_prior(prior: MVSPrior, ds: Dataset, mode: str, tol: float = 0.02) -> MVSPrior:
    """A new MVSPrior on prior.views whose depth/mask are doctored by `mode` (see module doc);
    `tol` (world units) is mvs_within's threshold. Normals and costs are kept where the mask
    keeps a pixel (training reads only depth and mask)."""
    if mode not in ORACLES:
        raise ValueError(f"unknown oracle {mode!r}; choose one of {', '.join(ORACLES)}")
    if ds.depth is None:
        raise ValueError(f"dataset {ds.name!r} has no exact depth: an oracle prior needs one")
    gt = ds.depth[prior.views].astype(np.float32)
    fg = np.isfinite(gt)
    if mode == "exact":
        depth, mask = gt, fg
    elif mode == "exact_on_mvs":
        depth, mask = gt, fg & prior.mask
    else:
        with np.errstate(invalid="ignore"):
            close = np.abs(prior.depth - gt) < tol  # nan or inf on either side: False
        depth, mask = prior.depth, prior.mask & fg & close
    info = {**prior.info, "oracle": mode, "oracle_tol": tol if mode == "mvs_within" else None}
    return MVSPrior(
        views=list(prior.views),
        depth=np.where(mask, depth, np.nan).astype(np.float32),
        normal=np.where(mask[..., None], prior.normal, np.nan).astype(np.float32),
        cost=np.where(mask, prior.cost, np.nan).astype(np.float32),
        mask=mask,
        accuracy=prior.accuracy,
        info=info,
    )
