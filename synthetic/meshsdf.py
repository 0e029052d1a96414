"""Mesh-backed shapes: the signed distance to a triangle mesh (e.g. the Stanford Bunny scan).

The scene-file node is `synthetic.shapes.MeshShape` (`type: mesh`); this module holds what it
computes with.

The mesh is normalised into [-1, 1]^3 with a margin (centre of its bounding box at the origin,
largest half extent 1 - margin). The unsigned distance is open3d's exact closest-point distance
(RaycastingScene.compute_closest_points). The sign comes from ray parity voted over several fixed
directions: a point is inside when most of `sign_rays` rays cross the mesh an odd number of times.
A single parity ray is unreliable on a scan with holes (the bunny has 5 open boundary loops at its
base): a ray leaving through a hole sees an even count from inside. A majority over 7 directions
spread on a Fibonacci sphere flips only points whose view of the outside is mostly through holes;
tests/test_synthetic_meshsdf.py checks the sign against the generalised winding number.

The gradient (for normals and Newton projection) is the exact gradient of the distance,
sign · (p - c) / |p - c| for the closest point c, and the outward face normal within 1e-4 of it.
"""

from __future__ import annotations

import hashlib
import math
import os
from functools import lru_cache
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import torch

__all__ = ["MeshSdf", "resolve_data_path", "data_roots", "load_normalised_mesh"]
__all__ += ["mesh_ray_caster", "mesh_engine", "mesh_distance", "file_digest"]

REPO_ROOT = Path(__file__).resolve().parents[1]


def data_roots() -> list[Path]:
    """Where relative data paths are looked up, in order: $SURFBENCH_DATA, then a `shared/data`
    beside the checkout, then one inside it (docs/scenes.md, "Mesh-backed scenes")."""
    roots = []
    if os.environ.get("SURFBENCH_DATA"):
        roots.append(Path(os.environ["SURFBENCH_DATA"]))
    roots += [REPO_ROOT.parent / "shared" / "data", REPO_ROOT / "shared" / "data"]
    return roots


def resolve_data_path(path: str | Path) -> Path:
    """An absolute path as is; a relative one under the first data root that has it."""
    p = Path(path).expanduser()
    if p.is_absolute():
        if p.is_file():
            return p
        raise ValueError(f"mesh file {str(p)!r} does not exist; fix the path")
    for root in data_roots():
        if (root / p).is_file():
            return root / p
    searched = ", ".join(str(r) for r in data_roots())
    raise ValueError(
        f"mesh file {str(p)!r} not found under the data roots ({searched}); "
        "set SURFBENCH_DATA to the folder that holds it or give an absolute path"
    )


@lru_cache(maxsize=8)
def load_normalised_mesh(path: str, normalize: bool, margin: float) -> Any:
    """Load a mesh with trimesh, orient it outward, normalise it into [-(1-margin), 1-margin]^3."""
    import trimesh

    mesh = trimesh.load(path, process=False, force="mesh")
    if len(mesh.faces) == 0:
        raise ValueError(f"mesh file {path!r} has no triangles; give a triangle mesh (.ply/.obj)")
    verts = np.asarray(mesh.vertices, dtype=np.float64)
    if normalize:
        lo, hi = verts.min(axis=0), verts.max(axis=0)
        centre, half = (lo + hi) / 2, (hi - lo).max() / 2
        verts = (verts - centre) * ((1.0 - margin) / half)
    faces = np.asarray(mesh.faces, dtype=np.int64)
    out = trimesh.Trimesh(verts, faces, process=False)
    if out.volume < 0:  # inward winding: flip so that face normals point outward
        out = trimesh.Trimesh(verts, faces[:, ::-1].copy(), process=False)
    return out


def _vote_directions(n: int) -> np.ndarray:
    """n unit directions on a Fibonacci sphere, slightly rotated off the axes (no edge hits)."""
    i = np.arange(n) + 0.5
    z = 1.0 - 2.0 * i / n
    phi = i * math.pi * (3.0 - math.sqrt(5.0)) + 0.3
    r = np.sqrt(1.0 - z * z)
    d = np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)
    return (d / np.linalg.norm(d, axis=1, keepdims=True)).astype(np.float32)


class MeshSdf:
    """Signed distance to a triangle mesh through open3d, with parity-vote signs."""

    def __init__(self, mesh: Any, sign_rays: int = 7) -> None:
        import open3d as o3d

        self.mesh = mesh
        self.scene = o3d.t.geometry.RaycastingScene()
        verts = o3d.core.Tensor(np.asarray(mesh.vertices, dtype=np.float32))
        faces = o3d.core.Tensor(np.asarray(mesh.faces, dtype=np.uint32))
        self.scene.add_triangles(verts, faces)
        self.directions = _vote_directions(sign_rays)  # [K, 3]
        self._o3d = o3d

    def inside(self, q: np.ndarray) -> np.ndarray:
        """Majority of parity votes over the fixed directions.  q: [P, 3] float32 -> [P] bool."""
        votes = np.zeros(len(q), dtype=np.int32)
        for d in self.directions:
            rays = np.concatenate([q, np.broadcast_to(d, q.shape)], axis=1)  # [P, 6]
            hits = self.scene.count_intersections(self._o3d.core.Tensor(rays)).numpy()
            votes += (hits % 2).astype(np.int32)
        return votes * 2 > len(self.directions)

    def query(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Signed distance [P] and its gradient [P, 3] at q [P, 3] (float32 numpy)."""
        if len(q) == 0:
            return np.zeros(0, np.float32), np.zeros((0, 3), np.float32)
        res = self.scene.compute_closest_points(self._o3d.core.Tensor(q))
        closest = res["points"].numpy()
        face_n = res["primitive_normals"].numpy()
        diff = q - closest
        dist = np.linalg.norm(diff, axis=1)
        sign = np.where(self.inside(q), -1.0, 1.0).astype(np.float32)
        # Within 1e-4 of the surface (p - c) / |p - c| is float32 noise: use the face normal there.
        far = dist > 1e-4
        grad = np.where(
            far[:, None], diff / np.maximum(dist, 1e-12)[:, None] * sign[:, None], face_n
        )
        return sign * dist, grad.astype(np.float32)


class _MeshDistance(torch.autograd.Function):
    """f(p) with the exact distance gradient stored by the forward pass."""

    @staticmethod
    def forward(ctx: Any, p: torch.Tensor, sdf: MeshSdf) -> torch.Tensor:
        q = p.detach().to("cpu", torch.float32).contiguous().numpy()
        d, g = sdf.query(q)
        ctx.save_for_backward(torch.from_numpy(g).to(p.device, p.dtype))
        return torch.from_numpy(d).to(p.device, p.dtype)

    @staticmethod
    def backward(ctx: Any, grad_out: torch.Tensor) -> tuple[torch.Tensor, None]:
        (g,) = ctx.saved_tensors
        return grad_out[:, None] * g, None


@lru_cache(maxsize=8)
def mesh_engine(path: str, normalize: bool, margin: float, sign_rays: int) -> MeshSdf:
    """The signed-distance engine of a mesh file, built once per file and settings."""
    return MeshSdf(load_normalised_mesh(path, normalize, margin), sign_rays)


def mesh_distance(p: torch.Tensor, engine: MeshSdf) -> torch.Tensor:
    """f(p) [P] at p [P, 3], differentiable with the exact distance gradient."""
    return _MeshDistance.apply(p, engine)


@lru_cache(maxsize=16)
def file_digest(path: str) -> str:
    """16 hex digits of the file's sha256 (the GT cache key's part of a mesh shape)."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()[:16]


class PlacedMesh(Protocol):
    """What the ray caster needs of a scene's mesh node (synthetic.shapes.MeshShape, which
    imports this module): its triangles placed in the scene."""

    def world_mesh(self) -> Any: ...


def mesh_ray_caster(shapes: list[PlacedMesh]) -> Any:
    """Exact first hits on the placed meshes: a callable (o [R, 3], d [R, 3]) -> t [R] (inf: none).

    Used by the renderer for scenes made only of meshes: ray casting finds the same surface as
    sphere tracing the mesh SDF, without a closest-point query per ray and step.
    """
    return _caster(tuple(shapes))


@lru_cache(maxsize=4)
def _caster_scene(shapes: tuple) -> Any:
    import open3d as o3d

    scene = o3d.t.geometry.RaycastingScene()
    for m in shapes:
        world = m.world_mesh()
        scene.add_triangles(
            o3d.core.Tensor(np.asarray(world.vertices, dtype=np.float32)),
            o3d.core.Tensor(np.asarray(world.faces, dtype=np.uint32)),
        )
    return scene


def _caster(shapes: tuple) -> Any:
    import open3d as o3d

    scene = _caster_scene(shapes)

    def cast(o: torch.Tensor, d: torch.Tensor) -> torch.Tensor:
        if o.shape[0] == 0:
            return o.new_zeros(0)
        rays = torch.cat([o, d], dim=1).detach().to("cpu", torch.float32).contiguous().numpy()
        t = scene.cast_rays(o3d.core.Tensor(rays))["t_hit"].numpy()
        return torch.from_numpy(t).to(o.device, o.dtype)

    return cast
