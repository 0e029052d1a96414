"""Exact ground truth of a scene: a dense GT mesh and surface points, cached on disk.

GT mesh: marching cubes (scikit-image) of the analytic SDF on a grid of `gt.mesh_resolution`
cells along the longest bbox axis. Only cells near the surface are evaluated: the grid is split
into blocks of 8³ cells; a block whose centre has |f(c)| > its half-diagonal holds no surface
(f is 1-Lipschitz: |f(c)| <= dist(c, surface)), so its vertices get the block's sign instead of
an SDF evaluation. For a scene made only of meshes the GT mesh is the (normalised) input mesh.

GT points: area-uniform samples of the GT mesh projected onto the zero level set by Newton steps
p ← p - f(p) ∇f(p) / |∇f(p)|²; points with |f| >= 1e-5 (relative to half the bbox diagonal)
after `gt.newton_steps` steps are dropped and counted.

Cache: `$SURFBENCH_CACHE/gt/<key>.npz` (default ~/.cache/surfbench), key = hash of the geometry
part of the scene and the GT settings (Scene.geometry_key). Loading returns the same arrays
(same dtypes and order) as building, so the cache is invisible to results.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import torch

from data.cache import cache_root, cached_arrays
from synthetic import csg_program
from synthetic.scene import Scene
from synthetic.shapes import MeshShape
from synthetic.trace import intra_op_threads, sdf_and_grad

__all__ = ["ground_truth", "cache_dir", "gt_key", "marching_cubes_sdf"]
__all__ += ["project_to_surface", "GT_VERSION"]

GT_VERSION = 1  # bump when the GT construction changes: old cache entries are then ignored
BLOCK = 8
SURFACE_TOL = 1e-5
EVAL_CHUNK = 1 << 20


def cache_dir() -> Path:
    return cache_root() / "gt"


def gt_key(scene: Scene) -> str:
    """The cache key of a scene's GT; files derived from the GT (synthetic.visibility) start
    with it, so they sit beside the GT entry they belong to."""
    # a GT built on the compiled CSG kernel differs from the torch shapes' in float rounding
    impl = "-csg" if csg_program.uses_kernel(scene) else ""
    return f"{scene.geometry_key()}-v{GT_VERSION}{impl}"


def _grid(bbox: np.ndarray, resolution: int) -> tuple[np.ndarray, np.ndarray]:
    """Cells per axis [3] (near-cubic cells, `resolution` on the longest axis) and spacing [3]."""
    extent = bbox[1] - bbox[0]
    n = np.maximum(BLOCK, np.round(resolution * extent / extent.max())).astype(np.int64)
    return n, extent / n


def _eval(sdf: Any, pts: np.ndarray) -> np.ndarray:
    out = np.empty(len(pts), dtype=np.float32)
    with torch.no_grad():
        for s in range(0, len(pts), EVAL_CHUNK):
            p = torch.from_numpy(pts[s : s + EVAL_CHUNK]).to(torch.float32)
            out[s : s + EVAL_CHUNK] = sdf(p).numpy()
    return out


def _block_values(sdf: Any, lo: np.ndarray, spacing: np.ndarray, n: np.ndarray) -> np.ndarray:
    """f at the centre of every 8³ block, and the near flag: |f(c)| <= half-diagonal (x1.01)."""
    nb = -(-n // BLOCK)
    idx = np.stack(np.meshgrid(*[np.arange(k) for k in nb], indexing="ij"), -1).reshape(-1, 3)
    centres = lo + (idx + 0.5) * BLOCK * spacing
    f = _eval(sdf, centres).reshape(*nb)
    half_diag = 0.5 * BLOCK * float(np.linalg.norm(spacing))
    return f, np.abs(f) <= 1.01 * half_diag + 1e-7


def marching_cubes_sdf(
    sdf: Any, bbox: np.ndarray, resolution: int
) -> tuple[np.ndarray, np.ndarray]:
    """Vertices [V, 3] float64 and faces [F, 3] int64 of the zero level set inside bbox.

    Evaluated slab by slab (64 cells thick along x) and only in near-surface blocks; slab meshes
    are welded on exact grid coordinates.
    """
    from skimage.measure import marching_cubes

    bbox = np.asarray(bbox, dtype=np.float64)
    n, spacing = _grid(bbox, resolution)
    block_f, near = _block_values(sdf, bbox[0], spacing, n)
    verts, faces, count = [], [], 0
    slab = 8 * BLOCK
    for x0 in range(0, int(n[0]), slab):
        x1 = min(int(n[0]), x0 + slab)
        vol, mask = _slab_volume(sdf, bbox[0], spacing, n, x0, x1, block_f, near)
        if not mask.any() or vol.min() >= 0 or vol.max() <= 0:
            continue
        v, f, _, _ = marching_cubes(vol, 0.0, gradient_direction="descent", mask=mask)
        verts.append(v.astype(np.float64) + np.array([x0, 0, 0], dtype=np.float64))
        faces.append(f.astype(np.int64) + count)
        count += len(v)
    if not verts:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)
    v, f = _weld(np.concatenate(verts), np.concatenate(faces))
    return bbox[0] + v * spacing, f


def _slab_volume(
    sdf: Any,
    lo: np.ndarray,
    spacing: np.ndarray,
    n: np.ndarray,
    x0: int,
    x1: int,
    block_f: np.ndarray,
    near: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Vertex values of grid planes x0..x1 (evaluated near the surface, signed fill elsewhere).

    Vertex i along an axis touches cells i - 1 and i; with the cell axis padded by one (clipped
    indices) those are padded positions i and i + 1, so the near mask of the vertices is an OR of
    neighbours along each axis, and the fill sign is the block sign of cell min(i, n - 1).
    """
    cells = [
        np.clip(np.arange(x0 - 1, x1 + 1), 0, n[0] - 1),
        np.clip(np.arange(-1, n[1] + 1), 0, n[1] - 1),
        np.clip(np.arange(-1, n[2] + 1), 0, n[2] - 1),
    ]
    blocks = np.ix_(*[c // BLOCK for c in cells])
    need = near[blocks]  # [S + 2, n1 + 2, n2 + 2] per padded cell
    need = need[:-1] | need[1:]
    need = need[:, :-1] | need[:, 1:]
    need = need[:, :, :-1] | need[:, :, 1:]  # [S + 1, n1 + 1, n2 + 1] per vertex
    vol = np.sign(block_f)[blocks][1:, 1:, 1:].astype(np.float32)
    sel = np.nonzero(need)
    pts = lo + np.stack([sel[0] + x0, sel[1], sel[2]], axis=1) * spacing
    vol[sel] = _eval(sdf, pts.astype(np.float32))
    return vol, need


def _weld(verts: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Merge vertices with equal grid coordinates; drop faces that become degenerate."""
    key = np.round(verts * 1e6).astype(np.int64)
    _, first, inverse = np.unique(key, axis=0, return_index=True, return_inverse=True)
    faces = inverse.reshape(-1)[faces]
    ok = (faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]) & (faces[:, 0] != faces[:, 2])
    return verts[first], faces[ok]


def project_to_surface(sdf: Any, points: np.ndarray, steps: int) -> tuple[np.ndarray, np.ndarray]:
    """Newton projection p ← p - f ∇f / |∇f|² (float64). Returns points [M, 3] and |f| [M]."""
    p = torch.from_numpy(np.asarray(points, dtype=np.float64))
    for _ in range(steps):
        f, g = sdf_and_grad(sdf, p)
        p = p - (f / (g * g).sum(dim=-1).clamp(min=1e-12))[:, None] * g
    with torch.no_grad():
        res = sdf(p).abs()
    return p.numpy(), res.numpy()


def _mesh_only(scene: Scene) -> bool:
    return all(isinstance(o.shape, MeshShape) for o in scene.objects)


def _build(scene: Scene) -> tuple[np.ndarray, np.ndarray, np.ndarray, int, str]:
    import trimesh

    if _mesh_only(scene):
        parts = [o.shape.world_mesh() for o in scene.objects]
        mesh = trimesh.util.concatenate(parts) if len(parts) > 1 else parts[0]
        verts, faces, source = np.asarray(mesh.vertices), np.asarray(mesh.faces), "input_mesh"
    else:
        verts, faces = marching_cubes_sdf(
            scene.sdf, np.asarray(scene.bbox), scene.gt.mesh_resolution
        )
        source = "marching_cubes"
    mesh = trimesh.Trimesh(verts, faces, process=False)
    seed = int(scene.geometry_key()[:8], 16)  # GT is seed-independent: shared by all run seeds
    if scene.gt.points == 0 or len(faces) == 0:
        return verts, faces, np.zeros((0, 3)), 0, source
    samples, _ = trimesh.sample.sample_surface(mesh, scene.gt.points, seed=seed)
    steps = 1 if source == "input_mesh" else scene.gt.newton_steps
    pts, res = project_to_surface(scene.sdf, samples, steps)
    ok = res < SURFACE_TOL * scene.scale
    return verts, faces, pts[ok], int((~ok).sum()), source


def ground_truth(
    scene: Scene, use_cache: bool = True, threads: int | None = 1
) -> tuple[Any, np.ndarray, dict[str, Any]]:
    """(gt_mesh trimesh, gt_points [M, 3] float64, info for the dataset meta), cached on disk.

    `threads`: torch intra-op threads while building (see synthetic.trace.intra_op_threads).
    """
    import trimesh

    key = gt_key(scene)

    def build() -> dict[str, Any]:
        with intra_op_threads(threads):
            verts, faces, pts, dropped, source = _build(scene)
        return dict(vertices=verts, faces=faces, points=pts, dropped=dropped, source=source)

    z = cached_arrays(cache_dir() / f"{key}.npz", build, use_cache)
    verts, faces, pts = z["vertices"], z["faces"], z["points"]
    dropped, source = int(z["dropped"]), str(z["source"])
    info = {
        "gt_mesh_resolution": scene.gt.mesh_resolution if source == "marching_cubes" else None,
        "gt_mesh_source": source,
        "gt_mesh_faces": int(len(faces)),
        "gt_points": int(len(pts)),
        "gt_points_dropped": dropped,
        "gt_key": key,
    }
    return trimesh.Trimesh(verts, faces, process=False), pts, info
