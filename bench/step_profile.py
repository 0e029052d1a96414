"""`python -m bench step_profile`: where the time of one training step goes, side by side.

Trains a few steps of each config on the default scene from the same state (the fresh model, or
a checkpoint of a trained run with --checkpoint DIR, whose occupancy grid is then the trained
one), then profiles `--steps` steps with torch.profiler and sums the CPU time of the step's named
scopes (recon/model.py, recon/train.py): sampling, SDF with its derivatives (the samples and the
finite-difference taps), colour, the rest of the forward pass (opacities, compositing, losses),
backward and optimiser. Figures are milliseconds per step and shares of the step; configs run in
one process, so their ratio holds on a shared machine.

    python -m bench step_profile [--checkpoint DIR] [--step 1300] [--steps 5]
        [--config NAME=key=value,key=value ...]
"""

from __future__ import annotations

import argparse
import time
from typing import Any

from bench._configs import parse_configs

SCOPES = ("sampling", "sdf_and_derivatives", "color", "forward", "backward", "optimizer")
DEFAULT_CONFIGS = {
    "before": {"sampling.occupancy": False},
    "occupancy": {"sampling.occupancy": True},
}


def _profile(cfg: Any, run: Any, step: int, n: int) -> dict[str, float]:
    import torch
    from torch.profiler import ProfilerActivity, profile

    from recon import train as rt

    t0 = time.perf_counter()
    with profile(activities=[ProfilerActivity.CPU]) as prof:
        for i in range(n):
            rt._step(cfg, run, step + i)
    wall = (time.perf_counter() - t0) / n
    ev = {e.key: e.cpu_time_total / 1e3 / n for e in prof.key_averages() if e.key in SCOPES}
    ms = {k: ev.get(k, 0.0) for k in SCOPES}
    inner = ms["sampling"] + ms["sdf_and_derivatives"] + ms["color"]
    ms["forward_rest"] = ms.pop("forward") - inner  # opacities, compositing, the losses
    ms["step"] = wall * 1e3
    del torch
    return ms


def run(argv: list[str]) -> dict[str, Any]:
    import torch

    import synthetic
    from recon import train as rt
    from recon.config import make_config
    from recon.schedule import step_state

    p = argparse.ArgumentParser(prog="python -m bench step_profile")
    p.add_argument("--scene", default="csg-object")
    p.add_argument("--checkpoint", default=None, help="a run folder with checkpoint.pt")
    p.add_argument("--step", type=int, default=1301, help="the schedule's step (not a refresh)")
    p.add_argument("--steps", type=int, default=5)
    p.add_argument("--config", action="append", default=[], help="NAME=key=value,key=value")
    args = p.parse_args(argv)
    configs = parse_configs(args.config) if args.config else DEFAULT_CONFIGS
    ds = synthetic.render(synthetic.load_scene(args.scene))
    state = None
    if args.checkpoint:
        state = torch.load(f"{args.checkpoint}/checkpoint.pt", weights_only=False)
    out: dict[str, Any] = {
        "scene": args.scene,
        "threads": torch.get_num_threads(),
        "step": args.step,
    }
    for name, over in configs.items():
        cfg = make_config(over)
        run_, _ = rt._setup(cfg, ds, torch.device("cpu"), None)
        if state is not None:
            run_.model.load_state_dict(state["model"])
            run_.hit_frac = float(state.get("hit_frac", 1.0))
        run_.model.update_sampler(step_state(cfg, args.step), args.step, force=True)
        for i in range(2):
            rt._step(cfg, run_, args.step - 3 + i)  # warm-up (allocations, the hit share)
        ms = _profile(cfg, run_, args.step, args.steps)
        out[name] = {k: round(v, 2) for k, v in ms.items()}
        out[name]["shares"] = {k: round(v / ms["step"], 3) for k, v in ms.items() if k != "step"}
        print(name, out[name], flush=True)
    first = next(iter(configs))
    for name in configs:
        out[f"{name}_vs_{first}"] = out[name]["step"] / out[first]["step"]
    return out
