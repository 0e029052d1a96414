"""The visual hull by space carving: the voxels of the bbox whose centre projects into every
training view's mask (or outside the image) are inside; marching cubes makes the surface."""

from __future__ import annotations

import numpy as np
import trimesh

from data import Dataset

__all__ = ["visual_hull"]


def _inside_all_masks(ds: Dataset, centres: np.ndarray) -> np.ndarray:
    """[M] bool: the points that no training view's mask carves away (a view that does not see
    a point leaves it)."""
    h, w = ds.hw
    keep = np.ones(len(centres), dtype=bool)
    for i in ds.train_ids:
        w2c = np.linalg.inv(ds.c2w[i])
        cam = centres @ w2c[:3, :3].T + w2c[:3, 3]
        z = cam[:, 2]
        front = z > 1e-9
        uv = (cam @ ds.K[i].T)[:, :2] / np.where(front, z, 1.0)[:, None]
        u, v = np.floor(uv[:, 0]).astype(np.int64), np.floor(uv[:, 1]).astype(np.int64)
        seen = front & (u >= 0) & (u < w) & (v >= 0) & (v < h)
        carved = np.zeros_like(keep)
        carved[seen] = ~ds.masks[i][v[seen], u[seen]]
        keep &= ~carved
    return keep


def visual_hull(ds: Dataset, resolution: int = 128) -> trimesh.Trimesh:
    """The hull of the training masks over the bbox, `resolution` voxels on its longest side."""
    from skimage.measure import marching_cubes

    if ds.masks is None:
        raise ValueError(f"dataset {ds.name!r} has no masks: the visual hull needs them")
    lo, hi = np.asarray(ds.bbox, dtype=np.float64)
    step = float((hi - lo).max()) / resolution
    counts = np.maximum(np.ceil((hi - lo) / step).astype(int), 2)
    axes = [lo[d] + (np.arange(counts[d]) + 0.5) * step for d in range(3)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    occ = _inside_all_masks(ds, grid).reshape(counts).astype(np.float32)
    # a zero border, so the surface closes where the hull touches the bbox
    occ = np.pad(occ, 1)
    if not 0 < occ.max():
        raise ValueError("the masks carve every voxel away: nothing is inside all of them")
    verts, faces, _, _ = marching_cubes(occ, level=0.5, spacing=(step, step, step))
    verts += lo - 0.5 * step  # padded index j is the voxel centred at lo + (j - 1/2) step
    return trimesh.Trimesh(verts, faces[:, ::-1], process=False)
