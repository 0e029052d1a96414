"""The parts of a synthetic scene: every leaf primitive of its CSG trees, and which part a surface
point lies on.

A scene-level chamfer hides where a reconstruction fails; on csg-object the error sits in the
subtracted shapes (dent, tunnel) and the thin torus while the box faces are fine. Labelling the
ground-truth surface by part lets eval.part_metrics report every metric per part.

Parts are named by their YAML path and type, depth first over `scene.objects`:
`objects[0].children[1]:sphere`, `objects[1]:torus`, `objects[0]:mesh` (a mesh leaf is a part
like any other). The tree is walked from outside: an operation is a `shapes._Op` (its
`children`), anything else is a leaf, and placements are read from the public fields
`translate` / `rotate` / `scale` of every node.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import torch

from synthetic import sdf
from synthetic.scene import Scene
from synthetic.shapes import Shape, _Op

__all__ = ["CHUNK", "part_names", "leaf_distances", "surface_labels"]

CHUNK = 100_000  # points per torch evaluation: bounds the memory of [CHUNK, n_leaves] float64


def _walk(node: Shape, path: str) -> Iterator[tuple[str, Shape]]:
    """(name, leaf) pairs below `node`, depth first, children in file order."""
    if isinstance(node, _Op):
        for j, child in enumerate(node.children):
            yield from _walk(child, f"{path}.children[{j}]")
    else:
        yield f"{path}:{node.type_name}", node


def part_names(scene: Scene) -> list[str]:
    """One name per leaf primitive, depth first over scene.objects.

    >>> import synthetic
    >>> part_names(synthetic.load_scene("sphere"))
    ['objects[0]:sphere']
    """
    return [
        name for i, o in enumerate(scene.objects) for name, _ in _walk(o.shape, f"objects[{i}]")
    ]


def _op_local(node: Shape, p: torch.Tensor) -> torch.Tensor:  # [P, 3] -> [P, 3]
    """An operation's placement undone: x_local = Rᵀ (p − t) / s (sdf.to_local)."""
    if not (any(node.translate) or any(node.rotate) or node.scale != 1.0):
        return p
    return sdf.to_local(p, sdf.rotation_matrix(node.rotate), node.translate, node.scale)


def _leaf_values(node: Shape, p: torch.Tensor, s: float, out: list[torch.Tensor]) -> None:
    """Append the world-space SDF of every leaf below `node` to `out`.

    p are the points in the frame of `node`'s parent and s the product of the scales of all
    ancestors of `node`. An operation passes its local points to its children (as
    Shape.__call__ does) and multiplies the distances of its subtree by its scale; a leaf's own
    placement is applied by calling it.
    """
    if isinstance(node, _Op):
        q = _op_local(node, p)  # [P, 3]
        for child in node.children:
            _leaf_values(child, q, s * node.scale, out)
    else:
        out.append(s * node(p))  # [P]


def _as_points(points: np.ndarray) -> np.ndarray:
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ValueError(f"points must be a [P, 3] array, got shape {pts.shape}")
    if not np.isfinite(pts).all():
        raise ValueError("points contain NaN or inf coordinates; remove them first")
    return pts


def leaf_distances(scene: Scene, points: np.ndarray) -> np.ndarray:
    """World-space signed distance of every leaf at every point: [P, 3] → [P, L] float64,
    columns in part_names order.

    For a leaf under ancestors a_1 (outermost) … a_k, each placed by x = s R x_local + t,
    f_leaf(p) = s_1 ⋯ s_k · leaf(q_k) with q_0 = p, q_i = R_iᵀ (q_{i−1} − t_i) / s_i, where
    leaf(·) applies the leaf's own placement (Shape.__call__). Evaluated in float64, in chunks of
    CHUNK points, without autograd.
    """
    pts = _as_points(points)
    n_leaves = len(part_names(scene))
    out = np.empty((len(pts), n_leaves), dtype=np.float64)
    with torch.no_grad():
        for start in range(0, len(pts), CHUNK):
            p = torch.from_numpy(pts[start : start + CHUNK])  # [C, 3] float64
            cols: list[torch.Tensor] = []
            for obj in scene.objects:
                _leaf_values(obj.shape, p, 1.0, cols)
            out[start : start + CHUNK] = torch.stack(cols, dim=-1).to(torch.float64).numpy()
    return out


def surface_labels(scene: Scene, points: np.ndarray) -> np.ndarray:
    """The part of each surface point: label_i = argmin_l |f_l(p_i)|, [P, 3] → [P] int64
    (indices into part_names; ties go to the first part).

    f_l is the leaf's world-space SDF (leaf_distances: every ancestor's translate / rotate /
    scale composed with the leaf's own, distances scaled by s). Why the smallest |f_l| names the
    part: union, intersection and subtraction are min / max / max(a, −b) of their operands, so on
    the zero set of a CSG result exactly one operand's value is the result, hence 0; that leaf's
    surface is the active one there (for a subtraction the subtracted shape's surface bounds the
    cavity, so a dent point gets the subtracted sphere). Smooth-union blends, where no operand is
    exactly 0, go to the nearer operand. Points a little off the surface (a marching-cubes GT
    mesh) keep the label of the nearest active surface except within that offset of an edge
    where two parts meet.

    >>> import synthetic
    >>> surface_labels(synthetic.load_scene("sphere"), np.array([[0.8, 0.0, 0.0]]))
    array([0])
    """
    d = leaf_distances(scene, points)  # [P, L]
    if len(d) == 0:
        return np.zeros(0, dtype=np.int64)
    return np.abs(d).argmin(axis=1).astype(np.int64)
