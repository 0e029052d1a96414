"""`python -m classical {tsdf,poisson,hull} --data DIR --out DIR`: one classical baseline on a
dataset folder (any layout data.load_dataset reads), mesh.ply and method.json into --out."""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from classical.fusion import FusionConfig, mvs_depths, poisson_mesh, tsdf_mesh
from classical.hull import visual_hull


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m classical", description=__doc__)
    p.add_argument("method", choices=["tsdf", "poisson", "hull"])
    p.add_argument("--data", required=True, help="the dataset folder")
    p.add_argument("--out", required=True, help="where mesh.ply and method.json go")
    p.add_argument("--mvs", choices=["light", "full"], default="light", help="tsdf/poisson depths")
    p.add_argument("--view-every", type=int, default=2, help="MVS reference views")
    p.add_argument("--min-consistent", type=int, default=0, help="MVS consistency filter")
    p.add_argument("--voxels", type=int, default=256, help="tsdf: voxels on the longest side")
    p.add_argument("--poisson-depth", type=int, default=9, help="poisson: octree depth")
    p.add_argument("--hull-resolution", type=int, default=128, help="hull: voxels per side")
    p.add_argument("--threads", type=int, default=None, help="torch threads for the MVS")
    return p


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    import torch

    from data import FormatError, load_dataset

    if args.threads:
        torch.set_num_threads(args.threads)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    try:
        ds = load_dataset(args.data)
    except (FormatError, OSError) as e:
        print(f"classical: {e}", file=sys.stderr)
        return 2
    cfg = FusionConfig(
        mvs=args.mvs,
        view_every=args.view_every,
        voxels=args.voxels,
        min_consistent=args.min_consistent,
        poisson_depth=args.poisson_depth,
    )
    t0 = time.perf_counter()
    figures: dict[str, float] = {}
    try:
        if args.method == "hull":
            mesh = visual_hull(ds, args.hull_resolution)
        else:
            prior, figures["mvs_s"] = mvs_depths(ds, cfg)  # the build's seconds, cached or not
            t0 = time.perf_counter()
            mesh = (tsdf_mesh if args.method == "tsdf" else poisson_mesh)(ds, prior, cfg)
    except ValueError as e:  # no masks, an empty prior: the method cannot run on this data
        print(f"classical {args.method}: {e}", file=sys.stderr)
        return 1
    figures["fusion_s"] = time.perf_counter() - t0
    figures["train_s"] = figures["fusion_s"] + figures.get("mvs_s", 0.0)
    mesh.export(out / "mesh.ply")
    (out / "method.json").write_text(json.dumps(figures, indent=1))
    print(f"classical {args.method}: {len(mesh.faces)} faces in {figures['train_s']:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
