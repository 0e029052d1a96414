"""Point-set filters used by the protocols: DTU thinning, observation mask, ground plane, TnT crop
and voxel down-sampling. Each returns a boolean mask or index array so normals follow the points.

`SceneObs` is the synthetic scenes' counterpart of DTU's ObsMask (built by synthetic.visibility):
the protocol `synthetic-obs` turns it into an `ObsMask` and culls with `obs_mask_filter`, the
same code as DTU's.
"""

from __future__ import annotations

from pathlib import Path
from typing import NamedTuple

import numpy as np
from scipy.spatial import cKDTree

__all__ = [
    "ObsMask",
    "SceneObs",
    "thin_radius",
    "obs_mask_filter",
    "above_plane",
    "crop_box",
    "voxel_downsample",
    "load_obs_mask",
    "load_plane",
]


class ObsMask(NamedTuple):
    """DTU observation mask: a boolean voxel grid, its bounding box and its voxel size (mm)."""

    mask: np.ndarray  # [X, Y, Z] bool
    bb: np.ndarray  # [2, 3] (min corner, max corner)
    res: float


class SceneObs(NamedTuple):
    """What the training cameras of a synthetic scene saw (docs/metrics.md, `synthetic-obs`).

    counts[i, j, l] is the number of training cameras that observe the voxel centre
    bb[0] + (i, j, l)·res (in front of the first surface along the camera's ray, or at most
    `margin` behind it, and inside the image); gt_counts[m] is the number of training cameras
    that see GT point m unoccluded. `obs_mask(k)` is the DTU-style ObsMask of the voxels seen
    by at least k cameras (grid index round((p − bb[0]) / res), as DTU's).
    """

    counts: np.ndarray  # [X, Y, Z] uint16
    bb: np.ndarray  # [2, 3]: the centres of the first and the last voxel
    res: float  # voxel size, scene units
    margin: float  # how far behind the first surface a voxel still counts as observed
    gt_counts: np.ndarray  # [M] uint16, one per GT point of the evaluation
    key: str = ""  # the cache key it was built under (provenance)

    def obs_mask(self, k: int) -> ObsMask:
        return ObsMask(self.counts >= k, np.asarray(self.bb, dtype=np.float64), float(self.res))


def thin_radius(points: np.ndarray, radius: float) -> np.ndarray:
    """Greedy radius thinning in the given order; returns the kept indices (ascending).

    Point i is kept iff no earlier kept point lies within ‖p_i − p_j‖ ≤ radius. This is what the
    DTU Python port's loop over `radius_neighbors` does (sklearn counts a distance equal to the
    radius as a neighbour); the official tool shuffles the points first, the protocol does that
    with a seed. Example: x = 0, 0.15, 0.3, 0.45, 0.6 with radius 0.2 keeps 0, 0.3, 0.6.
    """
    if not radius > 0:
        raise ValueError(f"thin_radius: radius must be > 0, got {radius}")
    n = len(points)
    if n == 0:
        return np.zeros(0, dtype=np.int64)
    pairs = cKDTree(points).query_pairs(radius, output_type="ndarray")  # [P, 2], i < j
    keep = np.ones(n, dtype=bool)
    if len(pairs) == 0:
        return np.arange(n)
    pairs = pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]
    firsts, starts = np.unique(pairs[:, 0], return_index=True)
    ends = np.append(starts[1:], len(pairs))
    later = pairs[:, 1]
    # Sequential by nature (a point's fate depends on earlier decisions); only points that have
    # a later neighbour are visited.
    for i, s, e in zip(firsts.tolist(), starts.tolist(), ends.tolist()):
        if keep[i]:
            keep[later[s:e]] = False
    return np.flatnonzero(keep)


def obs_mask_filter(
    points: np.ndarray, obs: ObsMask, patch: float = 60.0
) -> tuple[np.ndarray, np.ndarray]:
    """DTU's culling: (in_box [N] bool, in_obs [N] bool), in_obs ⊆ in_box.

    in_box: BB_min − patch ≤ p < BB_max + 2·patch on every axis (the official, asymmetric
    −60/+120 mm prefilter). in_obs: in_box and ObsMask[round((p − BB_min) / Res)] is set, for
    grid indices inside the mask (np.around, half to even, as the Python port).
    """
    bb = np.asarray(obs.bb, dtype=np.float32).astype(np.float64)  # the port casts BB to float32
    in_box = np.all((points >= bb[0] - patch) & (points < bb[1] + 2 * patch), axis=-1)
    grid = np.around((points - bb[0]) / obs.res).astype(np.int64)  # [N, 3]
    shape = np.asarray(obs.mask.shape)
    in_grid = in_box & np.all((grid >= 0) & (grid < shape), axis=-1)
    in_obs = np.zeros(len(points), dtype=bool)
    g = grid[in_grid]
    in_obs[in_grid] = obs.mask[g[:, 0], g[:, 1], g[:, 2]].astype(bool)
    return in_box, in_obs


def above_plane(points: np.ndarray, plane: np.ndarray) -> np.ndarray:
    """DTU's ground-plane filter for completeness: P · [x, y, z, 1] > 0 (strictly)."""
    plane = np.asarray(plane, dtype=np.float64).reshape(4)
    return points @ plane[:3] + plane[3] > 0


def crop_box(points: np.ndarray, box: np.ndarray) -> np.ndarray:
    """Axis-aligned crop, bounds included (open3d's AxisAlignedBoundingBox semantics): [N] bool."""
    box = np.asarray(box, dtype=np.float64).reshape(2, 3)
    return np.all((points >= box[0]) & (points <= box[1]), axis=-1)


def voxel_downsample(
    points: np.ndarray, normals: np.ndarray | None, voxel: float
) -> tuple[np.ndarray, np.ndarray | None]:
    """open3d's `voxel_down_sample` (the Tanks and Temples evaluation's call): one averaged point
    per occupied voxel, normals averaged then renormalized. Voxels are anchored by open3d at the
    cloud's min bound − voxel/2.
    """
    import open3d as o3d  # imported here: open3d's import is slow and only TnT needs it

    if not voxel > 0:
        raise ValueError(f"voxel_downsample: voxel size must be > 0, got {voxel}")
    if len(points) == 0:
        return points, normals
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
    if normals is not None:
        pcd.normals = o3d.utility.Vector3dVector(normals)
    down = pcd.voxel_down_sample(float(voxel))
    pts = np.asarray(down.points, dtype=np.float64)
    if normals is None:
        return pts, None
    nrm = np.asarray(down.normals, dtype=np.float64)
    length = np.linalg.norm(nrm, axis=-1, keepdims=True)
    return pts, nrm / np.where(length > 0, length, 1.0)


def _loadmat(path: Path, keys: tuple[str, ...]) -> dict:
    from scipy.io import loadmat

    if not path.is_file():
        raise FileNotFoundError(f"DTU file not found: {path}")
    data = loadmat(str(path))
    missing = [k for k in keys if k not in data]
    if missing:
        raise ValueError(f"{path}: missing variable(s) {missing}; expected the official DTU file")
    return data


def load_obs_mask(path: str | Path) -> ObsMask:
    """Read the official `ObsMask{scan}_10.mat` (variables ObsMask, BB, Res) or an .npz with the
    same keys."""
    path = Path(path)
    keys = ("ObsMask", "BB", "Res")
    if path.suffix == ".npz":
        if not path.is_file():
            raise FileNotFoundError(f"observation mask not found: {path}")
        data = dict(np.load(path))
        if any(k not in data for k in keys):
            raise ValueError(f"{path}: an observation-mask .npz needs the arrays {keys}")
    else:
        data = _loadmat(path, keys)
    res = float(np.asarray(data["Res"]).reshape(-1)[0])
    return ObsMask(np.asarray(data["ObsMask"]).astype(bool), np.asarray(data["BB"]), res)


def load_plane(path: str | Path) -> np.ndarray:
    """Read the official `Plane{scan}.mat` (variable P, 4 coefficients)."""
    return np.asarray(_loadmat(Path(path), ("P",))["P"], dtype=np.float64).reshape(4)
