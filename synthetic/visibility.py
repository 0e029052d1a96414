"""What the training cameras of a scene saw: per-GT-point camera counts and the observed volume.

The synthetic protocol counts in completeness GT surface that no training camera sees (inside a
tunnel, the underside of a floor); DTU restricts its evaluation to what its cameras observed with
an observation mask. `scene_obs` builds the synthetic counterpart as plain arrays (an
`Observation`; `eval.filters.SceneObs(*obs)` is what the protocol `synthetic-obs` consumes, so
this package never imports eval). docs/metrics.md has the definitions:

- a GT point p is *seen* by a training camera c when it projects inside c's image (in front of
  the camera) and the segment from p to the camera centre is unoccluded: sphere-traced against
  the scene's exact SDF (ray-cast for scenes made only of meshes, as the renderer does), starting
  `offset` along the segment so the point's own surface is not hit at once;
- a voxel centre x is *observed* by c when it projects inside c's image and lies in front of the
  first surface along the ray from c through x, or at most `margin` behind it: t_hit ≥ ‖x − c‖ −
  margin. Equivalently the segment from x' = x moved `margin` towards c, to c, is unoccluded,
  which is how undecided voxels are traced. Most voxels are decided by the camera's depth map:
  with t_min, t_max the smallest and largest ray depth over the 3×3 pixels around x's pixel,
  ‖x − c‖ ≤ t_min + margin is observed and ‖x − c‖ > t_max + margin is not; only the voxels in
  between (near surfaces and silhouettes) are sphere-traced. (A surface thinner than a pixel
  that hides x from every one of those 9 pixel rays can be missed by the first rule.)

Counts are stored (not a yes/no at some k): the protocol applies its own k. Cached beside the GT
cache (`$SURFBENCH_CACHE/gt/<gt key>-obsvol-<key>.npz` for the volume, `-obspts-` for the point
counts), keyed by the training cameras, the image size, the rule's parameters (voxel, margin,
offset, tracing settings), the points (point counts only) and `OBS_VERSION`, so any change of
cameras or rule builds anew.
"""

from __future__ import annotations

import hashlib
from typing import Any, NamedTuple

import numpy as np
import torch

from data.cache import cached_arrays
from data.dataset import pixel_rays
from synthetic import csg_program
from synthetic.groundtruth import cache_dir, gt_key
from synthetic.render import _intersect, camera_rig
from synthetic.scene import Scene
from synthetic.trace import intra_op_threads, ray_box

__all__ = ["OBS_VERSION", "Observation", "train_cameras", "point_camera_counts"]
__all__ += ["volume_grid", "volume_counts", "scene_obs", "describe"]

OBS_VERSION = 1  # bump when the rule changes: old cache entries are then ignored
OFFSET = 5e-3  # start of the visibility segment, × half the bbox diagonal (scene.scale)
CHUNK = 1 << 20  # rays traced together
VOLUME_CHUNK = 1 << 22  # voxel centres counted together (volume_counts)


class Observation(NamedTuple):
    """What the training cameras saw, as arrays (the fields of eval.filters.SceneObs)."""

    counts: np.ndarray  # [X, Y, Z] uint16: cameras observing each voxel centre
    bb: np.ndarray  # [2, 3]: the first and the last voxel centre
    res: float  # voxel size
    margin: float
    gt_counts: np.ndarray  # [M] uint16: cameras seeing each GT point
    key: str  # the cache key


def train_cameras(scene: Scene) -> tuple[np.ndarray, np.ndarray]:
    """Intrinsics [V, 3, 3] and camera-to-world [V, 4, 4] of the training views."""
    K, c2w, train_ids, _ = camera_rig(scene)
    return K[train_ids], c2w[train_ids]


def _project(points: np.ndarray, K: np.ndarray, c2w: np.ndarray, hw: tuple[int, int]):
    """Pixel (u, v) [N, 2] of points [N, 3] in one camera, and whether it lies in the image."""
    cam = (points - c2w[:3, 3]) @ c2w[:3, :3]  # world → camera (OpenCV axes), [N, 3]
    z = cam[:, 2]
    safe = np.where(z > 0, z, 1.0)
    u = K[0, 0] * cam[:, 0] / safe + K[0, 2]
    v = K[1, 1] * cam[:, 1] / safe + K[1, 2]
    h, w = hw
    inside = (z > 0) & (u >= 0) & (u < w) & (v >= 0) & (v < h)
    return np.stack([u, v], axis=-1), inside


def _unoccluded(scene: Scene, points: np.ndarray, eye: np.ndarray, offset: float) -> np.ndarray:
    """[N] bool: the segment from each point to `eye` is free of surface (after `offset`)."""
    out = np.zeros(len(points), dtype=bool)
    bbox = scene.bbox_tensor(torch.float32)
    for s in range(0, len(points), CHUNK):
        p = torch.from_numpy(points[s : s + CHUNK]).to(torch.float32)
        to_eye = torch.from_numpy(eye).to(torch.float32) - p
        length = to_eye.norm(dim=-1)
        d = to_eye / length[:, None]
        o = p + offset * d
        _, t_box = ray_box(o, d, bbox)  # the camera is outside the box: stop where the ray exits
        t_far = torch.minimum(t_box, length - offset)
        hit = _intersect(scene, o, d, torch.zeros_like(t_far), t_far).hit
        out[s : s + CHUNK] = ~hit.numpy()
    return out


def point_camera_counts(
    scene: Scene, points: np.ndarray, offset: float | None = None
) -> np.ndarray:
    """[M] uint16: how many training cameras see each point (module docstring)."""
    K, c2w = train_cameras(scene)
    hw = (scene.image.height, scene.image.width)
    off = OFFSET * scene.scale if offset is None else float(offset)
    points = np.asarray(points, dtype=np.float64)
    fast = csg_program.seen(scene, points, K, c2w, hw, off)
    if fast is not None:  # the same test, every camera's rays traced in C++ (kernels/csg.cpp)
        return fast.astype(np.uint16)
    counts = np.zeros(len(points), dtype=np.uint16)
    with torch.no_grad():
        for k, pose in zip(K, c2w):
            _, inside = _project(points, k, pose, hw)
            idx = np.flatnonzero(inside)
            counts[idx[_unoccluded(scene, points[idx], pose[:3, 3], off)]] += 1
    return counts


def _ray_depth(scene: Scene, K: np.ndarray, c2w: np.ndarray) -> np.ndarray:
    """[H, W] distance along each pixel's ray to the first surface (inf on a miss)."""
    h, w = scene.image.height, scene.image.width
    o, d = pixel_rays(torch.from_numpy(K), torch.from_numpy(c2w), h, w)
    o, d = o.to(torch.float32), d.to(torch.float32)
    t_near, t_far = ray_box(o, d, scene.bbox_tensor(torch.float32))
    tr = _intersect(scene, o, d, t_near, t_far)
    t = torch.where(tr.hit, tr.t, torch.full_like(tr.t, float("inf")))
    return t.reshape(h, w).numpy().astype(np.float64)


def volume_grid(scene: Scene, voxel: float, margin: float) -> tuple[np.ndarray, np.ndarray]:
    """The voxel centres' grid: shape [3] and bb [2, 3] (first and last centre), covering the
    scene bbox padded by `margin`."""
    lo = np.asarray(scene.bbox[0], dtype=np.float64) - margin
    hi = np.asarray(scene.bbox[1], dtype=np.float64) + margin
    shape = np.ceil((hi - lo) / voxel).astype(np.int64) + 1
    return shape, np.stack([lo, lo + (shape - 1) * voxel])


def _depth_bounds(scene: Scene, K: np.ndarray, c2w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The smallest and the largest ray depth over each pixel's 3×3 neighbourhood, [H, W] each."""
    from scipy.ndimage import maximum_filter, minimum_filter

    depth = _ray_depth(scene, K, c2w)
    lo = minimum_filter(depth, size=3, mode="nearest")
    return lo, maximum_filter(depth, size=3, mode="nearest")


def _observing_cameras(
    scene: Scene,
    centres: np.ndarray,
    K: np.ndarray,
    c2w: np.ndarray,
    bounds: list[tuple[np.ndarray, np.ndarray]],
    hw: tuple[int, int],
    margin: float,
) -> np.ndarray:
    """[N] uint16: how many of the cameras observe each of the voxel centres [N, 3]."""
    counts = np.zeros(len(centres), dtype=np.uint16)
    for k, pose, (lo, hi) in zip(K, c2w, bounds):
        uv, inside = _project(centres, k, pose, hw)
        idx = np.flatnonzero(inside)
        pix = uv[idx].astype(np.int64)  # floor: the pixel the centre falls in
        eye = pose[:3, 3]
        dist = np.linalg.norm(centres[idx] - eye, axis=-1)
        sure = dist <= lo[pix[:, 1], pix[:, 0]] + margin
        open_ = ~sure & (dist <= hi[pix[:, 1], pix[:, 0]] + margin)  # undecided: trace
        moved = centres[idx[open_]] + margin * (eye - centres[idx[open_]]) / dist[open_, None]
        traced = _unoccluded(scene, moved, eye, 0.0)
        counts[idx[sure]] += 1
        counts[idx[open_][traced]] += 1
    return counts


def volume_counts(
    scene: Scene, voxel: float, margin: float, chunk: int = VOLUME_CHUNK
) -> tuple[np.ndarray, np.ndarray]:
    """(counts [X, Y, Z] uint16, bb [2, 3]): training cameras observing each voxel centre.

    The centres are taken `chunk` at a time, in C order, so memory stays bounded: an airborne
    box of 16 × 16 × 5.5 at the protocol's voxel of 0.02 has 1.8e8 centres, whose coordinates
    and per-camera projections alone would take tens of GB. The counts do not depend on `chunk`.
    """
    shape, bb = volume_grid(scene, voxel, margin)
    axes = [bb[0, i] + np.arange(shape[i]) * voxel for i in range(3)]
    K, c2w = train_cameras(scene)
    hw = (scene.image.height, scene.image.width)
    counts = np.zeros(int(np.prod(shape)), dtype=np.uint16)
    with torch.no_grad():
        bounds = [_depth_bounds(scene, k, pose) for k, pose in zip(K, c2w)]
        for start in range(0, counts.size, chunk):
            ix, iy, iz = np.unravel_index(np.arange(start, min(start + chunk, counts.size)), shape)
            centres = np.stack([axes[0][ix], axes[1][iy], axes[2][iz]], axis=-1)
            counts[start : start + len(centres)] = _observing_cameras(
                scene, centres, K, c2w, bounds, hw, margin
            )
    return counts.reshape(*shape), bb


def _key(scene: Scene, rule: tuple, points: np.ndarray | None = None) -> str:
    """Hash of the training cameras, the image size, the rule's parameters, the tracing settings,
    the GT key and (for point counts) the points' bytes."""
    K, c2w = train_cameras(scene)
    rs = scene.render
    h = hashlib.sha256()
    for part in (K, c2w) if points is None else (K, c2w, np.asarray(points, dtype=np.float64)):
        h.update(np.ascontiguousarray(part).tobytes())
    size = (scene.image.height, scene.image.width)
    h.update(repr((OBS_VERSION, size, rule, rs.hit_eps, rs.max_steps, rs.step_scale)).encode())
    h.update(gt_key(scene).encode())
    return h.hexdigest()[:20]


def scene_obs(
    scene: Scene,
    gt_points: np.ndarray,
    voxel: float = 0.02,
    margin: float = 0.05,
    use_cache: bool = True,
    threads: int | None = 1,
) -> Observation:
    """The observation data of `scene` for the GT points an evaluation uses, cached on disk.

    gt_points [M, 3]: the GT points of the evaluation (e.g. eval.protocols.sample of the GT
    mesh); voxel, margin: the observed volume's voxel size and margin (the protocol
    synthetic-obs records both and checks they match its own). The volume and the point counts
    are cached apart (`<gt key>-obsvol-<key>.npz`, `<gt key>-obspts-<key>.npz`), so evaluations
    on other points (per-part figures) reuse the volume. `threads`: torch intra-op threads
    while tracing with torch (the compiled tracer, whose counts are the same at any thread
    count, takes the caller's).
    """
    if not (voxel > 0 and margin >= 0):
        raise ValueError(f"scene_obs: voxel must be > 0 and margin >= 0, got {voxel}, {margin}")
    offset = OFFSET * scene.scale
    vol_key = _key(scene, ("volume", voxel, margin))
    pts_key = _key(scene, ("points", offset), gt_points)
    folder = cache_dir()
    if csg_program.uses_kernel(scene):
        threads = None  # the kernel's counts do not depend on the thread count: use them all
    with intra_op_threads(threads):
        vol = cached_arrays(
            folder / f"{gt_key(scene)}-obsvol-{vol_key}.npz",
            lambda: dict(zip(("counts", "bb"), volume_counts(scene, voxel, margin))),
            use_cache,
        )
        pts = cached_arrays(
            folder / f"{gt_key(scene)}-obspts-{pts_key}.npz",
            lambda: {"gt_counts": point_camera_counts(scene, gt_points, offset)},
            use_cache,
        )
    key = f"{vol_key}-{pts_key}"
    return Observation(vol["counts"], vol["bb"], voxel, margin, pts["gt_counts"], key)


def describe(obs: Observation, k: int) -> dict[str, Any]:
    """Shares of the GT points and of the volume that count at k (for logs and docs)."""
    return {
        "gt_fraction": float((obs.gt_counts >= k).mean()),
        "volume_fraction": float((obs.counts >= k).mean()),
    }
