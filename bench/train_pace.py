"""`python -m bench train_pace`: the training time of two or more configs, side by side.

Each config gets its own model, optimiser and ray bank (recon.train's set-up, with
model.size=auto resolved as `recon-train` resolves it) and runs the whole step schedule. The
configs take turns, `--block` steps each, so that drift of a shared machine hits them alike;
a block of several steps keeps one model's tables in the cache while it runs, as in a real run.
Per config: the training seconds (the sum of its step times, which is what cost.train_s counts),
the same per quarter of the schedule (coarse-to-fine activates levels as it goes, so the step
cost changes), the parameters, and the ratios to the first config. Nothing is extracted or
evaluated: the accuracy of a config is its matrix runs'. The load averages before and after are
recorded (the machine may be shared).

    python -m bench train_pace [--scene csg-object] [--scene-set key=value ...] [--steps N]
        [--block 10] [--seed 0] [--threads N] [--config NAME=key=value,key=value ...]

Default configs: `default` (the recon defaults) and `auto` (model.size=auto).
"""

from __future__ import annotations

import argparse
import os
import time
from typing import Any

from bench._configs import parse_configs

DEFAULT_CONFIGS = {"default": {}, "auto": {"model.size": "auto"}}


def race(
    configs: dict[str, dict[str, Any]], dataset: Any, steps: int | None, block: int, seed: int
) -> dict[str, Any]:
    """Train every config on `dataset` in turns of `block` steps; the figures of each."""
    from recon import capacity
    from recon import train as rt
    from recon.config import make_config
    from recon.model import count_params

    runs = {}
    for name, over in configs.items():
        cfg = make_config({"seed": seed, "curve.enabled": False, **over})
        cfg, auto = capacity.resolve(cfg, dataset)
        run, _ = rt._setup(cfg, dataset, rt.resolve_device(cfg.device), None)
        runs[name] = (cfg, run, auto)
    total = steps if steps is not None else next(iter(runs.values()))[0].train.steps
    if any(cfg.train.steps < total for cfg, _, _ in runs.values()):
        raise SystemExit(f"--steps {total} is past the schedule of a config")
    secs = {name: [0.0] * 4 for name in runs}  # per quarter of the schedule
    for start in range(0, total, block):
        for name, (cfg, run, _) in runs.items():
            for step in range(start, min(start + block, total)):
                t0 = time.perf_counter()
                rt._step(cfg, run, step, rt._syncs(cfg, run, step))
                secs[name][4 * step // total] += time.perf_counter() - t0
    first = next(iter(runs))
    out: dict[str, Any] = {}
    for name, (_, run, auto) in runs.items():
        train_s = sum(secs[name])
        out[name] = {
            "train_s": round(train_s, 2),
            "quarters_s": [round(s, 2) for s in secs[name]],
            "params": count_params(run.model),
            "chosen": None if auto is None else auto.chosen,
        }
    base = out[first]
    for name in runs:
        out[name]["vs_" + first] = {
            "train_s": round(out[name]["train_s"] / base["train_s"], 4),
            "quarters_s": [
                round(a / b, 4) for a, b in zip(out[name]["quarters_s"], base["quarters_s"])
            ],
            "params": round(out[name]["params"] / base["params"], 4),
        }
    out["steps"], out["block"] = total, block
    return out


def run(argv: list[str]) -> dict[str, Any]:
    import torch

    import synthetic
    from schema import parse_override_args

    p = argparse.ArgumentParser(prog="python -m bench train_pace")
    p.add_argument("--scene", default="csg-object")
    p.add_argument("--scene-set", action="append", default=[], help="scene override key=value")
    p.add_argument("--steps", type=int, default=None, help="default: the schedule's train.steps")
    p.add_argument("--block", type=int, default=10, help="steps per turn")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--config", action="append", default=[], help="NAME=key=value,key=value")
    p.add_argument("--threads", type=int, default=None, help="torch threads (default: torch's)")
    args = p.parse_args(argv)
    if args.threads is not None:
        torch.set_num_threads(args.threads)
    if args.block < 1 or (args.steps is not None and args.steps < 1):
        raise SystemExit("--block and --steps take a positive number")
    configs = parse_configs(args.config) if args.config else DEFAULT_CONFIGS
    scene = synthetic.load_scene(args.scene, parse_override_args(args.scene_set) or None)
    dataset = synthetic.render(scene)
    load_before = os.getloadavg()
    out = race(configs, dataset, args.steps, args.block, args.seed)
    out.update(
        scene=args.scene,
        seed=args.seed,
        threads=torch.get_num_threads(),
        loadavg=[round(x, 2) for x in (*load_before, *os.getloadavg())],
    )
    return out
