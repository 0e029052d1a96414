"""`recon-eval`: geometry metrics of a mesh against ground truth, as one JSON object on stdout.

    recon-eval --mesh M.ply --gt G.ply [--protocol synthetic|dtu|tnt|urban] [--tau 0.01 ...]
               [--points N] [--seed S] [--param key=value ...] [--percentiles]

`--param` passes a protocol parameter (values parsed as JSON, else kept as a string), e.g.
`--param obs_mask=ObsMask24_10.mat --param plane=Plane24.mat` (dtu) or
`--param crop=[[0,0,0],[1,1,1]]` or `--param refine=icp` (tnt). `synthetic-obs` needs the
scene's observation data (an eval.filters.SceneObs) and is used from Python (recon's
metrics.json `visible`); here it exits 2 saying so. A degenerate mesh is a result (status
"failed", exit 0);
bad paths, unreadable files and bad values exit 2 with a one-line message.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from eval.geometry import evaluate_mesh, record_to_json
from eval.protocols import PROTOCOLS

__all__ = ["main", "build_parser"]


class _UsageError(Exception):
    pass


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line instead of usage + message
        raise _UsageError(message)


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="recon-eval", description="Geometry metrics of a mesh against ground truth.")
    p.add_argument("--mesh", required=True, help="reconstructed mesh (.ply, .obj, .stl, ...)")
    p.add_argument("--gt", required=True, help="ground-truth mesh or point cloud")
    p.add_argument("--protocol", default="synthetic", choices=list(PROTOCOLS))
    p.add_argument("--tau", type=float, nargs="+", help="F-score thresholds; the first is primary")
    p.add_argument("--points", type=int, help="points sampled per side (uniform protocols)")
    p.add_argument("--seed", type=int, default=0, help="sampling seed")
    p.add_argument(
        "--param", action="append", default=[], metavar="KEY=VALUE",
        help="protocol parameter, e.g. max_dist=20 or crop=[[0,0,0],[1,1,1]]",
    )  # fmt: skip
    p.add_argument("--percentiles", action="store_true", help="add acc_p50/95, comp_p50/95")
    return p


def _params(items: list[str]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for item in items:
        key, sep, raw = item.partition("=")
        if not sep or not key:
            raise ValueError(f"--param {item!r}: expected KEY=VALUE, e.g. max_dist=20")
        try:
            out[key] = json.loads(raw)
        except json.JSONDecodeError:
            out[key] = raw  # a path or a word
    return out


def main(argv: list[str] | None = None) -> int:
    try:
        args = build_parser().parse_args(argv)
        record = evaluate_mesh(
            args.mesh, args.gt, protocol=args.protocol, taus=args.tau, n_points=args.points,
            seed=args.seed, percentiles=args.percentiles, **_params(args.param),
        )  # fmt: skip
    except (_UsageError, ValueError, OSError) as exc:
        print(f"recon-eval: error: {exc}", file=sys.stderr)
        return 2
    print(record_to_json(record))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
