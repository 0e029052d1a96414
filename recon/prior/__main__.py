"""`python -m recon.prior --scene NAME | --scene-file F.yaml | --data DIR [--out stats.json]
[--set prior.KEY=VALUE ...]`: build (or read from the cache) the MVS prior of a scene or a
dataset folder, with the MVS settings of a run's config section `prior` (mvs_view_every,
mvs_min_consistent, mvs_patch, mvs_dilation, mvs_sigma_color), and print its coverage and, for a
rendered scene, its accuracy against the exact depth, overall and per part. A dataset folder has
no exact depth: its coverage is given over all pixels and over the masks. Exit 2 on a bad
argument or a dataset that cannot be read."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from recon.config import make_config
from recon.prior.cache import load_or_build_prior, mvs_config
from recon.prior.mvs import prior_coverage, prior_stats
from schema import ConfigError

PROG = "python -m recon.prior"


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog=PROG, description=__doc__)
    src = ap.add_mutually_exclusive_group(required=True)
    src.add_argument("--scene", help="a bundled scene name (see `synth list`)")
    src.add_argument("--scene-file", help="a scene YAML file (docs/scenes.md)")
    src.add_argument("--data", help="a dataset folder (idr, nerf or colmap format)")
    ap.add_argument("--scene-set", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--format", choices=["idr", "nerf", "colmap"], help="--data: the layout")
    ap.add_argument("--downscale", type=float, default=1.0, help="--data: read D times smaller")
    ap.add_argument("--max-side", type=int, help="--data: at most N px on the longer side")
    ap.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="a recon config override, e.g. prior.mvs_patch=7 (recon-train's keys)",
    )
    ap.add_argument("--no-cache", action="store_true", help="rebuild, do not read or write it")
    ap.add_argument("--out", type=Path, help="also write the figures to this JSON file")
    ap.add_argument("--quiet", action="store_true", help="no progress bars")
    return ap


def _dataset(args: argparse.Namespace):
    import data
    import synthetic

    if args.data is not None:
        return data.load_dataset(
            args.data, args.format, args.downscale, args.max_side, progress=not args.quiet
        )
    scene = synthetic.load_scene(args.scene or args.scene_file, args.scene_set)
    return synthetic.render(scene, ground_truth=False)


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    from data import FormatError
    from synthetic.schema import SceneError

    try:
        cfg = make_config(args.set)
        ds = _dataset(args)
    except (ConfigError, SceneError, FormatError, ValueError, KeyError) as e:
        print(f"{PROG}: {e}", file=sys.stderr)
        return 2
    pc = cfg.prior
    try:
        prior, build_s = load_or_build_prior(
            ds,
            mvs_config(pc),
            pc.mvs_view_every,
            pc.mvs_min_consistent,
            use_cache=not args.no_cache,
            progress=not args.quiet,
        )
    except FormatError as e:  # a camera the SfM cannot take (a real skew)
        print(f"{PROG}: {e}", file=sys.stderr)
        return 2
    name = args.scene or args.scene_file or args.data
    figures = prior_stats(prior, ds) if ds.depth is not None else prior_coverage(prior, ds)
    stats = {"scene": name, "build_s": build_s, **figures}
    text = json.dumps(stats, indent=1)
    print(text)
    if args.out:
        args.out.write_text(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
