"""Per-part geometry metrics: which part of a synthetic scene carries the reconstruction error.

Every leaf primitive of a scene's CSG trees is a part (synthetic.parts). Ground-truth points carry
the label of their part; a predicted point takes the label of its nearest GT point. Per part:

- comp = mean GT → prediction distance over the part's GT points, recall = |{d < τ}| / n_gt;
- acc = mean prediction → GT distance over the predicted points labelled with the part,
  precision = |{d < τ}| / n_pred; f1 = 2PR / (P + R), 0 when P + R = 0;
- share_comp = Σ_part d_comp / Σ_all d_comp and share_acc likewise: the part's share of the
  summed distances, i.e. of n · comp (or n · acc), which is what a scene-level mean adds up.

Distances are eval.nn's exact nearest neighbours, unclamped by default, as the synthetic
protocol's headline figures. With a `clamp`, d = min(d, clamp) and a predicted point at or
beyond the clamp belongs to no part: it counts in the denominator of share_acc, and
`evaluate_parts` reports it under `unassigned` (without a clamp every point is labelled).

`visible_fraction` (evaluate_parts): the share of the part's GT points that at least k training
cameras see (synthetic.visibility, k of the protocol synthetic-obs), so a table can tell a part
that was reconstructed badly from one the cameras never saw.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from eval import protocols
from eval.meshio import MeshLike, as_gt, load_mesh, mesh_problem
from eval.nn import morton_order, nn_query

__all__ = ["PART_KEYS", "DEFAULT_CLAMP", "per_part_metrics", "evaluate_parts"]

PART_KEYS = ("comp", "acc", "recall", "precision", "f1", "n_gt", "n_pred", "share_comp")
PART_KEYS += ("share_acc",)
DEFAULT_CLAMP = None  # exact distances, as the synthetic protocol's acc / comp / chamfer


def _check_points(points: Any, what: str) -> np.ndarray:
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) == 0:
        raise ValueError(f"{what} must be a non-empty [N, 3] array, got shape {pts.shape}")
    if not np.isfinite(pts).all():
        raise ValueError(f"{what} contain NaN or inf coordinates; remove them first")
    return pts


def _check_labels(labels: Any, names: list[str], n_gt: int) -> np.ndarray:
    if len(names) == 0 or len(set(names)) != len(names):
        raise ValueError(f"names must be a non-empty list of distinct part names, got {names!r}")
    lab = np.asarray(labels)
    if lab.shape != (n_gt,) or not np.issubdtype(lab.dtype, np.integer):
        raise ValueError(
            f"gt_labels must be an integer array of shape ({n_gt},) (one per GT point), "
            f"got {lab.dtype} {lab.shape}"
        )
    if lab.min() < 0 or lab.max() >= len(names):
        raise ValueError(f"gt_labels must index names (0..{len(names) - 1}), got {lab.min()}..")
    return lab.astype(np.int64)


def _check_positive(value: Any, what: str, allow_none: bool) -> float | None:
    if value is None and allow_none:
        return None
    ok = isinstance(value, (int, float, np.number)) and not isinstance(value, bool)
    if not ok or not (math.isfinite(float(value)) and float(value) > 0):
        more = " or None" if allow_none else ""
        raise ValueError(f"{what} must be a finite number > 0{more}, got {value!r}")
    return float(value)


def _share(part: float, total: float) -> float:
    return part / total if total > 0 else 0.0


def _part_record(d_comp: np.ndarray, d_acc: np.ndarray, tau: float, totals: tuple) -> dict:
    """One part's metrics from its GT → pred distances [n_gt] and pred → GT distances [n_pred]."""
    if len(d_comp) == 0:
        return {**dict.fromkeys(PART_KEYS), "n_gt": 0, "n_pred": 0}
    recall = float(np.count_nonzero(d_comp < tau)) / len(d_comp)
    if len(d_acc):
        acc = float(d_acc.mean())
        precision = float(np.count_nonzero(d_acc < tau)) / len(d_acc)
        f1 = 2 * precision * recall / (precision + recall) if precision + recall > 0 else 0.0
    else:  # nothing was reconstructed nearest this part: F-score 0, as T&T scores an empty side
        acc, precision, f1 = None, None, 0.0
    return {
        "comp": float(d_comp.mean()), "acc": acc, "recall": recall, "precision": precision,
        "f1": f1, "n_gt": len(d_comp), "n_pred": len(d_acc),
        "share_comp": _share(float(d_comp.sum()), totals[0]),
        "share_acc": _share(float(d_acc.sum()), totals[1]),
    }  # fmt: skip


def _part_table(
    pred_points: Any, gt_points: Any, gt_labels: Any, names: list[str], tau: Any, clamp: Any
) -> tuple[dict[str, dict], dict[str, Any]]:
    """(per-part records, the unassigned predicted points: n_pred and share_acc)."""
    pred = _check_points(pred_points, "pred_points")
    gt = _check_points(gt_points, "gt_points")
    labels = _check_labels(gt_labels, list(names), len(gt))
    tau_ = _check_positive(tau, "tau", allow_none=False)
    clamp_ = _check_positive(clamp, "clamp", allow_none=True)
    order_pred, order_gt = morton_order(pred), morton_order(gt)  # shared by both directions
    d_comp, _ = nn_query(gt, pred, order_gt, order_pred)  # [M]
    d_acc, idx = nn_query(pred, gt, order_pred, order_gt)  # [N]
    if clamp_ is not None:
        idx = np.where(d_acc < clamp_, idx, -1)  # beyond the clamp: no part
        d_comp, d_acc = np.minimum(d_comp, clamp_), np.minimum(d_acc, clamp_)
    pred_labels = np.where(idx >= 0, labels[np.maximum(idx, 0)], -1)  # [N]
    totals = (float(d_comp.sum()), float(d_acc.sum()))
    parts = {
        name: _part_record(d_comp[labels == k], d_acc[pred_labels == k], tau_, totals)
        for k, name in enumerate(names)
    }
    far = pred_labels < 0
    unassigned = {"n_pred": int(far.sum()), "share_acc": _share(float(d_acc[far].sum()), totals[1])}
    return parts, unassigned


def per_part_metrics(
    pred_points: np.ndarray,
    gt_points: np.ndarray,
    gt_labels: np.ndarray,
    names: list[str],
    tau: float,
    clamp: float | None = DEFAULT_CLAMP,
) -> dict[str, dict]:
    """Metrics per part: {name: {comp, acc, recall, precision, f1, n_gt, n_pred, share_comp,
    share_acc}} for pred_points [N, 3], gt_points [M, 3] and gt_labels [M] (indices into names).

    comp_k = mean_{i: l_i = k} d(g_i, pred), recall_k = |{d < τ}| / n_gt (strictly below τ);
    acc_k = mean over the predicted points whose nearest GT point has label k, precision_k
    likewise; f1 = 2PR / (P + R) (0 when both are 0); share_comp_k = Σ_k d_comp / Σ d_comp
    (0 when the sum is 0). A part with no GT point has n_gt 0, n_pred 0 and None metrics; a part
    with GT points but no predicted point has acc and precision None and f1 0. With a `clamp`
    (module docstring) the shares of the parts' acc sum to 1 minus the share of the unassigned
    predicted points. Raises ValueError on empty or malformed inputs.

    >>> gt = np.array([[0.0, 0, 0], [1.0, 0, 0]])
    >>> rec = per_part_metrics(gt + [0, 0, 0.02], gt, np.array([0, 1]), ["a", "b"], tau=0.01)
    >>> rec["a"]["comp"], rec["b"]["recall"], rec["b"]["share_comp"]
    (0.02, 0.0, 0.5)
    """
    return _part_table(pred_points, gt_points, gt_labels, names, tau, clamp)[0]


def _failed(reason: str, names: list[str], base: dict) -> dict:
    """A record that could not be computed: distances inf and scores 0 per part (as
    eval.geometry.failed_record), counts and shares None."""
    inf = math.inf
    part = {**dict.fromkeys(PART_KEYS), "comp": inf, "acc": inf, "visible_fraction": None}
    part.update(recall=0.0, precision=0.0, f1=0.0)
    return {**base, "status": "failed", "reason": reason, "unassigned": None,
            "parts": {name: dict(part) for name in names}}  # fmt: skip


def evaluate_parts(
    mesh: MeshLike,
    scene: Any,
    n_points: int = 200_000,
    tau: float = 0.01,
    seed: int = 0,
    clamp: float | None = DEFAULT_CLAMP,
    visible: bool = True,
) -> dict:
    """Per-part metrics of a reconstructed mesh against a synthetic scene's ground truth.

    Both the prediction and the scene's GT mesh (synthetic.groundtruth.ground_truth) are sampled
    with `n_points` points uniformly by area, exactly as the synthetic protocol samples them
    (same seeded streams, so the points equal evaluate_mesh's); the GT points are labelled with
    synthetic.parts.surface_labels. Returns {"status", "reason", "protocol", "tau", "n_points",
    "seed", "clamp", "k", "parts": per_part_metrics(...) each with `visible_fraction`,
    "unassigned": {"n_pred", "share_acc"}}. `visible=False` skips the camera counts
    (visible_fraction None).
    A mesh with no faces, NaN vertices or zero area gives status "failed" with the reason; bad
    arguments and a broken ground truth raise ValueError.
    """
    # synthetic is imported here: eval's modules stay importable over plain arrays and meshes.
    from synthetic.groundtruth import ground_truth
    from synthetic.parts import part_names, surface_labels
    from synthetic.visibility import scene_obs

    tau, clamp = _check_positive(tau, "tau", False), _check_positive(clamp, "clamp", True)
    res = protocols.resolve("synthetic", tau, n_points, seed, clamp_dist=clamp)
    obs_knobs = protocols.PROTOCOLS["synthetic-obs"].knobs
    base = {"protocol": "synthetic", "tau": res.taus[0], "n_points": res.n_points,
            "seed": res.seed, "clamp": res.knobs["clamp_dist"], "k": obs_knobs["k"]}  # fmt: skip
    names = part_names(scene)
    pred_mesh = load_mesh(mesh)
    problem = mesh_problem(pred_mesh)
    if problem:
        return _failed(problem, names, base)
    gt_mesh = as_gt(ground_truth(scene)[0])  # raises ValueError if the GT mesh is unusable
    pred = protocols.sample(pred_mesh, res, "pred").points  # [N, 3]
    gt = protocols.sample(gt_mesh, res, "gt").points  # [N, 3]
    labels = surface_labels(scene, gt)  # [N]
    parts, unassigned = _part_table(pred, gt, labels, names, res.taus[0], base["clamp"])
    seen = None
    if visible:
        obs = scene_obs(scene, gt, obs_knobs["voxel"], obs_knobs["margin"])
        seen = obs.gt_counts >= obs_knobs["k"]
    for k, name in enumerate(names):
        mine = labels == k
        ok = seen is not None and mine.any()
        parts[name]["visible_fraction"] = float(seen[mine].mean()) if ok else None
    return {**base, "status": "ok", "reason": "", "parts": parts, "unassigned": unassigned}
