"""Exact nearest-neighbour distances between point sets, fast on a small CPU.

Backend: scipy's cKDTree (query with workers=-1), chosen against open3d side by side with
`python -m bench eval_metrics` (docs/metrics.md has the tables). Choices that matter, all exact
(same distances and indices as a default cKDTree query, `nn_query_plain`, the reference twin):

- `compact_nodes=False`. With scipy's default (True) every node's box is shrunk to its points,
  but the query bounds a far child by the distance to the *splitting plane*; the shrunken boxes
  leave empty space that no bound accounts for, and a query point far from every target (a GT
  point over a hole of the reconstruction) visits a large part of the tree. On a real pair
  (csg-object AG+P seed 0, 1M + 1M points, 16.7 % of the GT points more than 0.1 from the
  reconstruction) both directions took 202 s CPU on the default tree and 6.6 s without
  compaction, for the same answers; on near-surface data the two are within a few per cent
  (docs/metrics.md, "Speed").
- points are put in Morton (Z-curve) order before the tree is built and before they are queried,
  so neighbouring queries walk neighbouring memory: 4.4–6.0 s → 2.06 s CPU on 1M + 1M
  near-surface points; results are mapped back to the caller's order;
- balanced_tree=False (sliding-midpoint splits) and leafsize=32 (16, 64 and 128 and median
  splits were no faster on either pair).

No exact method is cheap for a query point at the centre of a nearly spherical target set (a
collapsed reconstruction inside its GT): every target is about equally near, and cKDTree,
open3d and scikit-learn all took 67–111 s CPU for 100k such points against 100k.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

__all__ = ["morton_order", "nn_query", "nn_query_plain"]

_BITS = 10  # 1024 cells per axis: plenty for locality, and 30 bits fit a uint64 key


def _spread(x: np.ndarray) -> np.ndarray:
    """Insert two zero bits between the low 10 bits of x (the Morton interleave)."""
    x = (x | (x << np.uint64(16))) & np.uint64(0x030000FF)
    x = (x | (x << np.uint64(8))) & np.uint64(0x0300F00F)
    x = (x | (x << np.uint64(4))) & np.uint64(0x030C30C3)
    return (x | (x << np.uint64(2))) & np.uint64(0x09249249)


def morton_order(points: np.ndarray) -> np.ndarray:
    """A permutation [N] that sorts points [N, 3] along a Z-order curve over their bounding box."""
    if len(points) < 2:
        return np.arange(len(points))
    lo = points.min(axis=0)
    extent = float(np.ptp(points, axis=0).max()) or 1.0
    cells = (points - lo) * ((1 << _BITS) / (extent * (1 + 1e-9)))
    q = np.minimum(cells.astype(np.uint64), np.uint64((1 << _BITS) - 1))  # [N, 3]
    key = _spread(q[:, 0]) | (_spread(q[:, 1]) << np.uint64(1)) | (_spread(q[:, 2]) << np.uint64(2))
    # introsort: 5x faster than the stable sort on 1M keys; the order of points sharing a cell
    # does not change any distance
    return np.argsort(key)


def _points(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Both sets as float64 [N, 3]; a nearest neighbour needs a non-empty target."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    if len(b) == 0:
        raise ValueError("nn_query: the target point set is empty")
    return a, b


def nn_query(
    a: np.ndarray,
    b: np.ndarray,
    order_a: np.ndarray | None = None,
    order_b: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """For every point of a [N, 3], the distance to and index of its nearest neighbour in b [M, 3]:
    d_i = min_j ‖a_i − b_j‖₂, idx_i = argmin_j. Exact (no bound, no clamp). Pass `morton_order`
    permutations to reuse them.

    >>> nn_query(np.zeros((1, 3)), np.array([[0.0, 0, 3], [0, 4, 0]]))
    (array([3.]), array([0]))
    """
    a, b = _points(a, b)
    if len(a) == 0:
        return np.zeros(0), np.zeros(0, dtype=np.int64)
    oa = morton_order(a) if order_a is None else order_a
    ob = morton_order(b) if order_b is None else order_b
    tree = cKDTree(b[ob], leafsize=32, balanced_tree=False, compact_nodes=False)
    d_sorted, i_sorted = tree.query(a[oa], k=1, workers=-1)
    d = np.empty(len(a))
    idx = np.empty(len(a), dtype=np.int64)
    d[oa] = d_sorted
    idx[oa] = ob[i_sorted]
    return d, idx


def nn_query_plain(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Reference twin of `nn_query`: scipy's cKDTree with its defaults, points as given."""
    a, b = _points(a, b)
    if len(a) == 0:
        return np.zeros(0), np.zeros(0, dtype=np.int64)
    d, idx = cKDTree(b).query(a, k=1)
    return d, idx.astype(np.int64)
