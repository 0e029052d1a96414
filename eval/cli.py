"""`recon-eval`: geometry metrics of a mesh against ground truth, as one JSON object on stdout.

    recon-eval --mesh M.ply --gt G.ply [--protocol synthetic|dtu|tnt|urban] [--tau 0.01 ...]
               [--points N] [--seed S] [--param key=value ...] [--percentiles]

`--param` passes a protocol parameter (values parsed as JSON, else kept as a string), e.g.
`--param obs_mask=ObsMask24_10.mat --param plane=Plane24.mat` (dtu) or
`--param crop=[[0,0,0],[1,1,1]]` (tnt). A degenerate mesh is a result (status "failed", exit 0).
A user error (a bad option or parameter, a missing or unreadable file, unusable ground truth, a
closed stdout) exits 2 with a one-line message; the inputs are checked before the evaluation,
so an error inside it is a bug and shows its traceback.
"""

from __future__ import annotations

import argparse
import json
from typing import Any

from eval import protocols
from eval.geometry import evaluate_mesh, record_to_json
from eval.meshio import as_gt, load_mesh
from eval.protocols import PROTOCOLS
from schema.console import OneLineParser, UsageError, user_error, write_stdout

__all__ = ["main", "build_parser"]

PROG = "recon-eval"


def build_parser() -> argparse.ArgumentParser:
    p = OneLineParser(prog=PROG, description="Geometry metrics of a mesh against ground truth.")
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
            raise UsageError(f"--param {item!r}: expected KEY=VALUE, e.g. max_dist=20")
        try:
            out[key] = json.loads(raw)
        except json.JSONDecodeError:
            out[key] = raw  # a path or a word
    return out


def main(argv: list[str] | None = None) -> int:
    try:
        args = build_parser().parse_args(argv)
        params = _params(args.param)
    except UsageError as e:
        return user_error(PROG, e)
    try:  # the user's inputs, checked (and read) before anything is computed
        protocols.resolve(args.protocol, args.tau, args.points, args.seed, **params)
        mesh = load_mesh(args.mesh)
        gt = as_gt(args.gt)
    except (ValueError, OSError) as e:  # eval names the parameter, the file or the problem
        return user_error(PROG, e)
    record = evaluate_mesh(
        mesh, gt, protocol=args.protocol, taus=args.tau, n_points=args.points, seed=args.seed,
        percentiles=args.percentiles, **params,
    )  # fmt: skip
    return 0 if write_stdout(record_to_json(record)) else user_error(PROG, "stdout was closed")


if __name__ == "__main__":
    raise SystemExit(main())
