"""Classical surface reconstruction baselines, run as command methods of a matrix
(docs/methods.md): a dataset folder in, a mesh out, from well-kept libraries.

    python -m classical tsdf    --data DIR --out DIR [--mvs light|full]  # depths + TSDF fusion
    python -m classical poisson --data DIR --out DIR [--mvs light|full]  # points + screened Poisson
    python -m classical hull    --data DIR --out DIR                     # carving from the masks

The depths are the project's own PatchMatch (recon/prior: MegaSurf's light growth from the SfM
points, or the heavy baseline); the fusion and Poisson steps are open3d's, the hull's surface
scikit-image's marching cubes. Each writes mesh.ply and method.json (its own seconds) into
--out.
"""

from classical.fusion import poisson_mesh, tsdf_mesh
from classical.hull import visual_hull

__all__ = ["VERSION", "poisson_mesh", "tsdf_mesh", "visual_hull"]

# the `version` a matrix gives these methods (part of their run ids, docs/methods.md): raised
# whenever a change here moves a result
VERSION = "classical-1"
