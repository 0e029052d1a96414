"""Geometry metrics: accuracy, completeness, Chamfer, precision/recall/F-score, p % Averages and
normal consistency between a reconstruction and the ground truth (docs/metrics.md, "The record").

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
from eval.metadata import RECORD_KEYS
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
    "evaluate_mesh_and_visible",
    "record_to_json",
]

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


def _share_count(n: int, p: float, rule: str = "floor") -> int:
    """How many of n sorted distances "p %" covers.

    - "floor": ⌊n·p/100⌋, in integer arithmetic for integer p (so 95 % of 20 is exactly 19);
      the `synthetic`, `dtu` and `tnt` protocols.
    - "urban": UrbanScene3D's `(n / 100) * p` with C++ integer division, (n // 100)·p: equal to
      the floor rule when 100 divides n, smaller otherwise (n = 1999, p = 95: 1805, not 1899).
    """
    if not 0 < p <= 100:
        raise ValueError(f"p must be a percentage in (0, 100], got {p}")
    if rule == "urban":
        return math.floor((n // 100) * p)
    return n * int(p) // 100 if float(p).is_integer() else math.floor(n * p / 100)


def _trimmed_means(d: np.ndarray, ps: Sequence[float], rule: str = "floor") -> list[float]:
    """p % Averages for several p with one O(n) partition instead of a sort."""
    d = np.asarray(d, dtype=np.float64).reshape(-1)
    if len(d) == 0:
        raise ValueError("trimmed_mean: the distance array is empty")
    ks = [max(1, _share_count(len(d), p, rule)) for p in ps]  # at least 1: one point has an average
    part = np.partition(d, sorted({k - 1 for k in ks}))
    return [float(part[:k].sum() / k) for k in ks]


def trimmed_mean(d: np.ndarray, p: float, rule: str = "floor") -> float:
    """UrbanScene3D's "p % Average": the mean of the smallest k = max(1, ⌊n·p/100⌋) distances
    (`rule="urban"`: k = max(1, (n // 100)·p), the official index; see `_share_count`).

    >>> trimmed_mean(np.array([4.0, 1.0, 3.0, 2.0]), 50)  # mean of {1, 2}
    1.5
    """
    return _trimmed_means(d, [p], rule)[0]


def percentile(d: np.ndarray, p: float, rule: str = "floor") -> float:
    """The plain p-th percentile as an order statistic: sorted(d)[min(n − 1, ⌊n·p/100⌋)]
    (UrbanScene3D's "p % Accuracy"; no interpolation, unlike numpy's default). `rule="urban"`
    takes the official index (n // 100)·p instead (`_share_count`).

    >>> percentile(np.array([4.0, 1.0, 3.0, 2.0]), 50)  # sorted[2]
    3.0
    """
    d = np.asarray(d, dtype=np.float64).reshape(-1)
    if len(d) == 0:
        raise ValueError("percentile: the distance array is empty")
    k = min(len(d) - 1, _share_count(len(d), p, rule))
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
    normals on both sides. Distances are exact, so every point has a nearest neighbour and every
    point scores |n · n_nn|, however far that neighbour is (the definition of Occupancy
    Networks' normal consistency; no clamp zeroes far points)."""
    parts = (sets.acc_src, sets.acc_tgt, sets.comp_src, sets.comp_tgt)
    if any(ps.normals is None for ps in parts):
        return None

    def side(src: np.ndarray, tgt: np.ndarray, idx: np.ndarray) -> float:
        return float(np.abs(np.einsum("ij,ij->i", src, tgt[idx])).mean())

    nc_acc = side(sets.acc_src.normals, sets.acc_tgt.normals, idx_acc)
    nc_comp = side(sets.comp_src.normals, sets.comp_tgt.normals, idx_comp)
    return 0.5 * (nc_acc + nc_comp)


def _record(protocol: str, params: dict, taus: Sequence[float], **metrics: Any) -> dict:
    out = {k: metrics.get(k) for k in RECORD_KEYS}
    out.update(protocol=protocol, protocol_params=params, tau=float(taus[0]))
    return out


def failed_record(reason: str, protocol: str, params: dict, taus: Sequence[float]) -> dict:
    """The record of an evaluation that could not run: distances inf, scores 0, status failed
    (the clamped figures inf too where the protocol has a clamp, else None)."""
    inf = math.inf
    dists = dict.fromkeys(("acc", "comp", "chamfer", "acc50", "acc95", "comp50", "comp95"), inf)
    if params.get("clamp_dist") is not None:
        dists.update(dict.fromkeys(("chamfer_clamped", "acc_clamped", "comp_clamped"), inf))
    return _record(
        protocol, params, taus, **dists, overall50=inf, overall95=inf,
        precision=0.0, recall=0.0, f1=0.0, f1_at={tau_key(t): 0.0 for t in sorted(taus)},
        normal_consistency=0.0, status="failed", reason=reason,
    )  # fmt: skip


def _distances(sets: protocols.Prepared):
    """Exact distances in both directions, each point set put in Morton order once (pred and GT
    appear twice)."""
    orders: dict[int, np.ndarray] = {}

    def order(points: np.ndarray) -> np.ndarray:
        if id(points) not in orders:
            orders[id(points)] = morton_order(points)
        return orders[id(points)]

    pairs = ((sets.acc_src, sets.acc_tgt), (sets.comp_src, sets.comp_tgt))
    return [nn_query(s.points, t.points, order(s.points), order(t.points)) for s, t in pairs]


def _combine(res: protocols.Resolved, acc: float, comp: float) -> float:
    return acc + comp if res.spec.chamfer == "sum" else (acc + comp) / 2


def _clamped(res: protocols.Resolved, d_acc: np.ndarray, d_comp: np.ndarray) -> dict:
    """The clamped figures: means of min(d, clamp_dist), None without a clamp. Bit for bit what a
    query bounded at clamp_dist gives (exact distances below the bound, the bound beyond): what
    results stored before 2026-12-17 report as acc / comp / chamfer (docs/metrics.md,
    "synthetic")."""
    clamp = res.knobs.get("clamp_dist")
    if clamp is None:
        return {}
    acc = float(np.minimum(d_acc, clamp).mean())
    comp = float(np.minimum(d_comp, clamp).mean())
    return {"acc_clamped": acc, "comp_clamped": comp, "chamfer_clamped": _combine(res, acc, comp)}


def _f1_at(res: protocols.Resolved, d_acc, d_comp, pred: PointSet, gt: PointSet) -> dict:
    """F-score at every τ. TnT's voxel size follows each τ (the official EvaluateHisto is run
    with voxel τ/2 for its τ), so under `tnt` without a fixed `voxel` every other τ gets its own
    down-sampling and distances; elsewhere all τ share one set of distances."""
    out = {}
    for t in res.taus:
        if t == res.taus[0] or not res.knobs.get("voxel_per_tau"):
            out[t] = precision_recall_f1(d_acc, d_comp, t)[2]
            continue
        sets_t = protocols.prepare(pred, gt, res, gt_sampled=True, voxel=t / 2.0)
        if any(len(ps.points) == 0 for ps in sets_t[:4]):
            out[t] = 0.0
            continue
        (da, _), (dc, _) = _distances(sets_t)
        out[t] = precision_recall_f1(da, dc, t)[2]
    return {tau_key(t): out[t] for t in sorted(res.taus)}


def _metrics(
    sets: protocols.Prepared,
    res: protocols.Resolved,
    percentiles: bool,
    inputs: tuple,
    distances: list | None = None,
) -> dict:
    """The record of prepared point sets; `distances` ((d_acc, idx_acc), (d_comp, idx_comp)) when
    they are known already (a subset of another evaluation's, see evaluate_mesh_and_visible)."""
    (d_acc, idx_acc), (d_comp, idx_comp) = distances or _distances(sets)
    acc, comp = _cut_mean(d_acc, sets.max_dist), _cut_mean(d_comp, sets.max_dist)
    if math.isinf(acc) or math.isinf(comp):
        side = "prediction" if math.isinf(acc) else "ground-truth"
        reason = f"no {side} point is closer than max_dist={sets.max_dist} to the other surface"
        return failed_record(reason, res.spec.name, res.params, res.taus)
    p, r, f = precision_recall_f1(d_acc, d_comp, res.taus[0])
    rule = res.spec.share_rule
    a50, a95 = _trimmed_means(d_acc, P_AVERAGES, rule)
    c50, c95 = _trimmed_means(d_comp, P_AVERAGES, rule)
    rec = _record(
        res.spec.name, res.params, res.taus,
        acc=acc, comp=comp, chamfer=_combine(res, acc, comp),
        precision=p, recall=r, f1=f, f1_at=_f1_at(res, d_acc, d_comp, *inputs),
        acc50=a50, acc95=a95, comp50=c50, comp95=c95,
        overall50=(a50 + c50) / 2, overall95=(a95 + c95) / 2,
        normal_consistency=_normal_consistency(sets, idx_acc, idx_comp), status="ok", reason="",
        **_clamped(res, d_acc, d_comp),
    )  # fmt: skip
    if percentiles:
        rec.update({f"acc_p{q}": percentile(d_acc, q, rule) for q in P_AVERAGES})
        rec.update({f"comp_p{q}": percentile(d_comp, q, rule) for q in P_AVERAGES})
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
    pred: PointSet,
    gt: PointSet,
    res: protocols.Resolved,
    gt_sampled: bool,
    percentiles: bool,
    distances: list | None = None,
) -> dict:
    pred = protocols.register(pred, gt, res)  # tnt refine=icp; the identity elsewhere
    sets = protocols.prepare(pred, gt, res, gt_sampled)
    res.params["points"] = {"pred": len(sets.acc_src.points), "gt": len(sets.comp_src.points)}
    res.params["points"].update(protocols.counted_points(gt, res))
    for ps, what in ((sets.acc_src, "prediction"), (sets.acc_tgt, "ground-truth"),
                     (sets.comp_src, "ground-truth"), (sets.comp_tgt, "prediction")):  # fmt: skip
        if len(ps.points) == 0:
            reason = f"no {what} points left after the {res.spec.name} protocol's filters"
            return failed_record(reason, res.spec.name, res.params, res.taus)
    return _metrics(sets, res, percentiles, (pred, gt), distances)


def evaluate_mesh_and_visible(
    mesh: MeshLike,
    gt: PointSet,
    obs: Any,
    n_points: int | None = None,
    seed: int = 0,
    taus: Sequence[float] | None = None,
) -> tuple[dict, dict]:
    """The `synthetic` record and the `synthetic-obs` one (obs: an eval.filters.SceneObs for
    these GT points) of one mesh, from one set of nearest-neighbour queries.

    The masked protocol's accuracy runs over the predicted points in the observed volume against
    all GT points, and its completeness over the seen GT points against all predicted points (the
    box prefilter keeps every point of a synthetic scene), so its distances are subsets of the
    unmasked ones. Where the box drops points the masked record is evaluated on its own. Both
    records equal two separate `evaluate_mesh` calls exactly (tests/test_eval_visible_record.py).
    """
    res = protocols.resolve("synthetic", taus, n_points, seed)
    res_v = protocols.resolve("synthetic-obs", taus, n_points, seed, obs=obs)
    pred_mesh = load_mesh(mesh)
    problem = mesh_problem(pred_mesh)
    if problem:
        return (
            failed_record(problem, "synthetic", res.params, res.taus),
            failed_record(problem, "synthetic-obs", res_v.params, res_v.taus),
        )
    pred = protocols.sample(pred_mesh, res, "pred")
    sets = protocols.prepare(pred, gt, res, gt_sampled=False)
    res.params["points"] = {"pred": len(pred.points), "gt": len(gt.points)}
    if len(pred.points) == 0 or len(gt.points) == 0:
        rec = _evaluate_sets(pred, gt, res, gt_sampled=False, percentiles=False)
        return rec, _evaluate_sets(pred, gt, res_v, gt_sampled=False, percentiles=False)
    (d_acc, i_acc), (d_comp, i_comp) = dists = _distances(sets)
    rec = _metrics(sets, res, False, (pred, gt), dists)
    in_box, in_obs, seen = protocols.obs_masks(pred, gt, res_v)
    if not in_box.all():
        return rec, _evaluate_sets(pred, gt, res_v, gt_sampled=False, percentiles=False)
    sub = [(d_acc[in_obs], i_acc[in_obs]), (d_comp[seen], i_comp[seen])]
    return rec, _evaluate_sets(pred, gt, res_v, False, False, distances=sub)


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
