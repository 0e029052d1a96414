"""`python -m bench recon_quality`: NG+P, NG, AG+P and AG side by side on one scene, same budget.

Renders the scene once (default: the bundled csg-object, 128x128, 48 training views), trains each
variant with the default config plus its overrides in recon.config.VARIANTS (docs/design.md,
"Variants"), and reports per variant the geometry and image figures and the cost (train_s,
extract_s, steps/s, params), plus ratios against NG+P measured in this process. Budget: by
default every variant gets the training time NG+P took (its first in the list) as
train.time_limit_s, on top of the same step schedule, so a slower variant
(AG: double backward) stops early; --same-steps runs every schedule to the end instead, and
--time-limit S gives every variant S seconds. The 1-minute load average before and after each run
is recorded: the CPU may be shared with other work.

With `--before key=value ...`, NG+P is also trained with those overrides first (the defaults
before a change, e.g. `sampling.occupancy=false`), under its own full schedule, so that a change
is measured against its baseline in the same process. Every row carries `time_to`: the training
seconds at which its curve (metrics.json `curve`: 128^3 meshes against 100k GT points, taken at
log-spaced training times) first reaches each `--target` (chamfer_clamped<=X, chamfer<=X,
f1>=X), null when it never does; and `train_extract_s`.

    python -m bench recon_quality [--scene csg-object] [--variants NG+P NG AG+P AG]
        [--out DIR] [--same-steps | --time-limit S] [--set key=value ...] [--scene-set k=v ...]
        [--before key=value ...] [--target chamfer_clamped<=0.0185 ...]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path
from typing import Any

FIGURES = (
    "chamfer", "chamfer_clamped", "f1", "acc", "comp", "normal_consistency", "psnr", "ssim",
)  # fmt: skip
DEFAULT_TARGETS = ("chamfer_clamped<=0.0185", "f1>=0.72")
COSTS = (
    "train_s",
    "extract_s",
    "geometry_s",
    "eval_s",
    "steps",
    "steps_per_s",
    "params",
    "peak_mem_mb",
)


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m bench recon_quality")
    p.add_argument("--scene", default="csg-object")
    p.add_argument("--variants", nargs="+", default=["NG+P", "NG", "AG+P", "AG"])
    p.add_argument("--out", default=None, help="keep the runs here (default: a temporary dir)")
    p.add_argument("--time-limit", type=float, default=None, help="train.time_limit_s for all")
    p.add_argument("--same-steps", action="store_true", help="no time limit: full schedules")
    p.add_argument("--set", action="append", default=[], help="config override for all variants")
    p.add_argument("--scene-set", action="append", default=[], help="scene override")
    p.add_argument("--before", nargs="*", default=None, help="NG+P's baseline overrides")
    p.add_argument("--target", action="append", default=None, help="e.g. chamfer<=0.02")
    return p


def time_to(curve: list[dict[str, Any]], target: str) -> float | None:
    """Training seconds of the first curve point that meets `target` ("key<=x" or "key>=x").

    >>> time_to([{"train_s": 5, "f1": 0.5}, {"train_s": 9, "f1": 0.8}], "f1>=0.7")
    9
    """
    key, op, x = target.partition("<=") if "<=" in target else target.partition(">=")
    for point in curve:
        v = point.get(key)
        if isinstance(v, (int, float)) and (v <= float(x) if op == "<=" else v >= float(x)):
            return point["train_s"]
    return None


def _one(
    name: str, overrides: dict[str, Any], dataset: Any, out: Path, targets: list[str]
) -> dict[str, Any]:
    from recon.config import make_config
    from recon.train import train

    load0 = os.getloadavg()[0]
    t0 = time.perf_counter()
    res = train(make_config(overrides), dataset, out / name.replace("+", "p"), progress=False)
    wall = time.perf_counter() - t0
    m = res.metrics
    row: dict[str, Any] = {k: m.get(k) for k in FIGURES}
    row.update({k: m["cost"].get(k) for k in COSTS})
    cost = m["cost"]
    row["train_extract_s"] = (cost["train_s"] or 0.0) + (cost["extract_s"] or 0.0)
    row["time_to"] = {t: time_to(m.get("curve") or [], t) for t in targets}
    row.update(status=res.status, reason=res.reason, wall_s=wall, load_before=load0,
               load_after=os.getloadavg()[0])  # fmt: skip
    return row


def run(argv: list[str]) -> dict[str, Any]:
    import synthetic
    from recon.config import VARIANTS
    from schema import parse_override_args

    args = _parser().parse_args(argv)
    scene = synthetic.load_scene(args.scene, parse_override_args(args.scene_set) or None)
    t0 = time.perf_counter()
    dataset = synthetic.render(scene)
    render_s = time.perf_counter() - t0
    common = parse_override_args(args.set)
    if args.time_limit is not None:
        common["train.time_limit_s"] = args.time_limit
    out = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="recon_quality_"))
    targets = list(args.target or DEFAULT_TARGETS)
    rows: dict[str, Any] = {}
    if args.before is not None:
        before = {**common, **parse_override_args(args.before)}
        rows["NG+P (before)"] = _one("NGP-before", before, dataset, out, targets)
        print("NG+P (before)", {k: rows["NG+P (before)"][k] for k in ("chamfer", "f1", "train_s")},
              flush=True)  # fmt: skip
    for v in args.variants:
        budget = dict(common)
        if "NG+P" in rows and not args.same_steps and args.time_limit is None:
            budget["train.time_limit_s"] = rows["NG+P"]["train_s"]
        rows[v] = _one(v, {**VARIANTS[v], **budget}, dataset, out, targets)
        print(v, {k: rows[v][k] for k in ("chamfer", "f1", "psnr", "train_s", "status")},
              flush=True)  # fmt: skip
    mode = "same-steps" if args.same_steps else "time-limit" if args.time_limit else "same-time"
    import torch

    figures: dict[str, Any] = {"scene": args.scene, "render_s": render_s, "out": str(out),
                               "cpu_count": os.cpu_count(), "threads": torch.get_num_threads(),
                               "budget": mode, "targets": targets, "variants": rows}  # fmt: skip
    ref = rows.get("NG+P")
    if ref is not None:
        for v, r in rows.items():
            for k in ("chamfer", "chamfer_clamped", "f1", "train_s", "train_extract_s"):
                if isinstance(r.get(k), float) and isinstance(ref.get(k), float) and ref[k]:
                    figures[f"{v}/{k}_ratio_vs_NG+P"] = r[k] / ref[k]
    return figures
