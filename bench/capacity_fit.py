"""`python -m bench capacity_fit [--scene S] [--log2 11,12,...] [--steps N]`: how small a hash
table still holds a scene's surface.

Not a reconstruction: the SDF network (recon/fields.py, today's MLP) is fitted directly to the
scene's exact SDF near its surface, so that what is measured is the grid's capacity alone, with
no photometric ambiguity in the way. The baseline is today's default encoding (16 → 256,
8 levels, 2^15); each candidate has the finest resolution and level count model.size=auto picks
for the scene (recon/capacity.py) and one table size of the list. Every model gets the same
points, steps and seed. Figures: per model the mean and 90th percentile of |f − f*| at held-out
points on the exact surface (world units, i.e. how far the fitted zero level lies from the
surface), their ratio to the baseline's, the table's load (surface vertices per entry, the
estimate of recon/capacity.py) and the parameter count of the SDF grid.
"""

from __future__ import annotations

import argparse
import time

import torch
from torch import Tensor

from recon.capacity import resolve
from recon.config import EncodingConfig, SDFConfig, make_config
from recon.fields import Frame, SDFNetwork


def _surface_points(sdf, frame: Frame, n: int, gen: torch.Generator) -> Tensor:
    """n points on the exact surface (MLP frame): uniform points near it, projected by Newton
    steps x ← x − f ∇f / |∇f|² of the analytic SDF."""
    out, got = [], 0
    while got < n:
        x = (torch.rand(1 << 16, 3, generator=gen, dtype=torch.float64) * 2 - 1) * frame.scale
        x = x + torch.tensor(frame.center, dtype=torch.float64)
        near = sdf(x).abs() < 0.05 * frame.scale
        x = x[near]
        for _ in range(4):
            x = x.detach().requires_grad_(True)
            f = sdf(x)
            (g,) = torch.autograd.grad(f.sum(), x)
            x = x - (f / g.square().sum(-1).clamp_min(1e-12))[:, None] * g
        x = x.detach()
        x = x[sdf(x).abs() < 1e-5 * frame.scale]
        out.append(x)
        got += len(x)
    pts = torch.cat(out)[:n]
    return ((pts - torch.tensor(frame.center, dtype=torch.float64)) / frame.scale).float()


def _fit(enc: EncodingConfig, sdf, frame: Frame, surf: Tensor, args, seed: int) -> SDFNetwork:
    torch.manual_seed(seed)
    net = SDFNetwork(enc, SDFConfig())
    tables = [net.encoding.table]
    mlps = [p for n, p in net.named_parameters() if n != "encoding.table"]
    opt = torch.optim.Adam([{"params": tables, "lr": 1e-2}, {"params": mlps, "lr": 2e-3}])
    gen = torch.Generator().manual_seed(seed)
    centre = torch.tensor(frame.center, dtype=torch.float64)
    for _ in range(args.steps):
        pick = torch.randint(0, len(surf), (args.batch // 2,), generator=gen)
        near = surf[pick] + 0.02 * torch.randn(args.batch // 2, 3, generator=gen)
        box = torch.rand(args.batch // 2, 3, generator=gen) * 2 - 1
        x = torch.cat([near, box]).clamp(-1, 1)  # [B, 3] MLP frame
        target = sdf(x.double() * frame.scale + centre).float() / frame.scale
        loss = (net.sdf(x) - target).abs().mean()
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
    return net


def run(argv: list[str]) -> dict:
    p = argparse.ArgumentParser(prog="python -m bench capacity_fit")
    p.add_argument("--scene", default="csg-object")
    p.add_argument("--log2", default="11,12,13,14,15", help="candidate log2 table sizes")
    p.add_argument("--steps", type=int, default=1500)
    p.add_argument("--batch", type=int, default=8192)
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)
    import synthetic

    scene = synthetic.load_scene(args.scene)
    dataset = synthetic.render(scene, ground_truth=False)
    cfg, auto = resolve(make_config({"model.size": "auto"}), dataset)
    frame = Frame.from_bbox(dataset.bbox, cfg.sdf.bbox_padding)
    gen = torch.Generator().manual_seed(args.seed + 1)
    surf = _surface_points(scene.sdf, frame, 20_000, gen)
    held = _surface_points(scene.sdf, frame, 20_000, gen)
    vertices = auto.inputs["surface_vertices"]
    default = EncodingConfig()
    models = {"default": default}
    for k in (int(s) for s in args.log2.split(",")):
        models[f"auto-2^{k}"] = cfg.encoding.model_copy(update={"log2_table_size": k})
    figures: dict = {"scene": args.scene, "steps": args.steps, "chosen": auto.chosen}
    base = None
    for name, enc in models.items():
        t0 = time.perf_counter()
        net = _fit(enc, scene.sdf, frame, surf, args, args.seed)
        with torch.no_grad():
            err = net.sdf(held).abs() * frame.scale  # world units
        mean, p90 = float(err.mean()), float(err.quantile(0.9))
        base = base or (mean, p90)
        verts = vertices * (enc.finest_resolution / cfg.encoding.finest_resolution) ** 2
        figures[name] = {
            "finest": enc.finest_resolution,
            "levels": enc.levels,
            "log2_table": enc.log2_table_size,
            "grid_params": net.encoding.params,
            "load": verts / 2**enc.log2_table_size,
            "err_mean": mean,
            "err_p90": p90,
            "err_mean_ratio": mean / base[0],
            "err_p90_ratio": p90 / base[1],
            "fit_s": time.perf_counter() - t0,
        }
        print(name, figures[name], flush=True)
    figures["footprint"] = auto.inputs["footprint"]
    return figures
