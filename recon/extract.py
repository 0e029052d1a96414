"""Mesh extraction: the SDF on a grid over the MLP box [-1, 1]^3, marching cubes, world units.

The grid is evaluated sparsely by default, coarse to fine: the SDF is first sampled at the corners
of blocks of `block` cells; blocks whose corners come within one block diagonal of the surface
(with a 2x margin for an SDF whose gradient norm is not exactly 1) are sampled again at the
corners of sub-blocks of `sub` cells, and only the near sub-blocks are evaluated at every vertex.
Everything else is filled with the mean of its block's corners, which has the sign of the whole
block. Marching cubes (scikit-image, Lewiner) then runs on the full grid, so the mesh equals the
dense one wherever the SDF is a distance to within the margin.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import torch
import trimesh
from skimage.measure import marching_cubes
from torch import Tensor
from tqdm import tqdm

from recon.fields import Frame

__all__ = [
    "NoSurface",
    "grid_points",
    "dense_sdf_grid",
    "sparse_sdf_grid",
    "extract_mesh",
    "inside_sphere",
    "largest_component",
]

SDFFn = Callable[[Tensor], Tensor]


class NoSurface(ValueError):
    """The SDF has no zero crossing in the box, or is not finite: nothing to extract (a run that
    ends so has diverged)."""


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


def _near(corners: np.ndarray, size: int, h: float) -> np.ndarray:
    """Blocks of `size` cells whose corner values [..., 8] come within twice a block diagonal of
    the surface (a margin for an SDF whose gradient norm is not exactly 1), or change sign."""
    return (np.abs(corners).min(-1) < 2.0 * np.sqrt(3.0) * size * h) | (
        (corners.min(-1) < 0) & (corners.max(-1) > 0)
    )


def _block_corners(values: np.ndarray) -> np.ndarray:
    """[n+1, n+1, n+1] lattice values -> the 8 corner values of each of its n^3 blocks."""
    n = values.shape[0] - 1
    return np.stack(
        [values[a : a + n, b : b + n, d : d + n] for a in (0, 1) for b in (0, 1) for d in (0, 1)],
        axis=-1,
    )


@torch.no_grad()
def sparse_sdf_grid(
    fn: SDFFn, res: int, block: int = 8, chunk: int = 65536, device: str = "cpu", sub: int = 2
) -> np.ndarray:
    """The same grid as `dense_sdf_grid`, evaluated only in blocks near the zero level set.

    Two levels: the corners of blocks of `block` cells decide which blocks are near the surface;
    inside those, the corners of sub-blocks of `sub` cells decide again, and only near sub-blocks
    are evaluated at every vertex. Every vertex that is not evaluated takes the mean of the corners
    of the smallest block around it, which has that block's sign, so marching cubes finds the
    same crossings as on the dense grid (checked against it in tests/test_recon_extract.py).
    """
    if sub < 1 or block % sub:
        raise ValueError(f"sub ({sub}) must divide block ({block})")
    h = 2.0 / (res - 1)
    nb = -(-(res - 1) // block)  # blocks per axis
    lin = torch.linspace(-1.0, 1.0, res, device=device)
    idx = np.minimum(np.arange(nb + 1) * block, res - 1)
    cv = _eval_at(fn, lin, np.stack(np.meshgrid(idx, idx, idx, indexing="ij"), -1), chunk)
    corners = _block_corners(cv)  # [nb, nb, nb, 8]
    owner = np.minimum(np.arange(res) // block, nb - 1)  # the block a vertex is filled from
    vol = corners.mean(-1).astype(np.float32)[np.ix_(owner, owner, owner)]  # [res, res, res]
    blocks = np.argwhere(_near(corners, block, h))  # [B, 3]
    if len(blocks) == 0:
        return vol
    if sub == block:
        _fill_exact(fn, vol, _vertices(blocks, block, block, res), lin, chunk)
        return vol
    k = block // sub
    # the sub-lattice of every near block: [B, k+1, k+1, k+1] values
    lattice = blocks[:, None, :] * block + _local(k, sub)[None]  # [B, (k+1)^3, 3]
    vals = _eval_at(fn, lin, np.minimum(lattice, res - 1), chunk).reshape(
        len(blocks), k + 1, k + 1, k + 1
    )
    sub_corners = np.stack([_block_corners(v) for v in vals])  # [B, k, k, k, 8]
    # fill each near block's vertices from its sub-blocks' corner means, then the exact values
    inner = _local(block, 1)  # [(block+1)^3, 3] vertex offsets inside a block
    owner_sub = np.minimum(inner // sub, k - 1)
    means = sub_corners.mean(-1).astype(np.float32)  # [B, k, k, k]
    where = np.minimum(blocks[:, None, :] * block + inner[None], res - 1).reshape(-1, 3)
    fill = means[:, owner_sub[:, 0], owner_sub[:, 1], owner_sub[:, 2]].reshape(-1)
    vol[where[:, 0], where[:, 1], where[:, 2]] = fill
    lat = np.minimum(lattice, res - 1).reshape(-1, 3)
    vol[lat[:, 0], lat[:, 1], lat[:, 2]] = vals.reshape(-1)
    near_sub = np.argwhere(_near(sub_corners, sub, h))  # [Q, 4]: block row, sub-block index
    origins = blocks[near_sub[:, 0]] * block + near_sub[:, 1:] * sub
    _fill_exact(fn, vol, _vertices(origins, 1, sub, res), lin, chunk)
    return vol


def _local(k: int, step: int) -> np.ndarray:
    """Offsets [(k+1)^3, 3] of a (k+1)^3 lattice with spacing `step`, x-major."""
    return np.stack(np.meshgrid(*(np.arange(k + 1) * step,) * 3, indexing="ij"), -1).reshape(-1, 3)


def _vertices(origins: np.ndarray, scale: int, size: int, res: int) -> np.ndarray:
    """The distinct grid vertices [P, 3] of blocks of `size` cells at origins * scale."""
    where = np.minimum(origins[:, None, :] * scale + _local(size, 1)[None], res - 1).reshape(-1, 3)
    flat = np.unique(np.ravel_multi_index(where.T, (res, res, res)))
    return np.stack(np.unravel_index(flat, (res, res, res)), -1)


def _eval_at(fn: SDFFn, lin: Tensor, where: np.ndarray, chunk: int) -> np.ndarray:
    """fn at grid vertices given by index triples where [..., 3]; float32 values [...]."""
    shape = where.shape[:-1]
    pts = lin[torch.as_tensor(where.reshape(-1, 3), device=lin.device)]
    return _eval(fn, pts, chunk).float().cpu().numpy().reshape(shape)


def _fill_exact(fn: SDFFn, vol: np.ndarray, where: np.ndarray, lin: Tensor, chunk: int) -> None:
    """Evaluate fn at the vertices where [P, 3] into vol."""
    if len(where):
        vol[where[:, 0], where[:, 1], where[:, 2]] = _eval_at(fn, lin, where, chunk)


def inside_sphere(mesh: trimesh.Trimesh, sphere: tuple[float, ...]) -> trimesh.Trimesh:
    """The faces of `mesh` whose centroid lies inside `sphere` (x, y, z, r), unused vertices
    dropped: IDR/NeuS reconstruct the unit sphere, and what marching cubes finds in the box's
    corners outside it (table, backdrop) is no part of the object."""
    centre, radius = np.asarray(sphere[:3]), float(sphere[3])
    keep = np.linalg.norm(mesh.triangles_center - centre, axis=1) <= radius
    out = trimesh.Trimesh(mesh.vertices, mesh.faces[keep], process=False)
    out.remove_unreferenced_vertices()
    return out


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
    progress: bool = False,
) -> trimesh.Trimesh:
    """Marching cubes of the zero level set of fn over the MLP box, vertices in world units;
    with `frame.sphere`, the faces inside the sphere only (`inside_sphere`). `progress`: a bar
    counting the SDF evaluations (the sparse grid does not know their number beforehand).

    Raises NoSurface (a ValueError) when the SDF has no zero crossing in the box or is not
    finite (no surface to extract).
    """
    grid_fn = sparse_sdf_grid if sparse else dense_sdf_grid
    with tqdm(
        desc=f"extract {resolution}^3", unit="pt", unit_scale=True, disable=not progress
    ) as bar:

        def counted(x: Tensor) -> Tensor:
            bar.update(x.shape[0])
            return fn(x)

        vol = grid_fn(counted, resolution, chunk=chunk, device=device)
    if not np.all(np.isfinite(vol)):
        raise NoSurface("the SDF grid contains NaN or inf: the model has diverged")
    if not (vol.min() < 0 < vol.max()):
        raise NoSurface(
            f"the SDF has no zero crossing in the box (range {vol.min():.3g}..{vol.max():.3g})"
        )
    h = 2.0 / (resolution - 1)
    verts, faces, _, _ = marching_cubes(vol, 0.0, spacing=(h, h, h), allow_degenerate=False)
    mesh = trimesh.Trimesh(verts - 1.0, faces, process=False)  # MLP frame
    if frame.sphere is not None:
        mesh = inside_sphere(mesh, frame.sphere)
        if len(mesh.faces) == 0:
            raise NoSurface("the SDF has no zero crossing inside the sphere of interest")
    mesh.vertices = frame.to_world(torch.from_numpy(mesh.vertices).double()).numpy()
    return largest_component(mesh) if keep_largest else mesh
