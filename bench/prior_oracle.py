"""`python -m bench prior_oracle`: MegaSurf (MS) trained on doctored priors, to separate what the
prior's coverage and its accuracy are worth (docs/findings.md, "The ceiling of MS: an exact
prior").

Rows, all on one rendering of the scene, same config apart from the prior:
    none          NG+P: no prior at all
    mvs           MS with the real MVS prior (recon.prior, cached)
    mvs_within    MS, the MVS depth only on confident pixels within --tol of the truth
    exact_on_mvs  MS, the exact depth on the MVS's own confident pixels
    exact         MS, the exact depth on every foreground pixel
Each row reports the geometry figures, the per-part completeness, the used prior's coverage and
median error (recon.prior.prior_stats), the cost, and chamfer / F1 ratios against `mvs`.

    python -m bench prior_oracle [--scene csg-object] [--modes none mvs ...] [--tol 0.02]
        [--variant MS] [--out DIR] [--set key=value ...]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path
from typing import Any

MODES = ("none", "mvs", "mvs_within", "exact_on_mvs", "exact")
FIGURES = ("chamfer", "f1", "acc", "comp", "psnr")


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m bench prior_oracle")
    p.add_argument("--scene", default="csg-object")
    p.add_argument("--modes", nargs="+", default=list(MODES), choices=MODES)
    p.add_argument("--tol", type=float, default=0.02, help="mvs_within's threshold (world units)")
    p.add_argument("--variant", default="MS", help="the prior variant the oracles replace")
    p.add_argument("--out", default=None, help="keep the runs here (default: a temporary dir)")
    p.add_argument("--set", action="append", default=[], help="config override for all rows")
    return p


def _transform(mode: str, tol: float, seen: dict[str, Any]):
    """The prior hook of one row; it records the used prior's statistics into `seen`."""
    from recon.prior import prior_stats
    from recon.prior.oracle import oracle_prior

    def hook(prior, ds):
        used = prior if mode == "mvs" else oracle_prior(prior, ds, mode, tol)
        stats = prior_stats(used, ds)
        seen.update({k: stats[k] for k in ("coverage", "abs_err_median", "within_0.02")})
        return used

    hook.__name__ = f"oracle_{mode}"
    return hook


def _row(mode: str, args: argparse.Namespace, dataset: Any, out: Path) -> dict[str, Any]:
    from recon.config import VARIANTS, make_config
    from recon.train import train
    from schema import parse_override_args

    common = parse_override_args(args.set)
    over = {**VARIANTS["NG+P" if mode == "none" else args.variant], **common}
    seen: dict[str, Any] = {}
    # mvs goes through the hook too (an identity that records the stats): one code path
    hook = None if mode == "none" else _transform(mode, args.tol, seen)
    load0, t0 = os.getloadavg()[0], time.perf_counter()
    res = train(make_config(over), dataset, out / mode, progress=False, prior_transform=hook)
    m = res.metrics
    row: dict[str, Any] = {k: m.get(k) for k in FIGURES}
    row["parts_comp"] = {k: p.get("comp") for k, p in (m.get("parts") or {}).items()}
    row["prior"] = seen or None
    row.update({k: m["cost"].get(k) for k in ("train_s", "steps", "prior_s")})
    row.update(status=res.status, reason=res.reason, wall_s=time.perf_counter() - t0,
               load_before=load0, load_after=os.getloadavg()[0])  # fmt: skip
    return row


def run(argv: list[str]) -> dict[str, Any]:
    import synthetic

    args = _parser().parse_args(argv)
    dataset = synthetic.render(synthetic.load_scene(args.scene))
    if dataset.depth is None:
        raise SystemExit(f"scene {args.scene!r} has no exact depth: the oracles need one")
    out = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="prior_oracle_"))
    rows: dict[str, Any] = {}
    for mode in args.modes:
        rows[mode] = _row(mode, args, dataset, out)
        r = rows[mode]
        print(mode, {k: r[k] for k in ("chamfer", "f1", "train_s", "status")}, r["prior"],
              flush=True)  # fmt: skip
    figures: dict[str, Any] = {"scene": args.scene, "variant": args.variant, "tol": args.tol,
                               "out": str(out), "rows": rows}  # fmt: skip
    ref = rows.get("mvs")
    if ref is not None:
        for mode, r in rows.items():
            for k in ("chamfer", "f1"):
                if isinstance(r.get(k), float) and isinstance(ref.get(k), float) and ref[k]:
                    figures[f"{mode}/{k}_ratio_vs_mvs"] = r[k] / ref[k]
    return figures
