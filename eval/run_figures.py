"""The figures of one finished run for metrics.json: what needs only its mesh, its held-out
renders and the dataset, never the model (docs/metrics.md).

Geometry is measured under the dataset's protocol (`gt_protocol`: synthetic, or dtu with DTU's
points, ObsMask and plane), with the masked record `visible` for a scene rendered by
`synthetic`; per-part figures for such a scene; PSNR / SSIM of rendered held-out views; and, for
a dataset with masks, the silhouette IoU of the mesh against its held-out masks (`mask_iou`),
which needs no GT mesh. The trainer renders the views (recon/heldout.py) and calls these.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import torch

from data.dataset import Dataset, pixel_rays
from eval import metadata

__all__ = [
    "GEOMETRY_KEYS",
    "UNUSED_MASKS",
    "empty_metrics",
    "finite_or_none",
    "image_figures",
    "geometry_figures",
    "part_figures",
    "silhouettes",
    "mask_figures",
    "mask_setting",
    "data_record",
]

# The flat geometry keys of metrics.json (docs/metrics.md), from eval.metadata.
GEOMETRY_KEYS = metadata.GEOMETRY_KEYS


def finite_or_none(d: Any) -> Any:
    """JSON has no NaN / inf: they become None (recursively)."""
    if isinstance(d, dict):
        return {k: finite_or_none(v) for k, v in d.items()}
    if isinstance(d, float) and not math.isfinite(d):
        return None
    return d


def empty_metrics() -> dict[str, Any]:
    """metrics.json with every metric key present and None (a run without that measurement)."""
    out: dict[str, Any] = {k: None for k in GEOMETRY_KEYS}
    out.update(psnr=None, ssim=None, mask_iou=None, protocol=None, parts=None, visible=None)
    return out


def geometry_figures(mesh: Any, dataset: Dataset, n_points: int | None = None) -> dict[str, Any]:
    """eval.geometry.evaluate_mesh against the dataset's ground truth ({} when it has none).

    For a dataset rendered from a synthetic scene, `visible` holds the record of protocol
    synthetic-obs on the same points (only what ≥ k training cameras saw; synthetic.visibility,
    cached per scene) with the same metric keys plus `gt_fraction`, the share of GT points
    that count; None for imported data.
    """
    gt = dataset.gt_mesh if dataset.gt_mesh is not None else dataset.gt_points
    if gt is None:
        return {}
    from eval.geometry import evaluate_mesh
    from eval.meshio import as_gt
    from eval.protocols import PROTOCOLS, resolve, sample

    if dataset.gt_protocol != "synthetic":  # a real dataset's GT, e.g. DTU's points in mm
        uniform = PROTOCOLS[dataset.gt_protocol].sampling == "uniform"
        rec = evaluate_mesh(
            mesh, gt, protocol=dataset.gt_protocol, n_points=n_points if uniform else None,
            **dataset.gt_params,
        )  # fmt: skip
        return {**rec, "visible": None}
    taus = dataset.gt_params.get("taus")  # a scene's own τ (synthetic.scene.GtSpec.tau)
    if dataset.scene is None or dataset.gt_mesh is None:
        rec = evaluate_mesh(mesh, gt, protocol="synthetic", n_points=n_points, taus=taus)
        return {**rec, "visible": None}
    # sample the GT once, as the protocol would, so both records and the camera counts share it
    gt_set = sample(as_gt(dataset.gt_mesh), resolve("synthetic", n_points=n_points), "gt")
    out, visible = _with_visible(mesh, dataset, gt_set, n_points, taus)
    out["visible"] = visible
    return out


def _with_visible(
    mesh: Any, dataset: Dataset, gt_set: Any, n_points: int | None, taus: Any = None
) -> tuple:
    """The unmasked record and the masked one (synthetic-obs) from one set of distances."""
    from eval.filters import SceneObs
    from eval.geometry import evaluate_mesh_and_visible
    from eval.protocols import PROTOCOLS
    from synthetic.visibility import scene_obs

    knobs = PROTOCOLS["synthetic-obs"].knobs
    obs = SceneObs(*scene_obs(dataset.scene, gt_set.points, knobs["voxel"], knobs["margin"]))
    rec, masked = evaluate_mesh_and_visible(mesh, gt_set, obs, n_points, taus=taus)
    visible = {k: masked[k] for k in GEOMETRY_KEYS}
    visible.update(
        gt_fraction=masked["protocol_params"]["points"].get("gt_fraction"),
        protocol=masked["protocol"], status=masked["status"], reason=masked["reason"],
    )  # fmt: skip
    return dict(rec), visible


def part_figures(mesh: Any, dataset: Dataset, n_points: int) -> dict[str, Any] | None:
    """Per-part comp / acc / F1 at 0.01, each part's share of the error and the share of its GT
    seen by ≥ k training cameras (eval.part_metrics), for a dataset rendered from a synthetic scene;
    None for imported data or a failed mesh."""
    if dataset.scene is None:
        return None
    from eval.part_metrics import evaluate_parts

    taus = dataset.gt_params.get("taus")
    kw = {"tau": taus[0]} if taus else {}
    rec = evaluate_parts(mesh, dataset.scene, n_points=n_points, **kw)
    if rec["status"] != "ok":
        return None
    keep = ("comp", "acc", "f1", "share_comp", "share_acc", "visible_fraction")
    return {name: {k: part[k] for k in keep} for name, part in rec["parts"].items()}


def image_figures(preds: np.ndarray, dataset: Dataset, views: list[int]) -> dict[str, Any]:
    """PSNR / SSIM of held-out renders `preds` [V, H, W, 3] against the images of `views`
    (eval.image.image_metrics); {} without views."""
    if len(views) == 0:
        return {}
    from eval.image import image_metrics

    gts = dataset.float_images(list(views))
    m = image_metrics(preds, gts)
    return {"psnr": float(m["psnr"]), "ssim": float(m["ssim"])}


def silhouettes(mesh: Any, dataset: Dataset, views: list[int]) -> np.ndarray:
    """[V, H, W] bool: the pixels of `views` whose ray through the pixel centre hits the mesh
    (open3d's RaycastingScene; world units, the dataset's cameras)."""
    import open3d as o3d  # imported here: open3d's import is slow and only this needs it

    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(
        o3d.core.Tensor(np.asarray(mesh.vertices, np.float32)),
        o3d.core.Tensor(np.asarray(mesh.faces, np.uint32)),
    )
    h, w = dataset.hw
    out = np.zeros((len(views), h, w), bool)
    for j, v in enumerate(views):
        K = torch.as_tensor(dataset.K[v], dtype=torch.float64)
        o, d = pixel_rays(K, torch.as_tensor(dataset.c2w[v], dtype=torch.float64), h, w)
        rays = torch.cat([o, d], dim=-1).float().numpy()
        hit = scene.cast_rays(o3d.core.Tensor(rays))["t_hit"].numpy()
        out[j] = np.isfinite(hit).reshape(h, w)
    return out


def mask_figures(mesh: Any, dataset: Dataset, views: list[int]) -> dict[str, Any]:
    """`mask_iou`: the mean over `views` of |S ∩ M| / |S ∪ M|, S the mesh's silhouette
    (`silhouettes`) and M the view's mask; {} without masks, views or faces. A geometry figure
    for datasets without a GT mesh (docs/formats.md, "Real scans")."""
    if dataset.masks is None or not views or len(getattr(mesh, "faces", ())) == 0:
        return {}
    sil = silhouettes(mesh, dataset, views)
    masks = dataset.masks[list(views)]
    inter = (sil & masks).sum(axis=(1, 2))
    union = (sil | masks).sum(axis=(1, 2))
    iou = np.where(union > 0, inter / np.maximum(union, 1), 1.0)  # nothing and nothing agree
    return {"mask_iou": float(iou.mean())}


# what metrics.json `masks: unused` means; the trainer says it once per run (%r: the dataset)
UNUSED_MASKS = (
    "dataset %r has masks, but loss.mask_weight is 0: they are not used, and the background "
    "(a table, a backdrop) is reconstructed with the object; --set loss.mask_weight=0.1 trains "
    "with them (metrics.json masks: unused)"
)


def mask_setting(dataset: Dataset, mask_weight: float) -> str:
    """What the run did with the dataset's masks: 'used' (loss.mask_weight > 0), 'unused'
    (masks there, weight 0: the unmasked setting, background and all) or 'none'."""
    if dataset.masks is None:
        return "none"
    return "used" if mask_weight > 0 else "unused"


def data_record(dataset: Dataset) -> dict[str, Any] | None:
    """metrics.json `data`: how a dataset read from disk was read (path, format, downscale,
    max_side, the size of its files) and the size trained on; None for a rendered scene."""
    if dataset.source is None:
        return None
    return {**dataset.source, "hw": list(dataset.hw), "views": dataset.num_views}
