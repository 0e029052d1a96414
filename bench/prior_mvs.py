"""`python -m bench prior_mvs`: MegaSurf's lightweight MVS against the heavy PatchMatch baseline
(MegaSurf Sec. 4.2, Tables 1 and 2, with ACMH as the heavy one), on one synthetic scene.

Rows, all on the same reference views with the same cost function and sources:
    light        MegaSurf's growth from SfM points (recon/prior/patchmatch.py), no fusion
    light_triesN the same, each candidate pixel tried at most N times (--light-tries N ...)
    full         the heavy baseline (recon/prior/fullpm.py): random start, --sweeps checkerboard
                 sweeps over every pixel, its confident pixels unfiltered
    full_fused   `full` followed by the depth fusion step (the geometric consistency filter,
                 kept where >= --fusion-views other views agree), as ACMH's pipeline has
    light_twin   with `--before twin`: `light` on the compiled kernel's twins (the batched torch
                 cost, recon.prior.patchmatch.torch_plane_cost, and the growth rounds in torch,
                 `_grow`), so that its time and figures compare with the kernel's in one process
                 (`light_twin/...` ratios)
Each row reports the PatchMatch seconds (MegaSurf's Table 2 counts these only; the SfM seconds
that `light` needs beside them and the fusion seconds are separate keys), the per-pixel accuracy
against the exact depth (recon.prior.prior_stats), the plane hypotheses whose cost was evaluated
per view (what the time follows), and MegaSurf's Table 1: the confident pixels
as a point cloud against the exact surface, Acc50 / Comp50 / Overall50 / Acc95 / Comp95 /
Overall95 (UrbanScene3D's p % averages) and F1 at tau (eval.geometry.evaluate_points). Ratios:
the full rows' PatchMatch time over light's (MegaSurf reports > 4x), and their figures over
light's.

    python -m bench prior_mvs [--scene csg-object] [--scene-set KEY=VALUE ...] [--view-every 2]
        [--sweeps 4] [--fusion-views 2] [--light-tries N ...] [--points 200000] [--threads N]
        [--before twin] [--no-full]

`light_s_per_view` is the whole light prior (SfM and PatchMatch) per reference view. A DTU scan
at a quarter of its size has 49 views of 400 x 300; `--scene-set image.width=400
image.height=300 cameras.views=49` renders csg-object so (49 training views, 8 more held out).
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import os
import sys
import time
from typing import Any

TABLE1 = ("acc50", "comp50", "overall50", "acc95", "comp95", "overall95", "f1", "chamfer")
PIXEL = ("coverage", "outside_foreground", "abs_err_median", "within_0.01", "within_0.02")


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m bench prior_mvs")
    p.add_argument("--scene", default="csg-object")
    p.add_argument(
        "--scene-set", nargs="+", default=[], metavar="KEY=VALUE", help="scene file overrides"
    )
    p.add_argument("--view-every", type=int, default=2, help="reference views (MS: 2)")
    p.add_argument("--sweeps", type=int, default=4, help="the heavy baseline's sweeps")
    p.add_argument("--fusion-views", type=int, default=2, help="full_fused's consistency")
    p.add_argument("--light-tries", type=int, nargs="*", default=[], help="extra light rows")
    p.add_argument("--points", type=int, default=200_000, help="points per cloud (subsampled)")
    p.add_argument("--threads", type=int, default=None, help="torch threads (default: torch's)")
    p.add_argument(
        "--before",
        choices=["twin"],
        default=None,
        help="also build light on the torch cost (the kernel's twin)",
    )
    p.add_argument("--no-full", action="store_true", help="leave out the heavy baseline's rows")
    return p


@contextlib.contextmanager
def _torch_cost():
    """plane_cost on its batched torch twin (the compiled kernel off)."""
    from unittest import mock

    import recon.prior.patchmatch as patchmatch

    with mock.patch.object(patchmatch, "compiled_covers", lambda *a, **k: False):
        yield


@contextlib.contextmanager
def _counting(counter: dict[str, int]):
    """Count the hypotheses whose cost both searches evaluate, by plane_cost and by the compiled
    growth rounds and sweeps (a measurement wrapper)."""
    from unittest import mock

    import recon.prior.fullpm as fullpm
    import recon.prior.patchmatch as patchmatch

    real = patchmatch.plane_cost

    def counted(ref, srcs, uv, *args, **kwargs):
        counter["n"] += int(uv.shape[0])
        return real(ref, srcs, uv, *args, **kwargs)

    def counting(real):
        def counted_round(*args):
            out = real(*args)
            counter["n"] += int(out[4].sum())
            return out

        return counted_round

    with mock.patch.object(patchmatch, "plane_cost", counted):
        with mock.patch.object(fullpm, "plane_cost", counted):
            with mock.patch.object(patchmatch, "grow_round", counting(patchmatch.grow_round)):
                with mock.patch.object(patchmatch, "sweep_round", counting(patchmatch.sweep_round)):
                    yield


def _build(ds, points, cfg, views):
    """The prior and the hypotheses evaluated per view."""
    from recon.prior import mvs_prior

    counter = {"n": 0}
    with _counting(counter):
        prior = mvs_prior(ds, points, cfg, views=views)
    return prior, counter["n"] / max(len(views), 1)


def _cloud_metrics(points, ds, n: int) -> dict[str, Any]:
    import numpy as np

    from eval.geometry import evaluate_points
    from eval.sampling import sample_uniform

    gt = ds.gt_points if ds.gt_points is not None else sample_uniform(ds.gt_mesh, n, seed=1)[0]
    if len(points) > n:
        points = points[np.random.default_rng(0).choice(len(points), n, replace=False)]
    rec = evaluate_points(points, gt, protocol="synthetic")
    return {k: rec.get(k) for k in TABLE1} | {"points": int(len(points)), "tau": rec.get("tau")}


def _row(prior, ds, pm_s: float, n: int, extra: dict[str, Any]) -> dict[str, Any]:
    from recon.prior import prior_stats
    from recon.prior.mvs import prior_points

    stats = prior_stats(prior, ds)
    row: dict[str, Any] = {"patchmatch_s": pm_s, **extra}
    row.update({k: stats.get(k) for k in PIXEL})
    row["parts"] = {
        name: {k: p.get(k) for k in ("coverage", "abs_err_median", "within_0.02")}
        for name, p in (stats.get("parts") or {}).items()
    }
    row.update(_cloud_metrics(prior_points(prior, ds), ds, n))
    return row


def run(argv: list[str]) -> dict[str, Any]:
    import torch

    import kernels
    import synthetic
    from recon.prior import MVSConfig, triangulate
    from recon.prior.mvs import consistency_filter

    args = _parser().parse_args(argv)
    if args.threads:
        torch.set_num_threads(args.threads)
    try:
        scene = synthetic.load_scene(args.scene, args.scene_set)
    except synthetic.SceneError as err:
        print(f"error: {err}", file=sys.stderr)
        raise SystemExit(2) from None
    ds = synthetic.render(scene)
    if ds.depth is None:
        raise SystemExit(f"scene {args.scene!r} has no exact depth: the figures need one")
    views = list(ds.train_ids)[:: max(1, args.view_every)]
    load0 = os.getloadavg()[0]
    t0 = time.perf_counter()
    sparse = triangulate(ds).filtered()
    sfm_s = time.perf_counter() - t0
    light_cfg = MVSConfig()
    full_cfg = dataclasses.replace(light_cfg, method="full", sweeps=args.sweeps)
    rows: dict[str, Any] = {}

    def show(name: str) -> None:
        keys = ("patchmatch_s", "hypotheses_per_view", "coverage", "overall50")
        print(name, {k: rows[name][k] for k in keys}, flush=True)

    light, n = _build(ds, sparse.xyz, light_cfg, views)
    extra = {"sfm_s": sfm_s, "sfm_points": len(sparse), "hypotheses_per_view": n}
    rows["light"] = _row(light, ds, light.info["seconds"], args.points, extra)
    show("light")
    for tries in args.light_tries:
        cfg = dataclasses.replace(light_cfg, max_tries=tries)
        prior, n = _build(ds, sparse.xyz, cfg, views)
        name = f"light_tries{tries}"
        rows[name] = _row(prior, ds, prior.info["seconds"], args.points, {"hypotheses_per_view": n})
        show(name)
    if args.before == "twin":
        with _torch_cost():
            twin, n = _build(ds, sparse.xyz, light_cfg, views)
        extra = {"hypotheses_per_view": n}
        rows["light_twin"] = _row(twin, ds, twin.info["seconds"], args.points, extra)
        show("light_twin")
    if not args.no_full:
        full, n = _build(ds, sparse.xyz[:0], full_cfg, views)
        rows["full"] = _row(full, ds, full.info["seconds"], args.points, {"hypotheses_per_view": n})
        show("full")
        t1 = time.perf_counter()
        consistency_filter(full, ds, args.fusion_views)
        fusion_s = time.perf_counter() - t1
        rows["full_fused"] = _row(
            full,
            ds,
            full.info["seconds"],
            args.points,
            {"fusion_s": fusion_s, "hypotheses_per_view": n},
        )
    figures: dict[str, Any] = {
        "scene": args.scene,
        "scene_set": args.scene_set,
        "image": list(ds.images.shape[1:3]),
        "views": len(views),
        "light_s_per_view": (rows["light"]["patchmatch_s"] + sfm_s) / max(len(views), 1),
        "sweeps": args.sweeps,
        "fusion_views": args.fusion_views,
        "threads": torch.get_num_threads(),
        "load_before": load0,
        "load_after": os.getloadavg()[0],
        "rows": rows,
    }
    ref = rows["light"]
    if "full" in rows:
        figures["full/time_ratio_vs_light_with_sfm"] = rows["full"]["patchmatch_s"] / max(
            ref["patchmatch_s"] + sfm_s, 1e-9
        )
    figures["kernels"] = kernels.status()
    for name in rows:
        if name == "light":
            continue
        figures[f"{name}/patchmatch_time_ratio_vs_light"] = rows[name]["patchmatch_s"] / max(
            ref["patchmatch_s"], 1e-9
        )
        for k in ("overall50", "overall95", "abs_err_median", "coverage", "hypotheses_per_view"):
            a, b = rows[name].get(k), ref.get(k)
            if isinstance(a, float) and isinstance(b, float) and b:
                figures[f"{name}/{k}_ratio_vs_light"] = a / b
    return figures
