"""`python -m recon.prior --scene NAME [--out stats.json] [--view-every K] [--min-consistent N]`:
build (or read from the cache) a scene's MVS prior and print its coverage and accuracy against
the exact depth, overall and per part. Exit 2 on a bad argument."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from recon.prior.cache import load_or_build_prior
from recon.prior.mvs import prior_stats


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m recon.prior", description=__doc__)
    ap.add_argument("--scene", required=True, help="a bundled scene name (see `synth list`)")
    ap.add_argument("--scene-set", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--view-every", type=int, default=2, help="MVS on every k-th training view")
    ap.add_argument("--min-consistent", type=int, default=0, help="consistency filter (0 = off)")
    ap.add_argument("--no-cache", action="store_true", help="rebuild, do not read or write it")
    ap.add_argument("--out", type=Path, help="also write the figures to this JSON file")
    args = ap.parse_args(argv)
    import synthetic
    from synthetic.schema import SceneError

    try:
        scene = synthetic.load_scene(args.scene, args.scene_set)
        ds = synthetic.render(scene, ground_truth=False)
    except (SceneError, ValueError, KeyError) as e:
        print(f"python -m recon.prior: {e}", file=sys.stderr)
        return 2
    if args.view_every < 1 or args.min_consistent < 0:
        print("python -m recon.prior: --view-every >= 1, --min-consistent >= 0", file=sys.stderr)
        return 2
    prior, build_s = load_or_build_prior(
        ds, None, args.view_every, args.min_consistent, use_cache=not args.no_cache
    )
    stats = {"scene": args.scene, "build_s": build_s, **prior_stats(prior, ds)}
    text = json.dumps(stats, indent=1)
    print(text)
    if args.out:
        args.out.write_text(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
