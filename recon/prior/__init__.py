"""MegaSurf's geometric prior (Sec. 3.2): SfM points -> a lightweight PatchMatch MVS -> per-view
depth with a high-confidence mask. The proposal network and the two-stage training that use it
are not built yet (docs/recon.md, "MegaSurf prior")."""

from recon.prior.mvs import MVSPrior, mvs_prior, prior_stats
from recon.prior.patchmatch import MVSConfig
from recon.prior.sfm import SparsePoints, triangulate

__all__ = ["MVSConfig", "MVSPrior", "SparsePoints", "mvs_prior", "prior_stats", "triangulate"]
