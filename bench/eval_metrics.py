"""`python -m bench eval_metrics [--what speed|floor|ssim|real] [--points N] [--repeat R]`.

--what speed (default): nearest-neighbour backends and the full geometry metrics on N points
per side (a sphere against one 0.5 % larger), measured side by side in one process; the best of R
interleaved repeats, wall (`*_s`) and process CPU (`*_cpu_s`, steadier on a shared machine):
- ckdtree / ckdtree_morton / open3d / open3d_morton: both directions (pred → GT, GT → pred), tree
  build + query, with scipy's cKDTree and open3d's compute_point_cloud_distance, on the points
  as sampled and in Morton order; open3d_nns_morton: open3d's core.nns KNN (returns indices);
  `*_over_ckdtree_morton` are wall-time ratios against what eval.geometry uses (> 1: slower);
  backends_max_abs_diff checks that they agree.
- metrics: `evaluate_points` (both queries, Chamfer, F1 at three τ, p % Averages, normal
  consistency); metrics_over_nn is its ratio to ckdtree_morton.
- evaluate_mesh_s: `evaluate_mesh` on the two meshes, sampling N points per side included.

--what floor: the sampling floor of the synthetic protocol, a mesh against itself (pred and GT
sampled from independent seeded streams) with N points per side, beside ½·√(area / N), the mean
nearest-neighbour distance of N uniform points on the surface. `--mesh PATH` adds a mesh file
(scaled to a largest extent of 1).

--what real --mesh M.ply --gt G.ply|scene:NAME: a real reconstruction against its GT (a mesh
file, or `scene:NAME` for a synthetic scene's GT mesh from the GT cache), N points per side
sampled as the synthetic protocol does, both directions, side by side in one process:
- old_clamped: the clamped definition's query (chamfer_clamped; the synthetic protocol's
  headline figures before the unclamped metrics), bounded (distance_upper_bound = 0.1) on scipy's
  default (compacted) tree in Morton order, distances beyond the bound set to it;
- exact_plain: `eval.nn.nn_query_plain`, scipy's cKDTree with its defaults (the reference);
- exact_fast: `eval.nn.nn_query`, what eval uses (Morton order, uncompacted tree);
- sklearn_dtu: DTUeval-python's call, sklearn NearestNeighbors(n_neighbors=1,
  algorithm="kd_tree", n_jobs=-1) fit + kneighbors (skipped with a note without scikit-learn);
- open3d_tnt: Tanks and Temples' call, open3d compute_point_cloud_distance;
- metrics: `evaluate_points` on the sampled sets (everything but the sampling), and
  evaluate_mesh: `evaluate_mesh` on the two meshes (sampling included).
`*_over_exact_fast` are wall-time ratios (> 1: slower than eval's path); exact_fast_equal says
whether its distances and indices equal the reference's exactly, old_clamped_equal whether
the bounded query equals min(exact, 0.1); far_gt / far_pred count the points beyond 0.1; loadavg
is os.getloadavg() before and after (the machine is shared).

--what obs --scene NAME [--mesh M.ply]: what the first build of the synthetic-obs observation
data costs for the scene's evaluation GT points (N per side, the protocol's sampling), volume and
point counts timed apart (synthetic.visibility, 1 torch thread as scene_obs uses), and the
cached load after it;
with --mesh also the unmasked and the masked records' figures (chamfer, acc, comp, F1,
gt_fraction). It writes the cache entries it builds.

--what ssim: how much SSIM moves with each convention choice on one image pair (skimage's
astronaut, blurred σ = 0.7 px + Gaussian noise σ = 0.02), as differences against eval.image.ssim.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np
import trimesh
from scipy.spatial import cKDTree

from eval.geometry import evaluate_mesh, evaluate_points
from eval.image import ssim
from eval.meshio import load_mesh
from eval.nn import morton_order, nn_query, nn_query_plain
from eval.sampling import sample_uniform


def _ckdtree(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    d_ab = cKDTree(b, leafsize=32, balanced_tree=False).query(a, k=1, workers=-1)[0]
    d_ba = cKDTree(a, leafsize=32, balanced_tree=False).query(b, k=1, workers=-1)[0]
    return d_ab, d_ba


def _ckdtree_morton(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """What eval.geometry does: each set Morton-ordered once, used as tree data and as queries."""
    oa, ob = morton_order(a), morton_order(b)
    return nn_query(a, b, oa, ob)[0], nn_query(b, a, ob, oa)[0]


def _open3d(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    import open3d as o3d

    pa = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(a))
    pb = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(b))
    d_ab = np.asarray(pa.compute_point_cloud_distance(pb))
    return d_ab, np.asarray(pb.compute_point_cloud_distance(pa))


def _open3d_morton(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    oa, ob = morton_order(a), morton_order(b)
    d_ab, d_ba = _open3d(a[oa], b[ob])
    out_ab, out_ba = np.empty(len(a)), np.empty(len(b))
    out_ab[oa], out_ba[ob] = d_ab, d_ba
    return out_ab, out_ba


def _open3d_nns_morton(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """open3d's tensor KNN search, which (unlike compute_point_cloud_distance) returns indices."""
    import open3d.core as o3c

    oa, ob = morton_order(a), morton_order(b)
    out = []
    for src, tgt, order in ((a[oa], b[ob], oa), (b[ob], a[oa], ob)):
        nns = o3c.nns.NearestNeighborSearch(o3c.Tensor(tgt))
        nns.knn_index()
        _, d2 = nns.knn_search(o3c.Tensor(src), 1)
        d = np.empty(len(src))
        d[order] = np.sqrt(d2.numpy()[:, 0])
        out.append(d)
    return out[0], out[1]


def _timed(fn, *args, **kwargs) -> tuple[tuple[float, float], object]:
    """((wall s, process CPU s), result): CPU time is steadier than wall time on a shared box."""
    t0, c0 = time.perf_counter(), time.process_time()
    out = fn(*args, **kwargs)
    return (time.perf_counter() - t0, time.process_time() - c0), out


def _interleaved(jobs: dict, repeat: int) -> tuple[dict, dict, dict]:
    """Each job `repeat` times, interleaved so that a burst of load hits every candidate alike:
    the best wall and CPU seconds per job, and its last result."""
    wall, cpu = dict.fromkeys(jobs, np.inf), dict.fromkeys(jobs, np.inf)
    results = {}
    for _ in range(repeat):
        for name, (fn, fargs, fkwargs) in jobs.items():
            (w, c), results[name] = _timed(fn, *fargs, **fkwargs)
            wall[name], cpu[name] = min(wall[name], w), min(cpu[name], c)
    return wall, cpu, results


def _speed(args: argparse.Namespace) -> dict:
    gt_mesh = trimesh.creation.icosphere(subdivisions=5)
    pred_mesh = gt_mesh.copy()
    pred_mesh.vertices *= 1.005  # a reconstruction 0.005 off the GT sphere
    gt, gt_n = sample_uniform(gt_mesh, args.points, seed=1)
    pred, pred_n = sample_uniform(pred_mesh, args.points, seed=0)
    _open3d(pred[:1000], gt[:1000])  # import and warm up open3d outside the timings
    backends = {
        "ckdtree": _ckdtree,
        "ckdtree_morton": _ckdtree_morton,
        "open3d": _open3d,
        "open3d_morton": _open3d_morton,
        "open3d_nns_morton": _open3d_nns_morton,
    }
    jobs = {name: (fn, (pred, gt), {}) for name, fn in backends.items()}
    jobs["metrics"] = (evaluate_points, (pred, gt), {"pred_normals": pred_n, "gt_normals": gt_n})
    jobs["evaluate_mesh"] = (evaluate_mesh, (pred_mesh, gt_mesh), {"n_points": args.points})
    wall, cpu, results = _interleaved(jobs, args.repeat)
    rec = results.pop("metrics")
    results.pop("evaluate_mesh")
    ref = results["ckdtree"]
    diff = max(float(np.abs(r[i] - ref[i]).max()) for r in results.values() for i in (0, 1))
    out = {"points": args.points, "repeat": args.repeat, "backends_max_abs_diff": diff}
    out.update({f"{k}_s": round(v, 3) for k, v in wall.items()})
    out.update({f"{k}_cpu_s": round(v, 3) for k, v in cpu.items()})
    base = wall["ckdtree_morton"]
    out.update({f"{k}_over_ckdtree_morton": round(wall[k] / base, 3) for k in backends})
    out["metrics_over_nn"] = round(wall["metrics"] / base, 3)
    out["chamfer"] = round(rec["chamfer"], 6)
    return out


def _floor(args: argparse.Namespace) -> dict:
    meshes = {
        "sphere_r0.5": trimesh.creation.icosphere(subdivisions=5, radius=0.5),
        "cube_1": trimesh.creation.box(extents=(1.0, 1.0, 1.0)),
    }
    if args.mesh:
        m = load_mesh(args.mesh)
        m.apply_translation(-m.bounds.mean(axis=0))
        m.apply_scale(1.0 / np.ptp(m.bounds, axis=0).max())
        meshes[Path(args.mesh).stem] = m
    out: dict = {"points": args.points}
    for name, m in meshes.items():
        rec = evaluate_mesh(m, m, n_points=args.points, seed=0)
        out[name] = {
            "area": round(float(m.area), 4),
            "chamfer": round(rec["chamfer"], 6),
            "half_sqrt_area_over_n": round(0.5 * float(np.sqrt(m.area / args.points)), 6),
            "overall95": round(rec["overall95"], 6),
            "f1_at": {k: round(v, 4) for k, v in rec["f1_at"].items()},
            "normal_consistency": round(rec["normal_consistency"], 4),
        }
    return out


def _ssim_zero_padded(x: np.ndarray, y: np.ndarray) -> float:
    """SSIM map with zero padding and no border crop (conv2d(padding=5) implementations)."""
    from scipy.ndimage import gaussian_filter

    def f(a):
        return gaussian_filter(a, sigma=(1.5, 1.5, 0), truncate=3.5, mode="constant")

    c1, c2 = 0.01**2, 0.03**2
    mx, my = f(x), f(y)
    vx, vy, cxy = f(x * x) - mx**2, f(y * y) - my**2, f(x * y) - mx * my
    return float(
        (((2 * mx * my + c1) * (2 * cxy + c2)) / ((mx**2 + my**2 + c1) * (vx + vy + c2))).mean()
    )


def _ssim(args: argparse.Namespace) -> dict:
    from scipy.ndimage import gaussian_filter, uniform_filter
    from skimage import color, data
    from skimage.metrics import structural_similarity as sk

    x = data.astronaut().astype(np.float64) / 255.0  # [512, 512, 3]
    noise = np.random.default_rng(0).normal(scale=0.02, size=x.shape)
    y = np.clip(gaussian_filter(x, sigma=(0.7, 0.7, 0)) + noise, 0, 1)
    ours = ssim(x, y)
    g = dict(gaussian_weights=True, sigma=1.5, channel_axis=-1)
    gx, gy = color.rgb2gray(x), color.rgb2gray(y)
    dx, dy = uniform_filter(gx, 2)[::2, ::2], uniform_filter(gy, 2)[::2, ::2]
    variants = {
        "skimage_defaults_7x7_uniform_sample_cov": sk(x, y, data_range=1.0, channel_axis=-1),
        "sample_covariance": sk(x, y, use_sample_covariance=True, data_range=1.0, **g),
        "uniform_11x11_window": sk(
            x, y, win_size=11, use_sample_covariance=False, data_range=1.0, channel_axis=-1
        ),
        "grayscale_instead_of_per_channel": ssim(gx, gy),
        "no_border_crop_reflect_padding": float(
            sk(x, y, use_sample_covariance=False, data_range=1.0, full=True, **g)[1].mean()
        ),
        "zero_padding_no_crop": _ssim_zero_padded(x, y),
        "data_range_2": sk(x, y, use_sample_covariance=False, data_range=2.0, **g),
        "gray_2x_downsample_matlab_style": ssim(dx, dy),
    }
    return {"ssim": round(ours, 4), **{k: round(float(v) - ours, 4) for k, v in variants.items()}}


def _old_clamped(a: np.ndarray, b: np.ndarray, clamp: float = 0.1):
    """The clamped definition's query: bounded at `clamp`, on scipy's default (compacted) tree."""

    def side(x, y):
        ox, oy = morton_order(x), morton_order(y)
        d_sorted = cKDTree(y[oy], leafsize=32, balanced_tree=False).query(
            x[ox], k=1, workers=-1, distance_upper_bound=clamp
        )[0]
        d_sorted[~np.isfinite(d_sorted)] = clamp
        d = np.empty(len(x))
        d[ox] = d_sorted
        return d

    return side(a, b), side(b, a)


def _exact_plain(a: np.ndarray, b: np.ndarray):
    return nn_query_plain(a, b), nn_query_plain(b, a)


def _exact_fast(a: np.ndarray, b: np.ndarray):
    oa, ob = morton_order(a), morton_order(b)
    return nn_query(a, b, oa, ob), nn_query(b, a, ob, oa)


def _sklearn_dtu(a: np.ndarray, b: np.ndarray):
    from sklearn.neighbors import NearestNeighbors

    engine = NearestNeighbors(n_neighbors=1, algorithm="kd_tree", n_jobs=-1)
    d_ab = engine.fit(b).kneighbors(a, n_neighbors=1, return_distance=True)[0][:, 0]
    d_ba = engine.fit(a).kneighbors(b, n_neighbors=1, return_distance=True)[0][:, 0]
    return d_ab, d_ba


def _gt_geometry(spec: str):
    if spec.startswith("scene:"):
        import synthetic
        from synthetic.groundtruth import ground_truth

        return ground_truth(synthetic.load_scene(spec.split(":", 1)[1]))[0]
    return load_mesh(spec)


def _real(args: argparse.Namespace) -> dict:
    if not args.mesh or not args.gt:
        raise SystemExit("--what real needs --mesh M.ply and --gt G.ply (or --gt scene:NAME)")
    load_before = os.getloadavg()
    pred_mesh, gt_mesh = load_mesh(args.mesh), _gt_geometry(args.gt)
    pred, pred_n = sample_uniform(pred_mesh, args.points, seed=[0, 0])  # the protocol's streams
    gt, gt_n = sample_uniform(gt_mesh, args.points, seed=[0, 1])
    _open3d(pred[:1000], gt[:1000])  # import and warm up open3d outside the timings
    jobs = {
        "old_clamped": (_old_clamped, (pred, gt), {}),
        "exact_plain": (_exact_plain, (pred, gt), {}),
        "exact_fast": (_exact_fast, (pred, gt), {}),
        "open3d_tnt": (_open3d, (pred, gt), {}),
    }
    out: dict = {"points": args.points, "repeat": args.repeat, "mesh": args.mesh, "gt": args.gt}
    try:
        import sklearn  # noqa: F401

        jobs["sklearn_dtu"] = (_sklearn_dtu, (pred, gt), {})
    except ImportError:
        out["sklearn_dtu"] = "skipped: scikit-learn is not installed"
    kw = {"pred_normals": pred_n, "gt_normals": gt_n}
    jobs["metrics"] = (evaluate_points, (pred, gt), kw)
    jobs["evaluate_mesh"] = (evaluate_mesh, (pred_mesh, gt_mesh), {"n_points": args.points})
    wall, cpu, results = _interleaved(jobs, args.repeat)
    (ref_ab, ref_ba), (fast_ab, fast_ba) = results["exact_plain"], results["exact_fast"]
    out["exact_fast_equal"] = all(
        np.array_equal(x, y) for x, y in zip((*ref_ab, *ref_ba), (*fast_ab, *fast_ba))
    )
    old = results["old_clamped"]
    out["old_clamped_equal"] = bool(
        np.array_equal(old[0], np.minimum(ref_ab[0], 0.1))
        and np.array_equal(old[1], np.minimum(ref_ba[0], 0.1))
    )
    for name in ("open3d_tnt", "sklearn_dtu"):
        if name in results:
            got = results[name]
            out[f"{name}_max_abs_diff"] = max(
                float(np.abs(got[0] - ref_ab[0]).max()), float(np.abs(got[1] - ref_ba[0]).max())
            )
    out["far_pred"], out["far_gt"] = int((ref_ab[0] >= 0.1).sum()), int((ref_ba[0] >= 0.1).sum())
    rec = results["metrics"]
    out.update(chamfer=rec["chamfer"], chamfer_clamped=rec["chamfer_clamped"])
    out.update({f"{k}_s": round(v, 3) for k, v in wall.items()})
    out.update({f"{k}_cpu_s": round(v, 3) for k, v in cpu.items()})
    base = wall["exact_fast"]
    out.update({f"{k}_over_exact_fast": round(wall[k] / base, 3) for k in jobs})
    out["loadavg"] = [round(x, 2) for x in (*load_before, *os.getloadavg())]
    return out


def _obs(args: argparse.Namespace) -> dict:
    import synthetic
    from eval.filters import SceneObs
    from eval.protocols import PROTOCOLS, resolve, sample
    from synthetic import visibility
    from synthetic.groundtruth import ground_truth
    from synthetic.trace import intra_op_threads

    if not args.scene:
        raise SystemExit("--what obs needs --scene NAME")
    scene = synthetic.load_scene(args.scene)
    gt_mesh = ground_truth(scene)[0]
    gt = sample(gt_mesh, resolve("synthetic", n_points=args.points), "gt")
    knobs = PROTOCOLS["synthetic-obs"].knobs
    out: dict = {"scene": args.scene, "points": args.points, "loadavg_before": os.getloadavg()}
    with intra_op_threads(1):  # as scene_obs builds (synthetic.trace.intra_op_threads)
        (w, c), _ = _timed(visibility.volume_counts, scene, knobs["voxel"], knobs["margin"])
        out.update(volume_s=round(w, 1), volume_cpu_s=round(c, 1))
        (w, c), _ = _timed(visibility.point_camera_counts, scene, gt.points)
        out.update(point_counts_s=round(w, 1), point_counts_cpu_s=round(c, 1))
    visibility.scene_obs(scene, gt.points, knobs["voxel"], knobs["margin"])  # fill the cache
    (w, _), obs = _timed(visibility.scene_obs, scene, gt.points, knobs["voxel"], knobs["margin"])
    out["cached_s"] = round(w, 3)
    out.update(visibility.describe(obs, knobs["k"]))
    if args.mesh:
        mesh = load_mesh(args.mesh)
        plain = evaluate_mesh(mesh, gt, n_points=args.points)
        vis = evaluate_mesh(
            mesh, gt, protocol="synthetic-obs", n_points=args.points, obs=SceneObs(*obs)
        )
        for key in ("chamfer", "chamfer_clamped", "acc", "comp", "f1"):
            out[key], out[f"visible_{key}"] = plain[key], vis[key]
        out["visible_points"] = vis["protocol_params"]["points"]
    out["loadavg_after"] = os.getloadavg()
    return out


def run(argv: list[str]) -> dict:
    ap = argparse.ArgumentParser(prog="python -m bench eval_metrics")
    ap.add_argument("--what", choices=["speed", "floor", "ssim", "real", "obs"], default="speed")
    ap.add_argument("--points", type=int, default=1_000_000, help="points per side")
    ap.add_argument("--repeat", type=int, default=2, help="interleaved repeats; the best counts")
    ap.add_argument("--mesh", help="--what floor: an extra mesh file; --what real: the prediction")
    ap.add_argument("--gt", help="--what real: the GT mesh file, or scene:NAME (the GT cache)")
    ap.add_argument("--scene", help="--what obs: a bundled scene name")
    args = ap.parse_args(argv)
    modes = {"speed": _speed, "floor": _floor, "ssim": _ssim, "real": _real, "obs": _obs}
    return modes[args.what](args)
