"""Geometry against training time: cheap meshes at log-spaced training times, scored against a
fixed subsample of the ground truth (docs/recon.md, "Geometry against time").

A curve point extracts the zero level set at `curve.resolution` (marching cubes, no held-out
rendering), samples `curve.points` points on it (seeded) and scores them against the dataset's GT
points with the `synthetic` protocol. Its time goes to `cost.curve_s`, never to `train_s`, and it
reads the model without touching the training state (no random stream, no cached grid), so a run
trains the same with the curve on or off.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import torch
import trimesh

from recon.extract import NoSurface, extract_mesh
from recon.fields import Frame

__all__ = ["CURVE_KEYS", "CurveTracker", "curve_point", "format_curve", "gt_subsample"]

# the figures a curve point keeps (those the record has: the clamped twin only where the protocol
# gives one)
CURVE_KEYS = (
    "chamfer", "chamfer_clamped", "acc", "comp", "f1", "precision", "recall",
    "acc50", "acc95", "comp50", "comp95", "overall50", "overall95",
)  # fmt: skip


def gt_subsample(
    gt_points: np.ndarray | None, gt_mesh: Any, n: int, seed: int
) -> np.ndarray | None:
    """A fixed set of at most n GT surface points: a seeded subset of the dataset's GT points, else
    n seeded samples of its GT mesh; None without ground truth."""
    rng = np.random.default_rng([seed, 7])
    if gt_points is not None and len(gt_points) > 0:
        pts = np.asarray(gt_points, dtype=np.float64)
        return pts if len(pts) <= n else pts[np.sort(rng.choice(len(pts), n, replace=False))]
    if isinstance(gt_mesh, trimesh.Trimesh) and len(gt_mesh.faces) > 0:
        from eval.sampling import sample_uniform

        return sample_uniform(gt_mesh, n, seed=[seed, 7])[0]
    return None


def curve_point(
    sdf_fn: Callable[[torch.Tensor], torch.Tensor],
    frame: Frame,
    gt: np.ndarray,  # [M, 3] world units
    resolution: int,
    n_points: int,
    seed: int,
    device: str,
) -> dict[str, Any]:
    """The CURVE_KEYS of one cheap mesh of `sdf_fn`; {"status": "failed", "reason"} when the SDF
    has no surface in the box yet."""
    from eval.geometry import evaluate_points
    from eval.sampling import sample_uniform

    try:
        mesh = extract_mesh(sdf_fn, frame, resolution, keep_largest=False, device=device)
    except NoSurface as e:  # no zero crossing yet, or a non-finite SDF
        return {"status": "failed", "reason": str(e)}
    if len(mesh.faces) == 0 or mesh.area <= 0:
        return {"status": "failed", "reason": "the mesh has no area"}
    pts = sample_uniform(mesh, n_points, seed=[seed, 0])[0]
    rec = evaluate_points(pts, gt, protocol="synthetic", seed=seed)
    out: dict[str, Any] = {k: rec[k] for k in CURVE_KEYS if k in rec}
    out["status"] = rec["status"]
    if rec["status"] != "ok":
        out["reason"] = rec["reason"]
    return out


class CurveTracker:
    """When to take the next curve point, and the points taken so far (in log.jsonl order).

    `times` are training seconds: a point is taken at the first step that ends at or past the
    next time; `steps` (when given, instead of times) are step counts. One more point is taken at
    the end of training."""

    def __init__(
        self,
        times: Sequence[float],
        points: list[dict[str, Any]] | None = None,
        steps: Sequence[int] = (),
    ):
        self.times = sorted(float(t) for t in times)
        self.steps = sorted(int(s) for s in steps)
        self.points: list[dict[str, Any]] = list(points or [])
        self.seconds = 0.0  # evaluation time (cost.curve_s), outside train_s

    def due(self, steps_done: int, train_s: float) -> bool:
        """Whether a point is due after `steps_done` steps and `train_s` seconds."""
        if self.steps:
            return steps_done in self.steps and not self.at(steps_done)
        done = max((p["train_s"] for p in self.points), default=-math.inf)
        return any(done < t <= train_s for t in self.times)

    def at(self, step: int) -> bool:
        """True when a point was taken after `step` steps."""
        return any(p["step"] == step for p in self.points)

    def take(self, step: int, train_s: float, evaluate: Callable[[], dict[str, Any]]) -> dict:
        t0 = time.perf_counter()
        point = {"step": int(step), "train_s": float(train_s), **evaluate()}
        point["eval_s"] = time.perf_counter() - t0
        self.seconds += point["eval_s"]
        self.points.append(point)
        return point


def _cell(point: dict[str, Any], key: str, width: int, spec: str) -> str:
    v = point.get(key)
    return f"{v:>{width}{spec}}" if isinstance(v, (int, float)) else f"{'-':>{width}}"


def format_curve(points: Sequence[dict[str, Any]]) -> str:
    """The curve as a small text table (recon-train prints it at the end)."""
    if not points:
        return ""
    rows = [f"{'step':>6} {'train_s':>8} {'chamfer':>8} {'clamped':>8} {'f1':>6}"]
    for p in points:
        rows.append(
            f"{p['step']:>6} {p['train_s']:>8.1f} {_cell(p, 'chamfer', 8, '.4f')} "
            f"{_cell(p, 'chamfer_clamped', 8, '.4f')} {_cell(p, 'f1', 6, '.3f')}"
        )
    return "\n".join(rows)
