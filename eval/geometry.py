"""Geometry metrics: accuracy, completeness, Chamfer, precision/recall/F-score, p % Averages and
normal consistency between a reconstruction and the ground truth (DESIGN.md, Metrics).

Vocabulary: `d_pred` / `d_acc` are prediction → GT nearest-neighbour distances, `d_gt` / `d_comp`
are GT → prediction. `evaluate_mesh` and `evaluate_points` return one flat record with the keys of
a run's metrics.json that geometry provides (`RECORD_KEYS`).
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import trimesh

from eval import protocols
from eval.meshio import GtLike, MeshLike, as_gt, load_mesh, mesh_problem
from eval.nn import morton_order, nn_query
from eval.sampling import PointSet

__all__ = [
    "RECORD_KEYS",
    "nn_query",
    "nn_distances",
    "chamfer",
    "trimmed_mean",
    "percentile",
    "precision_recall_f1",
    "tau_key",
    "failed_record",
    "evaluate_points",
    "evaluate_mesh",
    "record_to_json",
]

RECORD_KEYS = (
    "acc", "comp", "chamfer", "precision", "recall", "f1", "tau", "f1_at",
    "acc50", "acc95", "comp50", "comp95", "overall50", "overall95", "normal_consistency",
    "protocol", "protocol_params", "status", "reason",
)  # fmt: skip
P_AVERAGES = (50, 95)  # the p of the p % Averages in the record (MegaSurf's tables)


def nn_distances(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """d_i = min_j ‖a_i − b_j‖₂ for a [N, 3] against b [M, 3] → [N]."""
    return nn_query(a, b)[0]


def chamfer(a: np.ndarray, b: np.ndarray) -> float:
    """Symmetric Chamfer distance of two point sets, L1 over points of L2 distances:
    CD = ½ (mean_i d(a_i, b) + mean_j d(b_j, a)).

    >>> chamfer(np.zeros((1, 3)), np.array([[0.0, 0.0, 2.0]]))
    2.0
    """
    if len(a) == 0 or len(b) == 0:
        raise ValueError("chamfer: both point sets must be non-empty")
    return 0.5 * (float(nn_distances(a, b).mean()) + float(nn_distances(b, a).mean()))


def _floor_share(n: int, p: float) -> int:
    """⌊n·p/100⌋ as UrbanScene3D's `(int)(size * 0.95)`, in integer arithmetic for integer p
    (so 95 % of 20 is exactly 19)."""
    if not 0 < p <= 100:
        raise ValueError(f"p must be a percentage in (0, 100], got {p}")
    return n * int(p) // 100 if float(p).is_integer() else math.floor(n * p / 100)


def _trimmed_means(d: np.ndarray, ps: Sequence[float]) -> list[float]:
    """p % Averages for several p with one O(n) partition instead of a sort."""
    d = np.asarray(d, dtype=np.float64).reshape(-1)
    if len(d) == 0:
        raise ValueError("trimmed_mean: the distance array is empty")
    ks = [max(1, _floor_share(len(d), p)) for p in ps]  # at least 1: one point has an average
    part = np.partition(d, sorted({k - 1 for k in ks}))
    return [float(part[:k].sum() / k) for k in ks]


def trimmed_mean(d: np.ndarray, p: float) -> float:
    """UrbanScene3D's "p % Average": the mean of the smallest k = max(1, ⌊n·p/100⌋) distances.

    >>> trimmed_mean(np.array([4.0, 1.0, 3.0, 2.0]), 50)  # mean of {1, 2}
    1.5
    """
    return _trimmed_means(d, [p])[0]


def percentile(d: np.ndarray, p: float) -> float:
    """The plain p-th percentile as an order statistic: sorted(d)[min(n − 1, ⌊n·p/100⌋)]
    (UrbanScene3D's "p % Accuracy"; no interpolation, unlike numpy's default).

    >>> percentile(np.array([4.0, 1.0, 3.0, 2.0]), 50)  # sorted[2]
    3.0
    """
    d = np.asarray(d, dtype=np.float64).reshape(-1)
    if len(d) == 0:
        raise ValueError("percentile: the distance array is empty")
    k = min(len(d) - 1, _floor_share(len(d), p))
    return float(np.partition(d, k)[k])


def precision_recall_f1(
    d_pred: np.ndarray, d_gt: np.ndarray, tau: float
) -> tuple[float, float, float]:
    """Tanks and Temples' scores at threshold τ, distances strictly below τ:
    P = |{d_pred < τ}| / |d_pred|, R = |{d_gt < τ}| / |d_gt|, F = 2PR / (P + R) (0 when P + R = 0).

    An empty side scores 0, as the official toolbox does.
    """
    d_pred = np.asarray(d_pred).reshape(-1)
    d_gt = np.asarray(d_gt).reshape(-1)
    if len(d_pred) == 0 or len(d_gt) == 0:
        return 0.0, 0.0, 0.0
    p = float(np.count_nonzero(d_pred < tau)) / len(d_pred)
    r = float(np.count_nonzero(d_gt < tau)) / len(d_gt)
    return p, r, (2 * p * r / (p + r) if p + r > 0 else 0.0)


def tau_key(tau: float) -> str:
    """The `f1_at` key of a threshold: 0.005 → "0.005", 1.0 → "1"."""
    return f"{tau:g}"


def _cut_mean(d: np.ndarray, max_dist: float | None) -> float:
    """Mean distance; with DTU's cut, over the distances strictly below max_dist only."""
    kept = d if max_dist is None else d[d < max_dist]
    return float(kept.mean()) if len(kept) else math.inf


def _normal_consistency(sets: protocols.Prepared, idx_acc, idx_comp) -> float | None:
    """NC = ½ (mean_i |n_i · n_nn(i)| over pred → GT + the same over GT → pred); None without
    normals on both sides."""
    parts = (sets.acc_src, sets.acc_tgt, sets.comp_src, sets.comp_tgt)
    if any(ps.normals is None for ps in parts):
        return None

    def side(src: np.ndarray, tgt: np.ndarray, idx: np.ndarray) -> float:
        # a point beyond the clamp distance (idx −1) has no matched normal: it scores 0
        dots = np.abs(np.einsum("ij,ij->i", src, tgt[np.maximum(idx, 0)]))
        return float(np.where(idx >= 0, dots, 0.0).mean())

    nc_acc = side(sets.acc_src.normals, sets.acc_tgt.normals, idx_acc)
    nc_comp = side(sets.comp_src.normals, sets.comp_tgt.normals, idx_comp)
    return 0.5 * (nc_acc + nc_comp)


def _record(protocol: str, params: dict, taus: Sequence[float], **metrics: Any) -> dict:
    out = {k: metrics.get(k) for k in RECORD_KEYS}
    out.update(protocol=protocol, protocol_params=params, tau=float(taus[0]))
    return out


def failed_record(reason: str, protocol: str, params: dict, taus: Sequence[float]) -> dict:
    """The record of an evaluation that could not run: distances inf, scores 0, status failed."""
    inf = math.inf
    dists = dict.fromkeys(("acc", "comp", "chamfer", "acc50", "acc95", "comp50", "comp95"), inf)
    return _record(
        protocol, params, taus, **dists, overall50=inf, overall95=inf,
        precision=0.0, recall=0.0, f1=0.0, f1_at={tau_key(t): 0.0 for t in sorted(taus)},
        normal_consistency=0.0, status="failed", reason=reason,
    )  # fmt: skip


def _distances(sets: protocols.Prepared, clamp: float | None = None):
    """Both directions, each point set put in Morton order once (pred and GT appear twice)."""
    orders: dict[int, np.ndarray] = {}

    def order(points: np.ndarray) -> np.ndarray:
        if id(points) not in orders:
            orders[id(points)] = morton_order(points)
        return orders[id(points)]

    pairs = ((sets.acc_src, sets.acc_tgt), (sets.comp_src, sets.comp_tgt))
    return [nn_query(s.points, t.points, order(s.points), order(t.points), clamp) for s, t in pairs]


def _metrics(sets: protocols.Prepared, res: protocols.Resolved, percentiles: bool) -> dict:
    (d_acc, idx_acc), (d_comp, idx_comp) = _distances(sets, res.knobs.get("clamp_dist"))
    acc, comp = _cut_mean(d_acc, sets.max_dist), _cut_mean(d_comp, sets.max_dist)
    if math.isinf(acc) or math.isinf(comp):
        side = "prediction" if math.isinf(acc) else "ground-truth"
        reason = f"no {side} point is closer than max_dist={sets.max_dist} to the other surface"
        return failed_record(reason, res.spec.name, res.params, res.taus)
    scores = {t: precision_recall_f1(d_acc, d_comp, t) for t in res.taus}
    a50, a95 = _trimmed_means(d_acc, P_AVERAGES)
    c50, c95 = _trimmed_means(d_comp, P_AVERAGES)
    p, r, f = scores[res.taus[0]]
    rec = _record(
        res.spec.name, res.params, res.taus,
        acc=acc, comp=comp, chamfer=acc + comp if res.spec.chamfer == "sum" else (acc + comp) / 2,
        precision=p, recall=r, f1=f, f1_at={tau_key(t): scores[t][2] for t in sorted(res.taus)},
        acc50=a50, acc95=a95, comp50=c50, comp95=c95,
        overall50=(a50 + c50) / 2, overall95=(a95 + c95) / 2,
        normal_consistency=_normal_consistency(sets, idx_acc, idx_comp), status="ok", reason="",
    )  # fmt: skip
    if percentiles:
        rec.update({f"acc_p{q}": percentile(d_acc, q) for q in P_AVERAGES})
        rec.update({f"comp_p{q}": percentile(d_comp, q) for q in P_AVERAGES})
    return _guard_finite(rec)


def _guard_finite(rec: dict) -> dict:
    """A NaN or inf in an ok record is turned into a named failure, never passed on silently."""
    values = {k: v for k, v in rec.items() if isinstance(v, float)}
    values.update({f"f1_at[{k}]": v for k, v in rec["f1_at"].items()})
    bad = [k for k, v in values.items() if not math.isfinite(v)]
    if bad:
        params, taus = rec["protocol_params"], rec["protocol_params"]["taus"]
        return failed_record(
            f"non-finite metric(s): {', '.join(bad)}", rec["protocol"], params, taus
        )
    return rec


def _evaluate_sets(
    pred: PointSet, gt: PointSet, res: protocols.Resolved, gt_sampled: bool, percentiles: bool
) -> dict:
    sets = protocols.prepare(pred, gt, res, gt_sampled)
    res.params["points"] = {"pred": len(sets.acc_src.points), "gt": len(sets.comp_src.points)}
    for ps, what in ((sets.acc_src, "prediction"), (sets.acc_tgt, "ground-truth"),
                     (sets.comp_src, "ground-truth"), (sets.comp_tgt, "prediction")):  # fmt: skip
        if len(ps.points) == 0:
            reason = f"no {what} points left after the {res.spec.name} protocol's filters"
            return failed_record(reason, res.spec.name, res.params, res.taus)
    return _metrics(sets, res, percentiles)


def evaluate_points(
    pred_pts: np.ndarray,
    gt_pts: GtLike,
    protocol: str = "synthetic",
    taus: float | Sequence[float] | None = None,
    seed: int = 0,
    pred_normals: np.ndarray | None = None,
    gt_normals: np.ndarray | None = None,
    percentiles: bool = False,
    **protocol_kwargs: Any,
) -> dict:
    """Metrics between a predicted point set [N, 3] and GT points [M, 3] (or points + normals).

    The protocol's filters apply (DTU thinning/masks/cut, TnT crop/voxels); no sampling. Empty
    or non-finite predictions give a failed record; a broken GT raises ValueError.
    """
    res = protocols.resolve(protocol, taus, None, seed, **protocol_kwargs)
    res.params["n_points"] = None  # points were given, not sampled
    gt = as_gt(gt_pts if gt_normals is None else (gt_pts, gt_normals))
    pred = np.asarray(pred_pts, dtype=np.float64)
    if pred.ndim != 2 or pred.shape[-1] != 3:
        raise ValueError(f"pred_pts must be an [N, 3] array, got shape {pred.shape}")
    if len(pred) == 0:
        return failed_record("prediction has no points", protocol, res.params, res.taus)
    bad = int((~np.isfinite(pred)).any(axis=-1).sum())
    if bad:
        reason = f"prediction has {bad} points with NaN or inf coordinates"
        return failed_record(reason, protocol, res.params, res.taus)
    nrm = None if pred_normals is None else np.asarray(pred_normals, dtype=np.float64)
    if nrm is not None and (nrm.shape != pred.shape or not np.isfinite(nrm).all()):
        raise ValueError(f"pred_normals must be finite and shaped like pred_pts {pred.shape}")
    return _evaluate_sets(PointSet(pred, nrm), gt, res, gt_sampled=False, percentiles=percentiles)


def evaluate_mesh(
    mesh: MeshLike,
    gt: GtLike,
    protocol: str = "synthetic",
    taus: float | Sequence[float] | None = None,
    n_points: int | None = None,
    seed: int = 0,
    percentiles: bool = False,
    **protocol_kwargs: Any,
) -> dict:
    """Metrics of a reconstructed mesh against a GT mesh or GT points, under a named protocol.

    Both meshes are sampled as the protocol says (uniform by area with `n_points` per side and
    independent seeded streams; DTU: subdivision). Returns exactly `RECORD_KEYS` (+ acc_p50,
    acc_p95, comp_p50, comp_p95 with `percentiles=True`). A mesh with no faces, NaN vertices or
    zero area gives status "failed" with the reason; missing/unreadable files raise.

    >>> sphere = trimesh.creation.icosphere()
    >>> rec = evaluate_mesh(sphere, sphere, n_points=2000)
    >>> rec["status"], rec["protocol"], rec["tau"]
    ('ok', 'synthetic', 0.01)
    """
    res = protocols.resolve(protocol, taus, n_points, seed, **protocol_kwargs)
    pred_mesh = load_mesh(mesh)
    gt_geom = as_gt(gt)
    problem = mesh_problem(pred_mesh)
    if problem:
        return failed_record(problem, protocol, res.params, res.taus)
    pred = protocols.sample(pred_mesh, res, "pred")
    sampled = isinstance(gt_geom, trimesh.Trimesh)
    gt_set = protocols.sample(gt_geom, res, "gt") if sampled else gt_geom
    return _evaluate_sets(pred, gt_set, res, gt_sampled=sampled, percentiles=percentiles)


def record_to_json(record: dict) -> str:
    """One line of strict JSON: inf (a failed record's distances) becomes null, since JSON has no
    infinity; `status` says why."""

    def clean(v: Any) -> Any:
        if isinstance(v, float) and not math.isfinite(v):
            return None
        if isinstance(v, dict):
            return {k: clean(x) for k, x in v.items()}
        if isinstance(v, (list, tuple)):
            return [clean(x) for x in v]
        return v

    return json.dumps(clean(record), allow_nan=False)
