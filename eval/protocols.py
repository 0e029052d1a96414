"""Evaluation protocols: how point sets are drawn and filtered before the distances are taken.

Every result records the protocol by name (`protocol`) and its resolved parameters
(`protocol_params`), because evaluation details alone reorder rankings (nerfbaselines showed it;
docs/design.md, "Metrics").

- synthetic: this project's default, scene units; uniform sampling, no filter, no clamp (a
  clamped figure under its own keys).
- synthetic-obs: synthetic restricted to what the training cameras saw: GT points seen by ≥ k
  cameras (completeness) and predicted points in the observed volume (accuracy, DTU's culling).
- dtu: DTU's MATLAB evaluation and its Python port (DTUeval-python eval.py); subdivision
  sampling, radius thinning, observation mask, ground plane, outlier cut.
- tnt: Tanks and Temples python_toolbox (evaluation.py, run.py); uniform sampling, crop box,
  voxel τ/2 per τ, optional ICP refinement (refine=icp).
- urban: UrbanScene3D evaluate_model.cpp; uniform sampling, no filter, Chamfer = acc + comp,
  the official p % index.

docs/metrics.md describes each one against its official tool.
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, NamedTuple

import numpy as np
import trimesh

from eval import filters
from eval.sampling import PointSet, sample_dtu_oriented, sample_uniform

__all__ = ["ProtocolSpec", "Resolved", "Prepared", "PROTOCOLS", "resolve", "sample", "prepare"]
__all__ += ["register", "counted_points"]

SYNTHETIC_TAUS = (0.01, 0.005, 0.02)  # scene units; the first is the primary τ
DTU_TAUS_MM = (1.0, 0.5, 2.0)  # millimetres, DTU's unit


@dataclass(frozen=True)
class ProtocolSpec:
    """A protocol's fixed choices and its tunable knobs (defaults)."""

    name: str
    follows: str  # the official tool whose semantics it reproduces
    default_taus: tuple[float, ...]
    sampling: Literal["uniform", "dtu"]
    chamfer: Literal["mean", "sum"]  # (acc + comp) / 2, or UrbanScene3D's acc + comp
    knobs: dict[str, Any] = field(default_factory=dict)
    share_rule: Literal["floor", "urban"] = "floor"  # the p % index (eval.geometry._share_count)


PROTOCOLS: dict[str, ProtocolSpec] = {
    "synthetic": ProtocolSpec(
        "synthetic",
        "surfbench docs/metrics.md",
        SYNTHETIC_TAUS,
        "uniform",
        "mean",
        # clamp_dist: the clamp of chamfer_clamped / acc_clamped / comp_clamped only (means of
        # min(d, clamp_dist)); acc, comp, chamfer and the p % Averages are unclamped.
        {"clamp_dist": 0.1},
    ),
    "synthetic-obs": ProtocolSpec(
        "synthetic-obs",
        "surfbench docs/metrics.md (observation mask after DTU's ObsMask)",
        SYNTHETIC_TAUS,
        "uniform",
        "mean",
        # k: cameras that must see a GT point / a voxel; voxel, margin: the observed volume's
        # voxel size and how far behind the first surface it reaches; obs: the eval.filters.
        # SceneObs that synthetic.visibility built with those voxel and margin values.
        {"clamp_dist": 0.1, "k": 2, "voxel": 0.02, "margin": 0.05, "obs": None},
    ),
    "dtu": ProtocolSpec(
        "dtu",
        "DTU MVS evaluation (MATLAB) / DTUeval-python eval.py",
        DTU_TAUS_MM,
        "dtu",
        "mean",
        # spacing: subdivision density; thin: the port's downsample_density; max_dist: outlier
        # cut; patch: the −patch/+2·patch box prefilter used with an observation mask.
        {
            "spacing": 0.2,
            "thin": 0.2,
            "max_dist": 20.0,
            "patch": 60.0,
            "obs_mask": None,
            "plane": None,
        },
    ),
    "tnt": ProtocolSpec(
        "tnt",
        "Tanks and Temples python_toolbox evaluation.py",
        SYNTHETIC_TAUS,
        "uniform",
        "mean",
        # voxel None → τ/2 of each τ, as run.py calls EvaluateHisto; refine "icp": run.py's
        # three-stage point-to-point ICP with scale before evaluating
        {"crop": None, "voxel": None, "refine": None},
    ),
    "urban": ProtocolSpec(
        "urban",
        "UrbanScene3D evaluate_model.cpp",
        SYNTHETIC_TAUS,
        "uniform",
        "sum",
        share_rule="urban",
    ),
}

DEFAULT_POINTS = 1_000_000


class Resolved(NamedTuple):
    """A protocol with every parameter fixed: `params` is what a result records (JSON-safe)."""

    spec: ProtocolSpec
    taus: tuple[float, ...]
    n_points: int | None
    seed: int
    knobs: dict[str, Any]  # values as used (arrays, ObsMask)
    params: dict[str, Any]


class Prepared(NamedTuple):
    """Point sets whose nearest-neighbour distances define the metrics.

    acc = d(acc_src → acc_tgt) (prediction → GT); comp = d(comp_src → comp_tgt) (GT → prediction).
    They differ only in DTU, where accuracy uses the obs-masked prediction and completeness the
    GT above the ground plane matched against the box-filtered prediction.
    """

    acc_src: PointSet
    acc_tgt: PointSet
    comp_src: PointSet
    comp_tgt: PointSet
    max_dist: float | None  # outlier cut on the mean distances (strict <), None: no cut


def _check_taus(taus: Any, default: tuple[float, ...]) -> tuple[float, ...]:
    if taus is None:
        return default
    if np.isscalar(taus):
        taus = [taus]
    try:
        out = tuple(float(t) for t in taus)
    except (TypeError, ValueError):
        out = ()
    if not out or not all(np.isfinite(t) and t > 0 for t in out):
        raise ValueError(f"taus must be finite thresholds > 0, got {list(taus)}")
    return tuple(dict.fromkeys(out))  # keep order, drop repeats


def _check_knobs(spec: ProtocolSpec, kwargs: dict[str, Any]) -> dict[str, Any]:
    unknown = [k for k in kwargs if k not in spec.knobs]
    if unknown:
        key = unknown[0]
        near = difflib.get_close_matches(key, list(spec.knobs), n=1)
        hint = f"; did you mean {near[0]!r}?" if near else ""
        known = ", ".join(spec.knobs) or "none"
        raise ValueError(f"protocol {spec.name!r} has no parameter {key!r}{hint} (known: {known})")
    knobs = {**spec.knobs, **kwargs}
    for key in ("spacing", "thin", "patch", "voxel", "max_dist", "clamp_dist", "margin"):
        value = knobs.get(key)
        if value is None or key not in spec.knobs:
            continue
        try:
            number = float(value)
        except (TypeError, ValueError):
            number = float("nan")
        if isinstance(value, bool) or not (np.isfinite(number) and number > 0):
            raise ValueError(f"protocol {spec.name!r}: {key} must be a number > 0, got {value!r}")
        knobs[key] = number
    k = knobs.get("k")
    if "k" in spec.knobs and (isinstance(k, bool) or not isinstance(k, int) or k < 1):
        raise ValueError(f"protocol {spec.name!r}: k must be an integer >= 1 (cameras), got {k!r}")
    refine = knobs.get("refine")
    if "refine" in spec.knobs and refine not in (None, "icp", "icp-official"):
        raise ValueError(
            f"protocol {spec.name!r}: refine must be 'icp', 'icp-official' or unset, got {refine!r}"
        )
    return knobs


def _load_knob_files(knobs: dict[str, Any]) -> dict[str, Any]:
    """Paths to the official DTU files become arrays; arrays are checked for shape."""
    knobs = dict(knobs)
    obs = knobs.get("obs_mask")
    if isinstance(obs, (str, Path)):
        knobs["obs_mask"] = filters.load_obs_mask(obs)
    elif obs is not None and not isinstance(obs, filters.ObsMask):
        raise ValueError("obs_mask must be a path to ObsMask*.mat/.npz or an eval.filters.ObsMask")
    obs = knobs.get("obs_mask")
    if obs is not None and (
        np.ndim(obs.mask) != 3 or np.shape(obs.bb) != (2, 3) or not float(obs.res) > 0
    ):
        raise ValueError("obs_mask needs a 3-D ObsMask, BB of shape [2, 3] and Res > 0")
    plane = knobs.get("plane")
    if isinstance(plane, (str, Path)):
        knobs["plane"] = filters.load_plane(plane)
    elif plane is not None:
        knobs["plane"] = np.asarray(plane, dtype=np.float64).reshape(-1)
        if knobs["plane"].shape != (4,):
            raise ValueError(f"plane must have 4 coefficients (a, b, c, d), got {plane!r}")
    obs = knobs.get("obs")
    if obs is not None and not isinstance(obs, filters.SceneObs):
        raise ValueError(
            "protocol 'synthetic-obs' needs obs=eval.filters.SceneObs(*synthetic.visibility."
            f"scene_obs(scene, gt_points)), got {type(obs).__name__}"
        )
    crop = knobs.get("crop")
    if crop is not None:
        knobs["crop"] = np.asarray(crop, dtype=np.float64).reshape(-1)
        if knobs["crop"].shape != (6,) or np.any(knobs["crop"][:3] > knobs["crop"][3:]):
            raise ValueError(f"crop must be [[xmin, ymin, zmin], [xmax, ymax, zmax]], got {crop!r}")
        knobs["crop"] = knobs["crop"].reshape(2, 3)
    return knobs


def _json_knob(value: Any, raw: Any) -> Any:
    if value is None:
        return None
    if isinstance(value, filters.SceneObs):
        return {"key": value.key, "shape": list(value.counts.shape),
                "bb": np.asarray(value.bb).tolist(), "res": value.res, "margin": value.margin,
                "gt_points": len(value.gt_counts)}  # fmt: skip
    if isinstance(value, filters.ObsMask):
        src = str(raw) if isinstance(raw, (str, Path)) else "array"
        return {
            "source": src,
            "shape": list(value.mask.shape),
            "bb": np.asarray(value.bb).tolist(),
            "res": value.res,
        }
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (bool, int, np.integer)):
        return value if isinstance(value, bool) else int(value)
    return float(value) if isinstance(value, (int, float, np.number)) else str(value)


def _check_obs(knobs: dict[str, Any]) -> None:
    obs = knobs["obs"]
    if obs is None:
        raise ValueError(
            "protocol 'synthetic-obs' needs obs=eval.filters.SceneObs(*synthetic.visibility."
            "scene_obs(scene, gt_points, voxel, margin))"
        )
    for key in ("voxel", "margin"):
        built = obs.res if key == "voxel" else obs.margin
        if not np.isclose(built, knobs[key], rtol=1e-9, atol=0):
            raise ValueError(
                f"protocol 'synthetic-obs': {key}={knobs[key]} but obs was built with "
                f"{key}={built}; pass the same value to both"
            )


def resolve(
    name: str, taus: Any = None, n_points: int | None = None, seed: int = 0, **kwargs: Any
) -> Resolved:
    """Validate a protocol name and its parameters; raises ValueError naming the bad one."""
    if name not in PROTOCOLS:
        near = difflib.get_close_matches(str(name), list(PROTOCOLS), n=1)
        hint = f"; did you mean {near[0]!r}?" if near else ""
        raise ValueError(f"unknown protocol {name!r}{hint} (known: {', '.join(PROTOCOLS)})")
    spec = PROTOCOLS[name]
    taus_ = _check_taus(taus, spec.default_taus)
    if spec.sampling == "dtu":
        if n_points is not None:
            raise ValueError(
                "n_points does not apply to the dtu protocol: it samples by subdivision "
                "at `spacing`"
            )
    else:
        n_points = DEFAULT_POINTS if n_points is None else int(n_points)
        if n_points < 1:
            raise ValueError(f"n_points must be >= 1, got {n_points}")
    knobs = _load_knob_files(_check_knobs(spec, kwargs))
    if spec.name == "tnt" and knobs["voxel"] is None:
        knobs["voxel"] = taus_[0] / 2.0
        knobs["voxel_per_tau"] = True  # every τ of f1_at gets voxel τ/2, as the official tool
    if spec.name == "synthetic-obs":
        _check_obs(knobs)
    params: dict[str, Any] = {
        "follows": spec.follows,
        "sampling": spec.sampling,
        "n_points": n_points,
        "seed": int(seed),
        "taus": list(taus_),
        "chamfer": "acc + comp" if spec.chamfer == "sum" else "(acc + comp) / 2",
    }
    params.update({k: _json_knob(v, kwargs.get(k)) for k, v in knobs.items()})
    return Resolved(spec, taus_, n_points, int(seed), knobs, params)


def sample(geom: trimesh.Trimesh, res: Resolved, side: Literal["pred", "gt"]) -> PointSet:
    """Sample a mesh as the protocol says; pred and GT draw from independent seeded streams."""
    if res.spec.sampling == "dtu":
        return PointSet(*sample_dtu_oriented(geom, res.knobs["spacing"]))
    stream = 0 if side == "pred" else 1
    return PointSet(*sample_uniform(geom, res.n_points, seed=[res.seed, stream]))


def _take(ps: PointSet, index: np.ndarray) -> PointSet:
    return PointSet(ps.points[index], None if ps.normals is None else ps.normals[index])


def _dtu_thin(ps: PointSet, res: Resolved, stream: int) -> PointSet:
    """The port shuffles (unseeded) and then thins greedily; we shuffle with the run's seed."""
    order = np.random.default_rng([res.seed, stream]).permutation(len(ps.points))
    ps = _take(ps, order)
    return _take(ps, filters.thin_radius(ps.points, res.knobs["thin"]))


def _prepare_dtu(pred: PointSet, gt: PointSet, res: Resolved, gt_sampled: bool) -> Prepared:
    k = res.knobs
    pred = _dtu_thin(pred, res, stream=2)
    if gt_sampled:  # a GT mesh is sampled like the prediction; given STL points are used as is
        gt = _dtu_thin(gt, res, stream=3)
    pred_in, pred_obs = pred, pred
    if k["obs_mask"] is not None:
        in_box, in_obs = filters.obs_mask_filter(pred.points, k["obs_mask"], k["patch"])
        pred_in, pred_obs = _take(pred, in_box), _take(pred, in_obs)
    gt_above = gt if k["plane"] is None else _take(gt, filters.above_plane(gt.points, k["plane"]))
    return Prepared(pred_obs, gt, gt_above, pred_in, k["max_dist"])


def _prepare_tnt(pred: PointSet, gt: PointSet, res: Resolved, voxel: float) -> Prepared:
    k = res.knobs
    if k["crop"] is not None:
        pred = _take(pred, filters.crop_box(pred.points, k["crop"]))
        gt = _take(gt, filters.crop_box(gt.points, k["crop"]))
    pred = PointSet(*filters.voxel_downsample(pred.points, pred.normals, voxel))
    gt = PointSet(*filters.voxel_downsample(gt.points, gt.normals, voxel))
    return Prepared(pred, gt, gt, pred, None)


def obs_masks(pred: PointSet, gt: PointSet, res: Resolved) -> tuple[np.ndarray, ...]:
    """synthetic-obs's culling as masks: in_box [N] and in_obs [N] of the prediction (DTU's
    obs_mask_filter), seen [M] of the GT (counted by ≥ k cameras)."""
    k, obs = res.knobs["k"], res.knobs["obs"]
    in_box, in_obs = filters.obs_mask_filter(pred.points, obs.obs_mask(k), res.knobs["margin"])
    return in_box, in_obs, _gt_seen(gt, res)


def _prepare_obs(pred: PointSet, gt: PointSet, res: Resolved) -> Prepared:
    """DTU's culling with the scene's observation data: accuracy over the predicted points in
    the observed volume (against all GT points), completeness over the GT points seen by ≥ k
    cameras (against the box-filtered prediction, as DTU's `data_in`)."""
    in_box, in_obs, seen = obs_masks(pred, gt, res)
    return Prepared(_take(pred, in_obs), gt, _take(gt, seen), _take(pred, in_box), None)


def _gt_seen(gt: PointSet, res: Resolved) -> np.ndarray:
    obs = res.knobs["obs"]
    if len(obs.gt_counts) != len(gt.points):
        raise ValueError(
            f"protocol 'synthetic-obs': obs holds camera counts for {len(obs.gt_counts)} GT "
            f"points but the ground truth has {len(gt.points)}; build obs for these points "
            "(synthetic.visibility.scene_obs(scene, gt_points))"
        )
    return obs.gt_counts >= res.knobs["k"]


def counted_points(gt: PointSet, res: Resolved) -> dict[str, Any]:
    """Extra point counts a record keeps: under synthetic-obs the GT total and the share of GT
    points that count (gt_fraction)."""
    if res.spec.name != "synthetic-obs":
        return {}
    seen = int(_gt_seen(gt, res).sum())
    return {"gt_total": len(gt.points), "gt_fraction": seen / len(gt.points)}


def register(pred: PointSet, gt: PointSet, res: Resolved) -> PointSet:
    """tnt with refine=icp: the prediction moved by run.py's registration refinement (recorded
    in protocol_params.icp); every other case returns `pred` unchanged."""
    refine = res.knobs.get("refine")
    if res.spec.name != "tnt" or refine is None:
        return pred
    from eval.registration import refine_icp

    official = refine == "icp-official"
    found = refine_icp(pred.points, gt.points, res.taus[0], res.knobs["crop"], official)
    if found is None:  # nothing in the crop box: the filters then fail the record
        res.params["icp"] = None
        return pred
    res.params["icp"] = found.record()
    return PointSet(*found.apply(pred.points, pred.normals))


def prepare(
    pred: PointSet, gt: PointSet, res: Resolved, gt_sampled: bool, voxel: float | None = None
) -> Prepared:
    """Apply the protocol's filters to sampled (or given) point sets. `voxel` overrides tnt's
    voxel size (the per-τ F-scores)."""
    if res.spec.name == "dtu":
        return _prepare_dtu(pred, gt, res, gt_sampled)
    if res.spec.name == "tnt":
        return _prepare_tnt(pred, gt, res, res.knobs["voxel"] if voxel is None else voxel)
    if res.spec.name == "synthetic-obs":
        return _prepare_obs(pred, gt, res)
    return Prepared(pred, gt, gt, pred, None)
