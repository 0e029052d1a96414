"""MVS + fusion baselines: the project's PatchMatch depths (recon/prior) fused by open3d, into a
TSDF volume (marching cubes) or, as oriented points, by screened Poisson reconstruction."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

from data import Dataset

__all__ = ["FusionConfig", "mvs_depths", "poisson_mesh", "tsdf_mesh"]


@dataclass(frozen=True)
class FusionConfig:
    mvs: str = "light"  # the depths: "light" (MegaSurf's growth from SfM) or "full" (heavy PM)
    view_every: int = 2  # reference views: every n-th training view (as MegaSurf's prior)
    min_consistent: int = 0  # keep pixels that >= n other views agree with (0: all confident)
    voxels: int = 256  # TSDF voxels along the bbox's longest side
    trunc_voxels: float = 4.0  # TSDF truncation, in voxels
    poisson_depth: int = 9  # octree depth of the Poisson solve
    trim_quantile: float = 0.05  # Poisson: drop the vertices of the lowest density share


def mvs_depths(ds: Dataset, cfg: FusionConfig):
    """(the MVS prior of `ds`, the seconds its build took): recon.prior's SfM points, then the
    light or the full PatchMatch, consistency-filtered when cfg.min_consistent > 0. Cached as
    MegaSurf's prior is ($SURFBENCH_CACHE/prior, keyed by the images, cameras and settings), so
    the seeds of a deterministic baseline and the two fusions of one scene build it once; the
    seconds are those of the build, as MS runs report theirs (cost.prior_s)."""
    from recon.prior import MVSConfig, load_or_build_prior

    return load_or_build_prior(
        ds, MVSConfig(method=cfg.mvs), view_every=cfg.view_every, min_consistent=cfg.min_consistent
    )


def _crop(mesh: trimesh.Trimesh, bbox: np.ndarray) -> trimesh.Trimesh:
    """The faces whose vertices all lie in the bbox (the fusion can reach past it)."""
    lo, hi = np.asarray(bbox, dtype=np.float64)
    inside = ((mesh.vertices >= lo) & (mesh.vertices <= hi)).all(axis=1)
    keep = inside[mesh.faces].all(axis=1)
    out = trimesh.Trimesh(mesh.vertices, mesh.faces[keep], process=False)
    out.remove_unreferenced_vertices()
    return out


def tsdf_mesh(ds: Dataset, prior, cfg: FusionConfig) -> trimesh.Trimesh:
    """The prior's confident depths integrated into open3d's UniformTSDFVolume over the bbox
    (a cube of its longest side, colour from the images), its zero level set by marching cubes,
    cropped to the bbox. (open3d 0.20's ScalableTSDFVolume integrated nothing here.)"""
    import open3d as o3d

    lo, hi = np.asarray(ds.bbox, dtype=np.float64)
    side = float((hi - lo).max())
    voxel = side / cfg.voxels
    vol = o3d.pipelines.integration.UniformTSDFVolume(
        length=side,
        resolution=cfg.voxels,
        sdf_trunc=cfg.trunc_voxels * voxel,
        color_type=o3d.pipelines.integration.TSDFVolumeColorType.RGB8,
        origin=lo.reshape(3, 1),
    )
    h, w = ds.hw
    for j, i in enumerate(prior.views):
        depth = np.where(prior.mask[j], prior.depth[j], 0.0).astype(np.float32)
        colour = np.ascontiguousarray((np.clip(ds.image(i), 0, 1) * 255).astype(np.uint8))
        rgbd = o3d.geometry.RGBDImage.create_from_color_and_depth(
            o3d.geometry.Image(colour), o3d.geometry.Image(depth), depth_scale=1.0,
            depth_trunc=float(np.nanmax(depth)) + 1.0, convert_rgb_to_intensity=False,
        )  # fmt: skip
        K = ds.K[i]
        intr = o3d.camera.PinholeCameraIntrinsic(w, h, K[0, 0], K[1, 1], K[0, 2], K[1, 2])
        vol.integrate(rgbd, intr, np.linalg.inv(ds.c2w[i]))  # extrinsic: world to camera
    m = vol.extract_triangle_mesh()
    mesh = trimesh.Trimesh(np.asarray(m.vertices), np.asarray(m.triangles), process=False)
    return _crop(mesh, ds.bbox)


def poisson_mesh(ds: Dataset, prior, cfg: FusionConfig) -> trimesh.Trimesh:
    """The prior's confident pixels as points with their normals, open3d's screened Poisson
    reconstruction, the lowest-density vertices trimmed, cropped to the bbox."""
    import open3d as o3d

    from recon.prior.mvs import prior_points

    pts = prior_points(prior, ds)
    normals = np.concatenate([prior.normal[j][prior.mask[j]] for j in range(len(prior.views))])
    if len(pts) < 100:
        raise ValueError(f"the MVS prior has {len(pts)} confident points: too few for Poisson")
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts.astype(np.float64)))
    pcd.normals = o3d.utility.Vector3dVector(normals.astype(np.float64))
    m, dens = o3d.geometry.TriangleMesh.create_from_point_cloud_poisson(
        pcd, depth=cfg.poisson_depth
    )
    dens = np.asarray(dens)
    m.remove_vertices_by_mask(dens < np.quantile(dens, cfg.trim_quantile))
    mesh = trimesh.Trimesh(np.asarray(m.vertices), np.asarray(m.triangles), process=False)
    return _crop(mesh, ds.bbox)
