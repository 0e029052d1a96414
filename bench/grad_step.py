"""`python -m bench grad_step`: the cost of one training step per gradient mode, side by side.

NG (4-tap numerical), AG with forward-mode jets (grad.analytic_impl=forward, the default) and AG
with autograd double backward (the reference twin), all with the Laplacian (curvature loss on),
on the default scene and batch, at a given step of the schedule (all levels active by default).
Modes are interleaved round by round, and each figure is the median over rounds, so drift of a
shared machine hits them alike; ratios are against NG.

    python -m bench grad_step [--scene csg-object] [--step 1000] [--rounds 5] [--steps-per-round 4]
"""

from __future__ import annotations

import argparse
import statistics
import time
from typing import Any

MODES = {
    "NG": {},
    "AG-forward": {"grad.mode": "analytic", "grad.analytic_impl": "forward"},
    "AG-autograd": {"grad.mode": "analytic", "grad.analytic_impl": "autograd"},
}


def run(argv: list[str]) -> dict[str, Any]:
    import torch

    import synthetic
    from recon import train as rt
    from recon.config import make_config

    p = argparse.ArgumentParser(prog="python -m bench grad_step")
    p.add_argument("--scene", default="csg-object")
    p.add_argument("--step", type=int, default=1000)
    p.add_argument("--rounds", type=int, default=5)
    p.add_argument("--steps-per-round", type=int, default=4)
    args = p.parse_args(argv)
    ds = synthetic.render(synthetic.load_scene(args.scene))
    runs = {}
    for name, ov in MODES.items():
        cfg = make_config({**ov, "device": "cpu"})
        run_, _ = rt._setup(cfg, ds, torch.device("cpu"), None)
        rt._step(cfg, run_, args.step)  # warm-up: allocations, the SDF-grid refresh
        runs[name] = (cfg, run_)
    times: dict[str, list[float]] = {k: [] for k in MODES}
    for _ in range(args.rounds):
        for name, (cfg, run_) in runs.items():
            t0 = time.perf_counter()
            for k in range(args.steps_per_round):
                rt._step(cfg, run_, args.step + 1 + k)  # not a multiple of grid_every: no refresh
            times[name].append((time.perf_counter() - t0) / args.steps_per_round)
    med = {k: statistics.median(v) for k, v in times.items()}
    out: dict[str, Any] = {
        "scene": args.scene,
        "step": args.step,
        "threads": torch.get_num_threads(),
    }
    out.update({f"{k}_s_per_step": v for k, v in med.items()})
    out.update({f"{k}_vs_NG": v / med["NG"] for k, v in med.items()})
    out["autograd_vs_forward"] = med["AG-autograd"] / med["AG-forward"]
    return out
