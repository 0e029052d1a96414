"""`python -m bench recon_quality`: NG+P, NG, AG+P and AG side by side on one scene, same budget.

Renders the scene once (default: the bundled csg-object, 128x128, 48 training views), trains each
variant with the default config plus its DESIGN.md overrides, and reports per variant the geometry
and image figures and the cost (train_s, extract_s, steps/s, params), plus ratios against NG+P
measured in this process. Budget: by default every variant gets the training time NG+P took (its
first in the list) as train.time_limit_s, on top of the same step schedule, so a slower variant
(AG: double backward) stops early; --same-steps runs every schedule to the end instead, and
--time-limit S gives every variant S seconds. The 1-minute load average before and after each run
is recorded: the CPU may be shared with other work.

    python -m bench recon_quality [--scene csg-object] [--variants NG+P NG AG+P AG]
        [--out DIR] [--same-steps | --time-limit S] [--set key=value ...] [--scene-set k=v ...]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path
from typing import Any

FIGURES = ("chamfer", "f1", "acc", "comp", "normal_consistency", "psnr", "ssim")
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
    return p


def _one(name: str, overrides: dict[str, Any], dataset: Any, out: Path) -> dict[str, Any]:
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
    rows: dict[str, Any] = {}
    for v in args.variants:
        budget = dict(common)
        if rows and not args.same_steps and args.time_limit is None:
            budget["train.time_limit_s"] = next(iter(rows.values()))["train_s"]
        rows[v] = _one(v, {**VARIANTS[v], **budget}, dataset, out)
        print(v, {k: rows[v][k] for k in ("chamfer", "f1", "psnr", "train_s", "status")},
              flush=True)  # fmt: skip
    mode = "same-steps" if args.same_steps else "time-limit" if args.time_limit else "same-time"
    figures: dict[str, Any] = {"scene": args.scene, "render_s": render_s, "out": str(out),
                               "cpu_count": os.cpu_count(), "budget": mode,
                               "variants": rows}  # fmt: skip
    ref = rows.get("NG+P")
    if ref is not None:
        for v, r in rows.items():
            for k in ("chamfer", "f1", "train_s"):
                if isinstance(r.get(k), float) and isinstance(ref.get(k), float) and ref[k]:
                    figures[f"{v}/{k}_ratio_vs_NG+P"] = r[k] / ref[k]
    return figures
