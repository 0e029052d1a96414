"""`synth`: list the bundled scenes, or render one into a dataset folder.

    synth list
    synth render --scene csg-object --out data/csg [--format idr|nerf|colmap] [--set key=value ...]
    synth render --scene-file my.yaml --out data/mine --set image.width=64 cameras.views=16

Bad input (unknown scene, bad key or value, unwritable output) exits 2 with a one-line message.
"""

from __future__ import annotations

import argparse
import sys
import time

__all__ = ["main", "build_parser"]


class _ArgError(Exception):
    pass


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # exit 2 with our one-line message, no usage dump
        raise _ArgError(message)


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="synth", description="Procedural SDF scenes with exact ground truth.")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    sub.add_parser("list", help="the bundled scenes, with what each one tests")
    r = sub.add_parser("render", help="render a scene into a dataset folder")
    src = r.add_mutually_exclusive_group(required=True)
    src.add_argument("--scene", help="a bundled scene name (see `synth list`)")
    src.add_argument("--scene-file", help="a scene YAML file (schema: docs/scenes.md)")
    r.add_argument("--out", required=True, help="output folder")
    r.add_argument("--format", default="idr", choices=["idr", "nerf", "colmap"])
    r.add_argument("--set", nargs="+", default=[], metavar="KEY=VALUE", help="scene overrides")
    r.add_argument("--device", default=None, help="torch device (default cpu)")
    return p


def _list() -> int:
    from synthetic.library import list_scenes

    scenes = list_scenes()
    width = max(len(n) for n, _ in scenes)
    for name, desc in scenes:
        print(f"{name:<{width}}  {desc}")
    return 0


def _render(args: argparse.Namespace) -> int:
    import synthetic
    from synthetic.library import load_scene

    t0 = time.perf_counter()
    scene = load_scene(args.scene or args.scene_file, args.set)
    ds = synthetic.render(scene, device=args.device)
    out = synthetic.save_dataset(ds, args.out, args.format)
    h, w = ds.hw
    print(
        f"{scene.name}: {len(ds.train_ids)} train + {len(ds.test_ids)} test views, {w}x{h}, "
        f"GT {ds.meta.get('gt_points', 0)} points, {args.format} -> {out} "
        f"in {time.perf_counter() - t0:.1f} s"
    )
    return 0


def main(argv: list[str] | None = None) -> int:
    from synthetic.schema import SceneError

    argv = sys.argv[1:] if argv is None else argv
    try:
        args = build_parser().parse_args(argv)
        return _list() if args.command == "list" else _render(args)
    except _ArgError as e:
        print(f"synth: error: {e} (see synth --help)", file=sys.stderr)
    except (SceneError, ValueError, OSError) as e:
        print(f"synth: error: {e}", file=sys.stderr)
    return 2


if __name__ == "__main__":
    raise SystemExit(main())
