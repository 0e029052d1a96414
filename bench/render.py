"""`python -m bench render [--scene NAME] [--plain-views N]`: renderer timings and ratios.

Measures, in one process:
- the default scene's full `synthetic.render` (48 + 8 views at 128x128, shadows) with the GT mesh
  built from scratch (an empty temporary cache) and again with the GT cached;
- primary-ray sphere tracing of the first N views, compacted (`sphere_trace`) against the plain
  twin that evaluates every ray at every step (`sphere_trace_plain`), as a ratio;
- the same small render with 2 torch intra-op threads against 1 (the renderer's default).
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from typing import Any

import torch

import synthetic
from data.dataset import pixel_rays
from synthetic.render import camera_rig
from synthetic.trace import intra_op_threads, ray_box, sphere_trace, sphere_trace_plain


def _timed(fn: Any) -> tuple[float, Any]:
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def _trace_ratio(scene: synthetic.Scene, n_views: int) -> dict[str, float]:
    k, c2w, _, _ = camera_rig(scene)
    h, w = scene.image.height, scene.image.width
    rays = [
        pixel_rays(torch.from_numpy(k[v]), torch.from_numpy(c2w[v]), h, w) for v in range(n_views)
    ]
    o = torch.cat([r[0] for r in rays]).float()
    d = torch.cat([r[1] for r in rays]).float()
    t_near, t_far = ray_box(o, d, scene.bbox_tensor(torch.float32))
    rs = scene.render
    args = (scene.sdf, o, d, t_near, t_far, rs.hit_eps * scene.scale, rs.max_steps, rs.step_scale)
    with torch.no_grad(), intra_op_threads(1):
        fast_s, fast = _timed(lambda: sphere_trace(*args))
        plain_s, plain = _timed(lambda: sphere_trace_plain(*args))
    return {
        "trace_rays": int(o.shape[0]),
        "trace_compacted_s": round(fast_s, 3),
        "trace_plain_s": round(plain_s, 3),
        "trace_plain_over_compacted": round(plain_s / fast_s, 2),
        "trace_evals_plain_over_compacted": round(plain.evals / fast.evals, 2),
        "trace_same_hits": bool(torch.equal(fast.hit, plain.hit)),
    }


def run(argv: list[str]) -> dict[str, Any]:
    ap = argparse.ArgumentParser(prog="python -m bench render")
    ap.add_argument("--scene", default="csg-object")
    ap.add_argument("--plain-views", type=int, default=4, help="views for the plain-twin ratio")
    args = ap.parse_args(argv)
    scene = synthetic.load_scene(args.scene)
    figures: dict[str, Any] = {"scene": scene.name, "torch_threads": torch.get_num_threads()}
    old = os.environ.get("SURFBENCH_CACHE")
    with tempfile.TemporaryDirectory() as cache:
        os.environ["SURFBENCH_CACHE"] = cache
        try:
            first_s, ds = _timed(lambda: synthetic.render(scene))
            cached_s, ds2 = _timed(lambda: synthetic.render(scene))
        finally:
            if old is None:
                os.environ.pop("SURFBENCH_CACHE", None)
            else:
                os.environ["SURFBENCH_CACHE"] = old
    figures |= {
        "views": ds.num_views,
        "size": f"{ds.hw[1]}x{ds.hw[0]}",
        "gt_mesh_resolution": ds.meta.get("gt_mesh_resolution"),
        "render_first_s": round(first_s, 2),
        "render_cached_s": round(cached_s, 2),
        "first_over_cached": round(first_s / cached_s, 2),
        "cached_gt_identical": bool((ds.gt_points == ds2.gt_points).all()),
    }
    figures |= _trace_ratio(scene, args.plain_views)
    small = synthetic.load_scene(args.scene, {"cameras.views": 4, "cameras.test_views": 0})
    one_s, _ = _timed(lambda: synthetic.render(small, ground_truth=False, threads=1))
    two_s, _ = _timed(lambda: synthetic.render(small, ground_truth=False, threads=2))
    figures |= {
        "small_render_1thread_s": round(one_s, 3),
        "threads2_over_threads1": round(two_s / one_s, 2),
    }
    return figures
