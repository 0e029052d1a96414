"""Exact nearest-neighbour distances between point sets, fast on a small CPU.

Backend: scipy's cKDTree (query with workers=-1), chosen against open3d side by side with
`python -m bench eval_metrics --repeat 5` (1M vs 1M points, both directions, this 2-core machine;
docs/metrics.md has the table). open3d's compute_point_cloud_distance returns the same distances
with ~11 % less CPU (1.8 vs 2.06 s on Morton-ordered points) but no neighbour index, which normal
consistency needs; open3d's index-returning `core.nns` search used more CPU (2.36 vs 2.06 s).
Choices that matter more, all exact:

- points are put in Morton (Z-curve) order before the tree is built and before they are queried,
  so neighbouring queries walk neighbouring memory: 4.4–6.0 s → 2.06 s CPU (same benchmark);
  results are mapped back to the caller's order;
- balanced_tree=False (sliding-midpoint splits) and leafsize=32 were slightly faster than the
  defaults in a one-off probe on Morton-ordered data (not part of the benchmark), same answers.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

__all__ = ["morton_order", "nn_query"]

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


def nn_query(
    a: np.ndarray,
    b: np.ndarray,
    order_a: np.ndarray | None = None,
    order_b: np.ndarray | None = None,
    clamp: float | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """For every point of a [N, 3], the distance to and index of its nearest neighbour in b [M, 3]:
    d_i = min_j ‖a_i − b_j‖₂, idx_i = argmin_j. Pass `morton_order` permutations to reuse them.

    With `clamp`, d_i = min(d_i, clamp) and idx_i = −1 where the true distance is ≥ clamp: the
    tree then prunes every branch beyond the bound, which keeps queries from far-away points
    (e.g. inside a collapsed surface) from visiting the whole target set.

    >>> nn_query(np.zeros((1, 3)), np.array([[0.0, 0, 3], [0, 4, 0]]))
    (array([3.]), array([0]))
    """
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    if len(b) == 0:
        raise ValueError("nn_query: the target point set is empty")
    if len(a) == 0:
        return np.zeros(0), np.zeros(0, dtype=np.int64)
    oa = morton_order(a) if order_a is None else order_a
    ob = morton_order(b) if order_b is None else order_b
    bound = np.inf if clamp is None else float(clamp)
    d_sorted, i_sorted = cKDTree(b[ob], leafsize=32, balanced_tree=False).query(
        a[oa], k=1, workers=-1, distance_upper_bound=bound
    )
    far = ~np.isfinite(d_sorted)  # only possible with a finite bound
    d_sorted[far] = bound
    i_sorted = np.where(far, -1, i_sorted)
    d = np.empty(len(a))
    idx = np.empty(len(a), dtype=np.int64)
    d[oa] = d_sorted
    idx[oa] = np.where(i_sorted >= 0, ob[np.maximum(i_sorted, 0)], -1)
    return d, idx
