"""Mesh extraction: the SDF on a grid over the MLP box [-1, 1]^3, marching cubes, world units.

The grid is evaluated sparsely by default: the SDF is first sampled at the corners of blocks of
`block` cells, and only blocks whose corners come within one block diagonal of the surface (with a
2x margin for an SDF whose gradient norm is not exactly 1) are evaluated at full resolution; the
others are filled with their corners' mean, which has the sign of the whole block. Marching cubes
(scikit-image, Lewiner) then runs on the full grid, so the mesh equals the dense one wherever the
SDF is a distance to within the margin.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import torch
import trimesh
from skimage.measure import marching_cubes
from torch import Tensor

from recon.fields import Frame

__all__ = ["grid_points", "dense_sdf_grid", "sparse_sdf_grid", "extract_mesh", "largest_component"]

SDFFn = Callable[[Tensor], Tensor]


def grid_points(res: int, device: torch.device | str = "cpu") -> Tensor:
    """The res^3 vertices of a grid over [-1, 1]^3, x-major: [i, j, k] is (x_i, y_j, z_k)."""
    lin = torch.linspace(-1.0, 1.0, res, device=device)
    return torch.stack(torch.meshgrid(lin, lin, lin, indexing="ij"), dim=-1).reshape(-1, 3)


@torch.no_grad()
def _eval(fn: SDFFn, pts: Tensor, chunk: int) -> Tensor:
    if pts.shape[0] == 0:
        return pts.new_zeros(0)
    return torch.cat([fn(p) for p in pts.split(chunk)])


def dense_sdf_grid(fn: SDFFn, res: int, chunk: int = 65536, device: str = "cpu") -> np.ndarray:
    """SDF at every vertex of a res^3 grid over [-1, 1]^3. Returns float32 [res, res, res]."""
    vals = _eval(fn, grid_points(res, device), chunk)
    return vals.reshape(res, res, res).float().cpu().numpy()


@torch.no_grad()
def sparse_sdf_grid(
    fn: SDFFn, res: int, block: int = 8, chunk: int = 65536, device: str = "cpu"
) -> np.ndarray:
    """The same grid as `dense_sdf_grid`, evaluated only in blocks near the zero level set."""
    h = 2.0 / (res - 1)
    nb = -(-(res - 1) // block)  # blocks per axis
    corner_idx = np.minimum(np.arange(nb + 1) * block, res - 1)
    lin = torch.linspace(-1.0, 1.0, res, device=device)
    c = lin[torch.as_tensor(corner_idx, device=device)]
    cpts = torch.stack(torch.meshgrid(c, c, c, indexing="ij"), dim=-1).reshape(-1, 3)
    cv = _eval(fn, cpts, chunk).reshape(nb + 1, nb + 1, nb + 1).float().cpu().numpy()
    # the 8 corner values of every block: [nb, nb, nb, 8]
    corners = np.stack(
        [cv[a : a + nb, b : b + nb, d : d + nb] for a in (0, 1) for b in (0, 1) for d in (0, 1)],
        axis=-1,
    )
    near = (np.abs(corners).min(-1) < 2.0 * np.sqrt(3.0) * block * h) | (
        (corners.min(-1) < 0) & (corners.max(-1) > 0)
    )
    owner = np.minimum(np.arange(res) // block, nb - 1)  # the block a vertex is filled from
    vol = corners.mean(-1).astype(np.float32)[np.ix_(owner, owner, owner)]  # [res, res, res]
    active = np.argwhere(near)
    for part in np.array_split(active, max(1, len(active) * (block + 1) ** 3 // (8 * chunk))):
        _fill_blocks(fn, vol, part, block, res, lin, chunk)
    return vol


def _fill_blocks(
    fn: SDFFn, vol: np.ndarray, blocks: np.ndarray, block: int, res: int, lin: Tensor, chunk: int
) -> None:
    """Evaluate every vertex of the given blocks [B, 3] at full resolution into vol."""
    if len(blocks) == 0:
        return
    local = np.stack(np.meshgrid(*(np.arange(block + 1),) * 3, indexing="ij"), -1).reshape(-1, 3)
    # vertices past the last one (a partial last block) clamp to it: evaluated twice, harmless
    where = np.minimum(blocks[:, None, :] * block + local[None], res - 1).reshape(-1, 3)
    pts = lin[torch.as_tensor(where, device=lin.device)]  # [P, 3]
    vals = _eval(fn, pts, chunk).float().cpu().numpy()
    vol[where[:, 0], where[:, 1], where[:, 2]] = vals


def largest_component(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """The connected component with the most faces."""
    parts = mesh.split(only_watertight=False)
    if len(parts) <= 1:
        return mesh
    return max(parts, key=lambda m: len(m.faces))


def extract_mesh(
    fn: SDFFn,
    frame: Frame,
    resolution: int = 256,
    keep_largest: bool = True,
    chunk: int = 65536,
    device: str = "cpu",
    sparse: bool = True,
) -> trimesh.Trimesh:
    """Marching cubes of the zero level set of fn over the MLP box, vertices in world units.

    Raises ValueError when the SDF has no zero crossing in the box (no surface to extract).
    """
    grid_fn = sparse_sdf_grid if sparse else dense_sdf_grid
    vol = grid_fn(fn, resolution, chunk=chunk, device=device)
    if not np.all(np.isfinite(vol)):
        raise ValueError("the SDF grid contains NaN or inf: the model has diverged")
    if not (vol.min() < 0 < vol.max()):
        raise ValueError(
            f"the SDF has no zero crossing in the box (range {vol.min():.3g}..{vol.max():.3g})"
        )
    h = 2.0 / (resolution - 1)
    verts, faces, _, _ = marching_cubes(vol, 0.0, spacing=(h, h, h), allow_degenerate=False)
    verts_world = frame.to_world(torch.from_numpy(verts - 1.0).double()).numpy()
    mesh = trimesh.Trimesh(verts_world, faces, process=False)
    return largest_component(mesh) if keep_largest else mesh
