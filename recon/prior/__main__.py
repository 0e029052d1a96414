"""`python -m recon.prior --scene NAME [--out stats.json] [--set prior.KEY=VALUE ...]`:
build (or read from the cache) a scene's MVS prior, with the MVS settings of a run's config
section `prior` (mvs_view_every, mvs_min_consistent, mvs_patch, mvs_dilation, mvs_sigma_color),
and print its coverage and accuracy against the exact depth, overall and per part. Exit 2 on a
bad argument."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from recon.config import make_config
from recon.prior.cache import load_or_build_prior, mvs_config
from recon.prior.mvs import prior_stats
from schema import ConfigError


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m recon.prior", description=__doc__)
    ap.add_argument("--scene", required=True, help="a bundled scene name (see `synth list`)")
    ap.add_argument("--scene-set", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="a recon config override, e.g. prior.mvs_patch=7 (recon-train's keys)",
    )
    ap.add_argument("--no-cache", action="store_true", help="rebuild, do not read or write it")
    ap.add_argument("--out", type=Path, help="also write the figures to this JSON file")
    args = ap.parse_args(argv)
    try:
        cfg = make_config(args.set)
    except ConfigError as e:
        print(f"python -m recon.prior: {e}", file=sys.stderr)
        return 2
    import synthetic
    from synthetic.schema import SceneError

    try:
        scene = synthetic.load_scene(args.scene, args.scene_set)
        ds = synthetic.render(scene, ground_truth=False)
    except (SceneError, ValueError, KeyError) as e:
        print(f"python -m recon.prior: {e}", file=sys.stderr)
        return 2
    pc = cfg.prior
    prior, build_s = load_or_build_prior(
        ds,
        mvs_config(pc),
        pc.mvs_view_every,
        pc.mvs_min_consistent,
        use_cache=not args.no_cache,
    )
    stats = {"scene": args.scene, "build_s": build_s, **prior_stats(prior, ds)}
    text = json.dumps(stats, indent=1)
    print(text)
    if args.out:
        args.out.write_text(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
