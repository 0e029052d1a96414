"""MegaSurf's geometric prior (Sec. 3.2): SfM points -> a lightweight PatchMatch MVS -> per-view
depth with a high-confidence mask, cached on disk (recon/prior/cache.py). recon/proposal.py and
the two stages of recon/train.py use it (config section `prior`)."""

from recon.prior.cache import load_or_build_prior, mvs_config, prior_record
from recon.prior.mvs import MVSPrior, mvs_prior, prior_stats
from recon.prior.patchmatch import MVSConfig
from recon.prior.sfm import SparsePoints, triangulate

__all__ = [
    "MVSConfig",
    "MVSPrior",
    "SparsePoints",
    "load_or_build_prior",
    "prior_record",
    "mvs_config",
    "mvs_prior",
    "prior_stats",
    "triangulate",
]
