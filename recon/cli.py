"""`recon-train`: one reconstruction of a bundled scene, a scene file or a dataset folder.

    recon-train --scene NAME | --scene-file F.yaml | --data DIR [--scene-set key=value ...]
                [--format idr|nerf|colmap] [--downscale D] [--max-side N]
                [--set key=value ...] [--device auto|cpu|cuda] [--threads N] [--quiet] --out DIR

Writes mesh.ply, metrics.json, config.yaml and log.jsonl into --out (see recon/train.py) and
prints the status and the headline figures. `--help` lists every config key. A user error (an
unknown scene or key, a wrong type, a missing file, an --out that cannot be made, a checkpoint of
another config, a camera MegaSurf's SfM cannot take, a closed stdout) exits 2 with a one-line
message; a diverged run exits 1; a bug shows its traceback. A run that stops before it wrote
anything leaves no --out folder behind.
"""

from __future__ import annotations

import argparse
import math
import shutil
from pathlib import Path
from typing import Any

from recon.checkpoint import CheckpointMismatch
from recon.config import Config, ConfigError, make_config
from schema import parse_override_args
from schema.console import OneLineParser, UsageError, out_dir_problem, user_error, write_stdout
from schema.docs import help_text

__all__ = ["main", "build_parser"]

PROG = "recon-train"


class _UserError(Exception):
    """A bad combination of options or paths, found before anything runs."""


def build_parser() -> argparse.ArgumentParser:
    p = OneLineParser(
        prog=PROG,
        description="Reconstruct a surface (Neuralangelo NG+P by default) and evaluate it.",
        epilog="config keys (--set KEY=VALUE; docs/config.md has the same list):\n"
        + help_text(Config),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--scene", help="a bundled scene name (see `synth list`)")
    src.add_argument("--scene-file", help="a scene YAML file (docs/scenes.md)")
    src.add_argument("--data", help="a dataset folder (idr, nerf or colmap format)")
    p.add_argument(
        "--format", choices=["idr", "nerf", "colmap"], default=None,
        help="--data: the layout to read (default: detected)",
    )  # fmt: skip
    p.add_argument(
        "--downscale", type=_at_least_one(float), default=1.0, metavar="D",
        help="--data: read the images and masks D times smaller (area filter; intrinsics "
        "scaled to match), e.g. 4 for DTU's 1600x1200",
    )  # fmt: skip
    p.add_argument(
        "--max-side", type=_at_least_one(int), default=None, metavar="N",
        help="--data: and at most N pixels on the longer side",
    )  # fmt: skip
    p.add_argument(
        "--scene-set",
        action="extend",
        nargs="+",
        default=[],
        metavar="KEY=VALUE",
        help="scene overrides, e.g. image.width=64 (repeatable)",
    )
    p.add_argument(
        "--set",
        action="extend",
        nargs="+",
        default=[],
        metavar="KEY=VALUE",
        help="config overrides, e.g. grad.mode=analytic (repeatable; keys below)",
    )
    p.add_argument(
        "--device",
        choices=["auto", "cpu", "cuda"],
        default=None,
        help="torch device (default: the config's, auto = CUDA when present)",
    )
    p.add_argument(
        "--threads", type=_at_least_one(int), default=None, metavar="N",
        help="torch CPU threads (default: torch's, all cores; two runs side by side at the "
        "default slow each other down several times over); recorded as cost.threads",
    )  # fmt: skip
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    return p


def _at_least_one(kind: type) -> Any:
    def parse(text: str) -> Any:
        try:
            value = kind(text)
        except ValueError:
            value = None
        if value is None or not (1 <= value < math.inf):
            raise argparse.ArgumentTypeError(f"expected a number >= 1, got {text!r}")
        return value

    return parse


def _dataset(args: argparse.Namespace) -> Any:
    import data
    import synthetic

    if args.data is not None:
        if args.scene_set:
            raise _UserError("--scene-set applies to --scene / --scene-file, not to --data")
        return data.load_dataset(
            args.data, args.format, args.downscale, args.max_side, progress=not args.quiet
        )
    given = [
        name
        for name, used in (
            ("--format", args.format is not None),
            ("--downscale", args.downscale != 1.0),
            ("--max-side", args.max_side is not None),
        )
        if used
    ]
    if given:
        raise _UserError(f"{', '.join(given)}: for --data only (a scene sets image.width)")
    scene_overrides = parse_override_args(args.scene_set, synthetic.SceneError, "image.width=64")
    scene = synthetic.load_scene(args.scene or args.scene_file, scene_overrides or None)
    return synthetic.render(scene)


def _summary(result: Any) -> str:
    m = result.metrics
    keys = ("chamfer", "f1", "psnr", "ssim", "mask_iou")
    figs = ", ".join(f"{k}={m[k]:.4g}" for k in keys if isinstance(m.get(k), (int, float)))
    cost = m.get("cost", {})
    parts = [
        f"{result.status}{': ' + result.reason if result.reason else ''}",
        figs,
        f"masks {m['masks']}" if m.get("masks") not in (None, "none") else "",
        f"train {cost.get('train_s', 0):.1f} s, {cost.get('steps')} steps",
    ]
    return "recon-train: " + "; ".join(p for p in parts if p)


def _drop_if_empty(out: Path, created: bool) -> None:
    """Remove --out when this run made it and left nothing in it (it stopped early)."""
    if created and out.is_dir() and not any(out.iterdir()):
        shutil.rmtree(out)


def main(argv: list[str] | None = None) -> int:
    from data import FormatError
    from synthetic import SceneError

    try:
        args = build_parser().parse_args(argv)
    except UsageError as e:
        return user_error(PROG, f"{e} (see recon-train --help)")
    from recon.train import check_views, resolve_device, train

    try:
        overrides = parse_override_args(args.set)
        if args.device is not None:
            overrides["device"] = args.device
        cfg = make_config(overrides)
        try:
            resolve_device(cfg.device)
        except ValueError as e:  # device=cuda without CUDA
            raise _UserError(str(e)) from None
        if out_dir_problem(args.out):
            raise _UserError(f"--out {out_dir_problem(args.out)}")
        dataset = _dataset(args)
        try:
            check_views(dataset)
        except ValueError as e:
            raise _UserError(str(e)) from None
    except (ConfigError, SceneError, FormatError, _UserError) as e:
        return user_error(PROG, e)
    if args.threads is not None:
        import torch

        torch.set_num_threads(args.threads)
    out = Path(args.out)
    created = not out.exists()
    finished = False
    try:
        result = train(cfg, dataset, out, progress=not args.quiet)
        finished = True
    except (CheckpointMismatch, FormatError) as e:  # another config's run; a skewed camera
        return user_error(PROG, e)
    finally:  # a user error, a bug (its traceback follows) or an interrupt: no empty folder
        if not finished:
            _drop_if_empty(out, created)
    from recon.curve import format_curve

    curve = format_curve(result.metrics.get("curve") or [])
    text = ("geometry against training time (curve):\n" + curve + "\n" if curve else "") + _summary(
        result
    )
    if not write_stdout(text):
        return user_error(PROG, "stdout was closed before the summary was written")
    return 0 if result.status == "ok" else 1


if __name__ == "__main__":
    raise SystemExit(main())
