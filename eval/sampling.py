"""Turning meshes into point sets: uniform-by-area sampling and DTU's triangle subdivision.

Surfaces are compared as point sets (docs/metrics.md, "Sampling"). Two samplers:

- `sample_uniform`: n points uniformly distributed over the surface area, seeded, with the normal
  of the face each point was drawn from.
- `sample_dtu`: the official DTU evaluation's deterministic subdivision (the MATLAB tool and its
  Python port, DTUeval-python `eval.py`): a skewed grid on every triangle, plus the mesh vertices.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
import trimesh

__all__ = [
    "PointSet",
    "face_normals",
    "sample_uniform",
    "sample_dtu",
    "sample_dtu_oriented",
]


class PointSet(NamedTuple):
    """Points with optional unit normals (None when the source carries none)."""

    points: np.ndarray  # [N, 3] float64
    normals: np.ndarray | None  # [N, 3] float64 or None


def _triangles(mesh: trimesh.Trimesh) -> np.ndarray:
    """Vertex coordinates of every face, float64."""
    vertices = np.asarray(mesh.vertices, dtype=np.float64)  # [V, 3]
    faces = np.asarray(mesh.faces, dtype=np.int64)  # [F, 3]
    return vertices[faces]  # [F, 3, 3]


def face_normals(tri: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit normals and twice the areas of triangles: n = (v1 × v2) / ‖v1 × v2‖, A2 = ‖v1 × v2‖.

    v1 = p1 − p0, v2 = p2 − p0. Zero-area triangles get a zero normal (they are never sampled).
    """
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])  # [F, 3]
    area2 = np.linalg.norm(cross, axis=-1)  # [F]
    safe = np.where(area2 > 0, area2, 1.0)
    return cross / safe[:, None], area2


def sample_uniform(
    mesh: trimesh.Trimesh, n: int, seed: int | Sequence[int] = 0
) -> tuple[np.ndarray, np.ndarray]:
    """n points uniformly distributed by area over the mesh, and their face normals.

    A face is drawn with probability A_f / Σ A; inside it, with r1, r2 ~ U(0, 1),
    p = (1 − √r1) p0 + √r1 (1 − r2) p1 + √r1 r2 p2, which is uniform over the triangle.
    The same (mesh, n, seed) always gives the same points; `seed` is anything
    `numpy.random.default_rng` takes (an int, or a sequence such as [seed, stream]).

    >>> pts, nrm = sample_uniform(trimesh.creation.box(), 4, seed=0)
    >>> pts.shape, nrm.shape
    ((4, 3), (4, 3))
    """
    if n < 1:
        raise ValueError(f"sample_uniform: n must be >= 1 points, got {n}")
    tri = _triangles(mesh)  # [F, 3, 3]
    normals, area2 = face_normals(tri)
    total = float(area2.sum()) if len(area2) else 0.0
    if not np.isfinite(total) or total <= 0:
        raise ValueError("sample_uniform: the mesh has no surface area to sample (check its faces)")
    rng = np.random.default_rng(seed)
    cdf = np.cumsum(area2)  # [F]
    face = np.searchsorted(cdf, rng.random(n) * cdf[-1], side="right")  # [n]
    face = np.minimum(face, len(cdf) - 1)  # guard the u * cdf[-1] == cdf[-1] rounding case
    r1 = np.sqrt(rng.random(n))[:, None]  # [n, 1]
    r2 = rng.random(n)[:, None]  # [n, 1]
    t = tri[face]  # [n, 3, 3]
    points = (1.0 - r1) * t[:, 0] + r1 * (1.0 - r2) * t[:, 1] + r1 * r2 * t[:, 2]  # [n, 3]
    return points, normals[face]


def _dtu_grid(l1: np.ndarray, l2: np.ndarray, area2: np.ndarray, spacing: float):
    """Subdivision counts per triangle: thr = spacing·√(l1·l2/A2), n_k = ⌊l_k / thr⌋.

    The factor √(l1 l2 / A2) = 1/√sin θ widens the grid on skewed triangles so that grid points
    stay about `spacing` apart (DTUeval-python `eval.py`, same operation order).
    """
    thr = spacing * np.sqrt(l1 * l2 / area2)
    return np.floor(l1 / thr), np.floor(l2 / thr)


def sample_dtu_oriented(
    mesh: trimesh.Trimesh, spacing: float = 0.2
) -> tuple[np.ndarray, np.ndarray]:
    """DTU's subdivision sampling, with normals: (points [M, 3], normals [M, 3]).

    Per non-degenerate triangle (A2 = ‖v1 × v2‖ > 0) with edge vectors v1 = p1 − p0,
    v2 = p2 − p0 and n1, n2 from `_dtu_grid`, the grid offsets are a = (i + 0.5) / n1,
    b = (j + 0.5) / n2 for i = 0..n1, j = 0..n2; a point p0 + a·v1 + b·v2 is kept iff a + b < 1
    (strictly). A triangle with n1 = 0 or n2 = 0 yields no grid point (the official code divides
    by 1e-7 there, which pushes every offset past 1). All mesh vertices come first, as in the
    official tool, with trimesh's area-weighted vertex normals; grid points carry their face
    normal.
    """
    if not spacing > 0:
        raise ValueError(f"sample_dtu: spacing must be > 0, got {spacing}")
    vertices = np.asarray(mesh.vertices, dtype=np.float64)  # [V, 3]
    tri = _triangles(mesh)  # [F, 3, 3]
    v1 = tri[:, 1] - tri[:, 0]  # [F, 3]
    v2 = tri[:, 2] - tri[:, 0]  # [F, 3]
    normals, area2 = face_normals(tri)
    keep = area2 > 0
    l1 = np.linalg.norm(v1, axis=-1)[keep]
    l2 = np.linalg.norm(v2, axis=-1)[keep]
    n1, n2 = _dtu_grid(l1, l2, area2[keep], spacing)
    v1, v2, p0, normals = v1[keep], v2[keep], tri[keep, 0], normals[keep]
    live = (n1 > 0) & (n2 > 0)
    n1, n2, v1, v2, p0, normals = n1[live], n2[live], v1[live], v2[live], p0[live], normals[live]
    counts = ((n1 + 1) * (n2 + 1)).astype(np.int64)  # candidate grid points per triangle
    owner = np.repeat(np.arange(len(counts)), counts)  # [C]
    starts = np.cumsum(counts) - counts
    local = np.arange(int(counts.sum()), dtype=np.int64) - starts[owner]  # [C]
    cols = (n2 + 1).astype(np.int64)[owner]
    a = (local // cols + 0.5) / n1[owner]  # [C]
    b = (local % cols + 0.5) / n2[owner]  # [C]
    inside = a + b < 1
    owner, a, b = owner[inside], a[inside, None], b[inside, None]
    grid = v1[owner] * a + v2[owner] * b + p0[owner]  # [G, 3]
    vnormals = _vertex_normals(mesh, len(vertices))
    return np.concatenate([vertices, grid]), np.concatenate([vnormals, normals[owner]])


def _vertex_normals(mesh: trimesh.Trimesh, n_vertices: int) -> np.ndarray:
    """Area-weighted vertex normals; zeros where trimesh cannot define one."""
    if len(mesh.faces) == 0:
        return np.zeros((n_vertices, 3))
    vn = np.asarray(mesh.vertex_normals, dtype=np.float64)  # [V, 3]
    return np.nan_to_num(vn, nan=0.0, posinf=0.0, neginf=0.0)


def sample_dtu(mesh: trimesh.Trimesh, spacing: float = 0.2) -> np.ndarray:
    """DTU's subdivision sampling: the vertices plus the grid points (see `sample_dtu_oriented`).

    Hand example (spacing 0.25, right triangle with legs 1 and 0.5): n1 = 4, n2 = 2, four grid
    points with a + b < 1, plus the 3 vertices → 7 points.
    """
    return sample_dtu_oriented(mesh, spacing)[0]
