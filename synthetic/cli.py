"""`synth`: list the bundled scenes, or render one into a dataset folder.

    synth list
    synth render --scene csg-object --out data/csg [--format idr|nerf|colmap] [--set key=value ...]
    synth render --scene-file my.yaml --out data/mine --set image.width=64 cameras.views=16

A user error (an unknown scene, a bad key or value, an output folder that cannot be written, a
device that is not there, a closed stdout) exits 2 with a one-line message; a bug shows its
traceback.
"""

from __future__ import annotations

import argparse
import time

from schema.console import OneLineParser, UsageError, out_dir_problem, user_error, write_stdout

__all__ = ["main", "build_parser"]

PROG = "synth"


class _UserError(Exception):
    """A bad option value found before rendering."""


def build_parser() -> argparse.ArgumentParser:
    p = OneLineParser(prog=PROG, description="Procedural SDF scenes with exact ground truth.")
    sub = p.add_subparsers(dest="command", required=True, parser_class=OneLineParser)
    sub.add_parser("list", help="the bundled scenes, with what each one tests")
    r = sub.add_parser("render", help="render a scene into a dataset folder")
    src = r.add_mutually_exclusive_group(required=True)
    src.add_argument("--scene", help="a bundled scene name (see `synth list`)")
    src.add_argument("--scene-file", help="a scene YAML file (schema: docs/config.md)")
    r.add_argument("--out", required=True, help="output folder")
    r.add_argument("--format", default="idr", choices=["idr", "nerf", "colmap"])
    r.add_argument("--set", nargs="+", default=[], metavar="KEY=VALUE", help="scene overrides")
    r.add_argument("--device", default=None, help="torch device (default cpu)")
    return p


def _list() -> int:
    from synthetic.library import list_scenes

    scenes = list_scenes()
    width = max(len(n) for n, _ in scenes)
    text = "\n".join(f"{name:<{width}}  {desc}" for name, desc in scenes)
    return 0 if write_stdout(text) else user_error(PROG, "stdout was closed before the list")


def _device(name: str | None) -> str | None:
    """The --device, checked: a name torch does not know, or CUDA where there is none."""
    if name is None:
        return None
    import torch

    try:
        device = torch.device(name)
    except RuntimeError:
        raise _UserError(f"--device {name!r}: not a torch device (e.g. cpu, cuda)") from None
    if device.type == "cuda" and not torch.cuda.is_available():
        raise _UserError(f"--device {name}: CUDA is not available here; use cpu")
    return name


def _render(args: argparse.Namespace) -> int:
    import data
    import synthetic
    from data.formats import FormatError
    from synthetic.library import load_scene

    t0 = time.perf_counter()
    try:
        scene = load_scene(args.scene or args.scene_file, args.set)
        device = _device(args.device)
        if out_dir_problem(args.out):
            raise _UserError(f"--out {out_dir_problem(args.out)}")
    except (synthetic.SceneError, _UserError) as e:
        return user_error(PROG, e)
    ds = synthetic.render(scene, device=device)
    try:
        out = data.save_dataset(ds, args.out, args.format)
    except FormatError as e:  # --out is a file, or a folder of something else
        return user_error(PROG, e)
    h, w = ds.hw
    summary = (
        f"{scene.name}: {len(ds.train_ids)} train + {len(ds.test_ids)} test views, {w}x{h}, "
        f"GT {ds.meta.get('gt_points', 0)} points, {args.format} -> {out} "
        f"in {time.perf_counter() - t0:.1f} s"
    )
    return 0 if write_stdout(summary) else user_error(PROG, "stdout was closed before the summary")


def main(argv: list[str] | None = None) -> int:
    try:
        args = build_parser().parse_args(argv)
    except UsageError as e:
        return user_error(PROG, f"{e} (see synth --help)")
    return _list() if args.command == "list" else _render(args)


if __name__ == "__main__":
    raise SystemExit(main())
