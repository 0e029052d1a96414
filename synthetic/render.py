"""Render a Scene into a Dataset: RGB, masks, z-depth, ray depth and normals, with exact GT.

Per pixel: a ray through the pixel centre (data/dataset.py `pixel_rays`), clipped to the
scene bbox (rays that miss it are never traced), sphere-traced to |f| < ε (ε = render.hit_eps ×
half the bbox diagonal), refined by Newton steps along the ray, shaded Lambertian with a hard
shadow ray towards the sun (synthetic/materials.py), or given the background on a miss. Scenes
made only of meshes are ray-cast on their triangles instead (see docs/scenes.md).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from data.dataset import Dataset, pixel_rays
from synthetic import csg_program
from synthetic.cameras import intrinsics
from synthetic.materials import view_lighting
from synthetic.meshsdf import mesh_ray_caster
from synthetic.scene import Scene
from synthetic.shapes import MeshShape
from synthetic.stress import apply_to_training, keep_views, retextured, stressed_meta
from synthetic.trace import Trace, intra_op_threads, ray_box, refine_hits, sphere_trace

__all__ = ["render", "render_views", "camera_rig"]

CHUNK_RAYS = 1 << 21  # rays traced together: one batch amortises the per-step overhead


def camera_rig(scene: Scene) -> tuple[np.ndarray, np.ndarray, list[int], list[int]]:
    """K [N, 3, 3], c2w [N, 4, 4] (float64), train ids, test ids; training views first."""
    train, test = scene.cameras.poses()
    c2w = torch.cat([train, test], dim=0)
    k = intrinsics(scene.image.width, scene.image.height, scene.cameras.fov_deg)
    n_train = train.shape[0]
    ids = list(range(c2w.shape[0]))
    return k.expand(c2w.shape[0], 3, 3).numpy().copy(), c2w.numpy(), ids[:n_train], ids[n_train:]


def _mesh_only(scene: Scene) -> bool:
    return all(isinstance(obj.shape, MeshShape) for obj in scene.objects)


def _intersect(
    scene: Scene, o: torch.Tensor, d: torch.Tensor, t_near: torch.Tensor, t_far: torch.Tensor
) -> Trace:
    """First hits inside [t_near, t_far]: sphere tracing, or exact ray casting when every object
    is a mesh (the same surface, far cheaper than closest-point queries at every step)."""
    rs = scene.render
    if _mesh_only(scene):
        cast = mesh_ray_caster([obj.shape for obj in scene.objects])
        inside = t_near < t_far
        t = torch.full_like(t_near, float("inf"))
        t[inside] = cast(o[inside] + t_near[inside, None] * d[inside], d[inside]) + t_near[inside]
        hit = t <= t_far
        return Trace(torch.where(hit, t, t_far.clamp(min=0.0)), hit, 1, 0)
    eps = rs.hit_eps * scene.scale
    compiled = csg_program.trace(scene, o, d, t_near, t_far, eps, rs.max_steps, rs.step_scale)
    if compiled is not None:  # the same tracing, a ray at a time in C++ (docs/scenes.md)
        return Trace(*compiled)
    return sphere_trace(scene.sdf, o, d, t_near, t_far, eps, rs.max_steps, rs.step_scale)


def _shade(
    scene: Scene,
    p: torch.Tensor,
    normals: torch.Tensor,
    sun: torch.Tensor,
    exposure: torch.Tensor,
) -> torch.Tensor:
    """Lambertian colour of hit points p [H, 3] with unit normals, per-point sun [H, 3]."""
    idx = scene.object_index(p)
    albedo = torch.zeros_like(p)
    for i, obj in enumerate(scene.objects):
        sel = idx == i
        if bool(sel.any()):
            albedo[sel] = scene.materials[obj.material].albedo(p[sel], scene.seed)
    cos = (normals * sun).sum(dim=-1).clamp(min=0.0)
    light = scene.lights.ambient + scene.lights.sun.intensity * cos * _sun_visible(
        scene, p, normals, sun, cos > 0
    )
    return (albedo * light[:, None] * exposure[:, None]).clamp(0.0, 1.0)


def _sun_visible(
    scene: Scene, p: torch.Tensor, normals: torch.Tensor, sun: torch.Tensor, lit: torch.Tensor
) -> torch.Tensor:
    """V(x) in {0, 1}: 1 when a shadow ray from x towards the sun leaves the bbox unblocked."""
    vis = torch.ones(p.shape[0], dtype=p.dtype, device=p.device)
    if not scene.lights.sun.shadows or not bool(lit.any()):
        return vis
    rs = scene.render
    o = p[lit] + normals[lit] * (rs.shadow_bias * scene.scale)
    d = sun[lit]
    bbox = scene.bbox_tensor(p.dtype, p.device)
    _, t_far = ray_box(o, d, bbox)
    vis[lit] = (~_intersect(scene, o, d, torch.zeros_like(t_far), t_far).hit).to(p.dtype)
    return vis


def _trace_chunk(
    scene: Scene, o: torch.Tensor, d: torch.Tensor, sun: torch.Tensor, exposure: torch.Tensor
) -> dict[str, torch.Tensor]:
    """Trace and shade one chunk of rays [R, 3]; returns rgb, t, hit, normal per ray."""
    rs = scene.render
    bbox = scene.bbox_tensor(o.dtype, o.device)
    t_near, t_far = ray_box(o, d, bbox)
    eps = rs.hit_eps * scene.scale
    tr = _intersect(scene, o, d, t_near, t_far)
    hit = tr.hit
    rgb = scene.background.radiance(d) * exposure[:, None]
    normal = torch.zeros_like(o)
    t = torch.full_like(t_near, float("inf"))
    if bool(hit.any()):
        oh, dh = o[hit], d[hit]
        steps = 0 if _mesh_only(scene) else rs.refine_steps  # ray casting is exact already
        th, g = refine_hits(scene.sdf, oh, dh, tr.t[hit], steps, 100 * eps)
        nh = g / g.norm(dim=-1, keepdim=True).clamp(min=1e-12)
        ph = oh + th[:, None] * dh
        rgb[hit] = _shade(scene, ph, nh, sun[hit], exposure[hit])
        normal[hit], t[hit] = nh, th
    return {"rgb": rgb.clamp(0.0, 1.0), "t": t, "hit": hit, "normal": normal}


def render_views(
    scene: Scene,
    K: np.ndarray,
    c2w: np.ndarray,
    exposure: torch.Tensor,
    sun: torch.Tensor,
    device: torch.device,
) -> dict[str, np.ndarray]:
    """Images, masks, depth, ray depth and normals for the given cameras (float32 tracing)."""
    h, w = scene.image.height, scene.image.width
    n = c2w.shape[0]
    per_chunk = max(1, CHUNK_RAYS // (h * w))
    parts: dict[str, list[torch.Tensor]] = {"rgb": [], "t": [], "hit": [], "normal": [], "z": []}
    for start in range(0, n, per_chunk):
        views = range(start, min(n, start + per_chunk))
        rays = [pixel_rays(torch.from_numpy(K[v]), torch.from_numpy(c2w[v]), h, w) for v in views]
        o = torch.cat([r[0] for r in rays]).to(device, torch.float32)
        d = torch.cat([r[1] for r in rays]).to(device, torch.float32)
        vid = torch.arange(views.start, views.stop, device=device).repeat_interleave(h * w)
        out = _trace_chunk(
            scene, o, d, sun.to(device, torch.float32)[vid], exposure.to(device, torch.float32)[vid]
        )
        fwd = torch.from_numpy(c2w[views.start : views.stop, :3, 2]).to(device, torch.float32)
        out["z"] = out["t"] * (d * fwd.repeat_interleave(h * w, dim=0)).sum(dim=-1)
        for k in parts:
            parts[k].append(out[k].cpu())
    cat = {k: torch.cat(v) for k, v in parts.items()}
    return {
        "images": cat["rgb"].reshape(n, h, w, 3).numpy().astype(np.float32),
        "masks": cat["hit"].reshape(n, h, w).numpy(),
        "depth": cat["z"].reshape(n, h, w).numpy().astype(np.float32),
        "ray_depth": cat["t"].reshape(n, h, w).numpy().astype(np.float32),
        "normals": cat["normal"].reshape(n, h, w, 3).numpy().astype(np.float32),
    }


def render(
    scene: Scene,
    device: str | torch.device | None = None,
    *,
    ground_truth: bool = True,
    threads: int | None = 1,
) -> Dataset:
    """Render every training and held-out view of `scene`, with exact ground truth.

    Returns a Dataset (data/dataset.py) whose views are the training views then the test
    views; gt_mesh / gt_points come from synthetic.groundtruth (cached on disk), gt_sdf is the
    scene's analytic SDF. `ground_truth=False` skips the GT mesh and points (gt_sdf is kept).
    `threads`: torch intra-op threads while rendering (synthetic.trace.intra_op_threads).
    """
    from synthetic.groundtruth import ground_truth as build_gt

    dev = torch.device(device) if device is not None else torch.device("cpu")
    K, c2w, train_ids, test_ids = camera_rig(scene)
    exposure, sun = view_lighting(scene.lights, len(train_ids), len(test_ids), scene.seed)
    stress = scene.stress
    if stress.active():  # thin the training views; the lighting draws stay those of the rig
        kept = keep_views(len(train_ids), stress.views)
        sel = kept + test_ids
        K, c2w, exposure, sun = K[sel], c2w[sel], exposure[sel], sun[sel]
        train_ids, test_ids = list(range(len(kept))), list(range(len(kept), len(sel)))
    meta: dict[str, Any] = _meta(scene, exposure)
    gt_mesh = gt_points = None
    with intra_op_threads(threads):
        with torch.no_grad():
            views = render_views(_shaded(scene), K, c2w, exposure, sun, dev)
        if stress.active():
            n = len(train_ids)
            centre = np.asarray(scene.bbox, dtype=np.float64).mean(axis=0)
            c2w[:n], views["images"][:n], poses = apply_to_training(
                c2w[:n], views["images"][:n], centre, stress
            )
            meta["stress"] = stressed_meta(stress, kept, poses)
        if ground_truth:
            gt_mesh, gt_points, gt_info = build_gt(scene)
            meta.update(gt_info)
    ds = Dataset(
        name=scene.name,
        K=K,
        c2w=c2w,
        train_ids=train_ids,
        test_ids=test_ids,
        bbox=np.asarray(scene.bbox, dtype=np.float64),
        gt_mesh=gt_mesh,
        gt_points=gt_points,
        gt_sdf=scene.sdf,
        meta=meta,
        scene=scene,
        gt_params={"taus": scene.gt.taus()} if scene.gt.tau is not None else {},
        **views,
    )
    ds.validate()
    return ds


def _shaded(scene: Scene) -> Scene:
    """The scene the images are shaded from: its materials swapped when `stress.texture` says
    so (the geometry, hence the GT, is the scene's own)."""
    materials = retextured(dict(scene.materials), scene.stress.texture)
    if materials is scene.materials or scene.stress.texture == "scene":
        return scene
    return scene.model_copy(update={"materials": materials})


def _meta(scene: Scene, exposure: torch.Tensor) -> dict[str, Any]:
    return {
        "scene": scene.name,
        "description": scene.description,
        "seed": scene.seed,
        "image_size": [scene.image.height, scene.image.width],
        "rig": type(scene.cameras).__name__,
        "fov_deg": scene.cameras.fov_deg,
        "intersector": "mesh_ray_cast" if _mesh_only(scene) else "sphere_trace",
        "exposure": [round(float(e), 6) for e in exposure],
        "scene_file": scene.source,
        "scene_file_hash": scene.file_hash,
        "scene_hash": scene.scene_hash(),
    }
