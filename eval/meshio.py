"""Reading meshes and point clouds for evaluation, and naming what is wrong with a mesh.

Files are read with `process=False` so that the evaluation sees the file as written: trimesh's
default processing silently drops faces with non-finite vertices, which would hide a broken mesh.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh

from eval.sampling import PointSet

__all__ = ["MeshLike", "GtLike", "load_geometry", "load_mesh", "as_gt", "mesh_problem"]

MeshLike = trimesh.Trimesh | str | Path
GtLike = trimesh.Trimesh | str | Path | np.ndarray | tuple | PointSet


def load_geometry(path: str | Path, what: str = "mesh") -> trimesh.Trimesh | PointSet:
    """A mesh file as a Trimesh, a point-cloud file as a PointSet (PLY normals nx/ny/nz kept).

    Raises FileNotFoundError naming a missing path and ValueError naming an unreadable one.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{what} file not found: {path} (check the path)")
    try:
        geom = trimesh.load(str(path), process=False)
    except Exception as exc:  # trimesh raises many types for malformed files
        raise ValueError(f"cannot read {what} file {path}: {exc}") from exc
    if isinstance(geom, trimesh.Scene):
        parts = [g for g in geom.dump() if isinstance(g, trimesh.Trimesh)]
        geom = trimesh.util.concatenate(parts) if parts else trimesh.Trimesh()
    if isinstance(geom, trimesh.PointCloud):
        return PointSet(np.asarray(geom.vertices, dtype=np.float64), _ply_normals(geom))
    if not isinstance(geom, trimesh.Trimesh):
        raise ValueError(f"{path}: holds a {type(geom).__name__}, not a triangle mesh")
    return geom


def _ply_normals(cloud: trimesh.PointCloud) -> np.ndarray | None:
    raw = cloud.metadata.get("_ply_raw", {}).get("vertex", {}).get("data")
    if raw is None or not all(k in raw.dtype.names for k in ("nx", "ny", "nz")):
        return None
    return np.stack([raw["nx"], raw["ny"], raw["nz"]], axis=-1).astype(np.float64)


def load_mesh(mesh: MeshLike) -> trimesh.Trimesh:
    """A Trimesh as is, or the mesh in a file; a point-cloud file becomes a mesh with no faces."""
    if isinstance(mesh, trimesh.Trimesh):
        return mesh
    if isinstance(mesh, (str, Path)):
        geom = load_geometry(mesh)
        if isinstance(geom, PointSet):
            return trimesh.Trimesh(vertices=geom.points, faces=np.zeros((0, 3)), process=False)
        return geom
    raise TypeError(f"expected a trimesh.Trimesh or a path to a mesh file, got {type(mesh)}")


def as_gt(gt: GtLike) -> trimesh.Trimesh | PointSet:
    """Ground truth as a mesh or a PointSet; arrays may be [M, 3], [M, 6] (xyz + normal) or a
    (points, normals) pair. Raises ValueError for empty, non-finite or mis-shaped ground truth:
    a broken ground truth is a user error, not a failed reconstruction."""
    if isinstance(gt, (str, Path)):
        gt = load_geometry(gt, what="ground-truth")
    if isinstance(gt, trimesh.Trimesh):
        problem = mesh_problem(gt)
        if problem:
            raise ValueError(f"ground-truth mesh is unusable: {problem}")
        return gt
    if isinstance(gt, tuple) and len(gt) == 2:
        points, normals = gt
    else:
        arr = np.asarray(gt, dtype=np.float64)
        points, normals = (
            (arr[:, :3], arr[:, 3:]) if arr.ndim == 2 and arr.shape[1] == 6 else (arr, None)
        )
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 3 or len(points) == 0:
        raise ValueError(
            f"ground-truth points must be a non-empty [M, 3] array, got {points.shape}"
        )
    if not np.isfinite(points).all():
        raise ValueError("ground-truth points contain NaN or inf; remove them first")
    if normals is not None:
        normals = np.asarray(normals, dtype=np.float64)
        if normals.shape != points.shape or not np.isfinite(normals).all():
            raise ValueError(
                f"ground-truth normals must be finite and shaped like the points {points.shape}, "
                f"got {normals.shape}"
            )
    return PointSet(points, normals)


def mesh_problem(mesh: trimesh.Trimesh) -> str:
    """Why a mesh cannot be evaluated ("" when it can): no faces, non-finite vertices, bad face
    indices, or zero total area."""
    vertices = np.asarray(mesh.vertices, dtype=np.float64)
    faces = np.asarray(mesh.faces)
    if len(faces) == 0:
        return f"mesh has no faces ({len(vertices)} vertices)"
    bad = int((~np.isfinite(vertices)).any(axis=-1).sum())
    if bad:
        return f"mesh has {bad} vertices with NaN or inf coordinates"
    if faces.min() < 0 or faces.max() >= len(vertices):
        return f"mesh faces index vertices outside 0..{len(vertices) - 1}"
    tri = vertices[faces]
    area2 = np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=-1)
    if not area2.sum() > 0:
        return f"mesh has zero surface area ({len(faces)} degenerate faces)"
    return ""
