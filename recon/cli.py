"""`recon-train`: one reconstruction of a bundled scene, a scene file or a dataset folder.

    recon-train --scene NAME | --scene-file F.yaml | --data DIR [--scene-set key=value ...]
                [--set key=value ...] [--device auto|cpu|cuda] [--quiet] --out DIR

Writes mesh.ply, metrics.json, config.yaml and log.jsonl into --out (see recon/train.py) and
prints the status and the headline figures. User errors (unknown scene or key, wrong type, bad
path) exit 2 with a one-line message; a diverged run exits 1.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

from recon.config import make_config
from recon.configtools import field_help, parse_override_args

__all__ = ["main", "build_parser"]


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="recon-train",
        description="Reconstruct a surface (Neuralangelo NG+P by default) and evaluate it.",
        epilog="config keys (--set): " + ", ".join(field_help(type(make_config()))),
    )
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--scene", help="a bundled scene name (see `synth list`)")
    src.add_argument("--scene-file", help="a scene YAML file")
    src.add_argument("--data", help="a dataset folder (idr, nerf or colmap format)")
    p.add_argument(
        "--scene-set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="scene override, e.g. image.width=64 (repeatable)",
    )
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="config override, e.g. grad.mode=analytic (repeatable)",
    )
    p.add_argument(
        "--device",
        choices=["auto", "cpu", "cuda"],
        default=None,
        help="torch device (default: the config's, auto = CUDA when present)",
    )
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    return p


def _dataset(args: argparse.Namespace) -> Any:
    import synthetic

    if args.data is not None:
        if args.scene_set:
            raise ValueError("--scene-set applies to --scene / --scene-file, not to --data")
        return synthetic.load_dataset(args.data)
    scene_overrides = parse_override_args(args.scene_set)
    scene = synthetic.load_scene(args.scene or args.scene_file, scene_overrides or None)
    return synthetic.render(scene)


def _summary(result: Any) -> str:
    m = result.metrics
    keys = ("chamfer", "f1", "psnr", "ssim")
    figs = ", ".join(f"{k}={m[k]:.4g}" for k in keys if isinstance(m.get(k), (int, float)))
    cost = m.get("cost", {})
    return (
        f"recon-train: {result.status}{': ' + result.reason if result.reason else ''}; "
        f"{figs}; train {cost.get('train_s', 0):.1f} s, {cost.get('steps')} steps"
    )


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    from recon.train import train

    try:
        overrides = parse_override_args(args.set)
        if args.device is not None:
            overrides["device"] = args.device
        cfg = make_config(overrides)
        dataset = _dataset(args)
        result = train(cfg, dataset, args.out, progress=not args.quiet)
    except (ValueError, OSError) as e:  # ConfigError, SceneError, CheckpointMismatch, paths
        print(f"recon-train: error: {e}", file=sys.stderr)
        return 2
    from recon.curve import format_curve

    curve = format_curve(result.metrics.get("curve") or [])
    if curve:
        print("geometry against training time (curve):\n" + curve)
    print(_summary(result))
    return 0 if result.status == "ok" else 1


if __name__ == "__main__":
    raise SystemExit(main())
