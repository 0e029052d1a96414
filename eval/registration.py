"""Tanks and Temples' registration refinement (python_toolbox/evaluation run.py), with open3d.

The official tool first aligns the reconstruction by its camera trajectory, then refines the
alignment in three ICP stages, each point-to-point *with scale*
(`TransformationEstimationPointToPoint(True)`), on the cropped clouds, starting from the previous
stage's transform:

1. both clouds voxel-down-sampled at τ, correspondence threshold 80 τ, at most 20 iterations;
2. voxel τ/2, threshold 20 τ, 20 iterations;
3. the clouds as they are (uniformly down-sampled only beyond 4,000,000 points), threshold 2 τ.

The trajectory step needs the capture's camera logs and is not reproduced: `refine_icp` starts
from the identity, so the prediction must be roughly aligned already (within ~80 τ).

Convergence: run.py passes `ICPConvergenceCriteria(1e-6, max_itr)` with max_itr = 20, which
positionally is relative_fitness = 1e-6 and relative_rmse = 20 (max_iteration keeps open3d's
default 30). open3d stops when both changes are below their bounds, so each stage stops as soon
as the fitness stops changing; with stage 1's threshold of 80 τ every point has a
correspondence from the first iteration on, so the stage stops almost at once.
`official=True` reproduces that call; the default passes what the code evidently means,
relative_fitness = relative_rmse = 1e-6 and max_iteration = 20 (`refine=icp` against
`refine=icp-official` in the tnt protocol).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from eval import filters

__all__ = ["IcpResult", "refine_icp", "STAGES", "MAX_POINTS"]

# (voxel size / τ or None for the uniform stage, correspondence threshold / τ)
STAGES = ((1.0, 80.0), (0.5, 20.0), (None, 2.0))
MAX_POINTS = 4_000_000  # run.py's MAX_POINT_NUMBER for the uniform stage
CRITERIA = {"relative_fitness": 1e-6, "relative_rmse": 1e-6, "max_iteration": 20}
CRITERIA_OFFICIAL = (1e-6, 20)  # positionally, as run.py passes them (module docstring)


class IcpResult(NamedTuple):
    """The transform that maps the prediction onto the GT, and the last stage's fit."""

    transform: np.ndarray  # [4, 4]: p' = T[:3, :3] p + T[:3, 3] (T[:3, :3] = s·R)
    fitness: float  # share of source points with a correspondence within the threshold
    inlier_rmse: float  # RMSE of those correspondences

    def record(self) -> dict:
        return {
            "transform": self.transform.tolist(),
            "fitness": float(self.fitness),
            "inlier_rmse": float(self.inlier_rmse),
            "scale": float(np.cbrt(np.linalg.det(self.transform[:3, :3]))),
        }

    def apply(
        self, points: np.ndarray, normals: np.ndarray | None
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """Points [N, 3] moved by the transform; normals [N, 3] rotated (and renormalised)."""
        a, t = self.transform[:3, :3], self.transform[:3, 3]
        moved = points @ a.T + t
        if normals is None:
            return moved, None
        n = normals @ a.T
        length = np.linalg.norm(n, axis=-1, keepdims=True)
        return moved, n / np.where(length > 0, length, 1.0)


def _cloud(points: np.ndarray, crop: np.ndarray | None, voxel: float | None):
    import open3d as o3d

    if crop is not None:
        points = points[filters.crop_box(points, crop)]
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
    if voxel is not None:
        return pcd.voxel_down_sample(voxel)
    if len(points) > MAX_POINTS:
        return pcd.uniform_down_sample(int(round(len(points) / MAX_POINTS)))
    return pcd


def refine_icp(
    pred: np.ndarray,
    gt: np.ndarray,
    tau: float,
    crop: np.ndarray | None = None,
    official: bool = False,
) -> IcpResult | None:
    """run.py's three ICP stages from the identity: pred [N, 3] onto gt [M, 3] at threshold τ.

    Each stage crops and down-samples the *moved* prediction and the GT, as
    `registration_vol_ds` / `registration_unif` do, and composes its transform with the
    previous one. None when a side has no point left in the crop box (nothing to register).
    """
    import open3d as o3d

    reg = o3d.pipelines.registration
    total = np.eye(4)
    result = None
    for voxel_over_tau, threshold_over_tau in STAGES:
        voxel = None if voxel_over_tau is None else voxel_over_tau * tau
        moved = pred @ total[:3, :3].T + total[:3, 3]
        source, target = _cloud(moved, crop, voxel), _cloud(gt, crop, voxel)
        if len(source.points) == 0 or len(target.points) == 0:
            return None
        result = reg.registration_icp(
            source,
            target,
            threshold_over_tau * tau,
            np.eye(4),
            reg.TransformationEstimationPointToPoint(True),
            _criteria(reg, official),
        )
        total = np.asarray(result.transformation) @ total
    return IcpResult(total, float(result.fitness), float(result.inlier_rmse))


def _criteria(reg, official: bool):
    if official:
        return reg.ICPConvergenceCriteria(*CRITERIA_OFFICIAL)
    return reg.ICPConvergenceCriteria(**CRITERIA)
