"""Error pictures: where on the surface a variant fails.

Per scene and variant, one card (PNG): its median seed's preview from each of the scene's
viewpoints (ablations/report/views.py), two panels per view: the reconstruction coloured by its
distance to the GT (accuracy: where it invents surface) and the GT coloured by its distance to
the reconstruction (completeness: where it misses surface), on one fixed colour scale from 0 to
2τ (clipped above; τ the protocol's F-score threshold), with a colour bar. The distance is
measured at every pixel's hit point (so large flat triangles of a decimated preview do not
smear it), against the other surface's full mesh when it is there, else its preview
(ablations/report/meshdata.py). A GT card shows the ground truth normal-shaded from the same
views.

The renderer: open3d's offscreen renderer needs a GPU or Vulkan (headless here it fails with
"Failed to load vulkan library"), and pyrender needs OSMesa, which neither the project nor the
machine installs; so rays from a pinhole camera are cast with open3d's RaycastingScene, each hit
point is coloured by its distance to the other surface, and a headlight shades it:
c · (0.45 + 0.55 |n · d|). The output is deterministic (byte-identical PNGs for the same
files). The normal map (c = ½ + ½ (n·right, n·up, −n·forward), normals turned towards
the camera) shades the GT card. The camera looks at the GT's bounding box (else the union of
the meshes') from the view's direction, so every panel of one view shares it.
"""

from __future__ import annotations

import textwrap
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ablations.matrix.model import ViewSpec
from ablations.report.png import save_png

__all__ = [
    "Camera",
    "Card",
    "frame_camera",
    "camera_rays",
    "cast",
    "render_normals",
    "render_error",
    "error_colors",
    "scene_box",
    "error_card",
    "gt_card",
    "COLORMAP",
]

COLORMAP = "viridis"  # perceptually uniform and readable in grey and by colour-blind readers


@dataclass(frozen=True)
class Camera:
    eye: np.ndarray  # [3]
    forward: np.ndarray  # [3] unit, towards the target
    right: np.ndarray  # [3] unit
    up: np.ndarray  # [3] unit
    fov_deg: float
    size: int  # square image, pixels


@dataclass(frozen=True)
class Card:
    """One variant's error card: what its caption needs."""

    path: str  # relative PNG path
    against: str  # which meshes the distances were measured against


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


def frame_camera(
    lo: np.ndarray, hi: np.ndarray, view: Any, fov_deg: float = 30.0, size: int | None = None
) -> Camera:
    """A camera looking at the centre of the box [lo, hi] from `view.direction` (with
    `view.up`), just far enough that all 8 corners are inside the image with a 5 % margin: for
    each corner c (relative to the centre) and each image axis a, the distance D along the
    view direction d must satisfy |c·a| / (D − c·d) ≤ tan(fov/2). `size` defaults to
    `view.size` (a PictureSpec)."""
    centre = (lo + hi) / 2.0
    d = _unit(np.asarray(view.direction, dtype=np.float64))
    up = np.asarray(view.up, dtype=np.float64)
    if np.linalg.norm(np.cross(d, up)) < 1e-6 * np.linalg.norm(up):
        up = np.array([0.0, 1.0, 0.0]) if abs(d[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
    forward = -d
    right = _unit(np.cross(forward, up))
    cam_up = np.cross(right, forward)
    corners = np.array(
        [[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
    )
    rel = corners - centre  # [8, 3]
    t = np.tan(np.radians(fov_deg) / 2.0)
    lateral = np.maximum(np.abs(rel @ right), np.abs(rel @ cam_up))  # [8]
    dist = max(float(np.max(rel @ d + lateral / t)) * 1.05, 1e-6)
    px = int(size if size is not None else view.size)
    return Camera(centre + d * dist, forward, right, cam_up, fov_deg, px)


def camera_rays(cam: Camera) -> tuple[np.ndarray, np.ndarray]:
    """Origins and unit directions [size, size, 3] through pixel centres, row 0 at the top."""
    n = cam.size
    t = np.tan(np.radians(cam.fov_deg) / 2.0)
    s = (np.arange(n) + 0.5) / n * 2.0 - 1.0
    x, y = np.meshgrid(s * t, -s * t)  # [n, n] each: image x to the right, y up
    dirs = cam.forward + x[..., None] * cam.right + y[..., None] * cam.up  # [n, n, 3]
    dirs /= np.linalg.norm(dirs, axis=-1, keepdims=True)
    return np.broadcast_to(cam.eye, dirs.shape).copy(), dirs


def cast(vertices: np.ndarray, faces: np.ndarray, cam: Camera) -> dict[str, np.ndarray] | None:
    """open3d's ray cast of the camera's pixels: t_hit [n, n], primitive_ids [n, n],
    primitive_uvs [n, n, 2], primitive_normals [n, n, 3] and the ray directions; None when the
    mesh has no triangle."""
    if len(faces) == 0:
        return None
    import open3d as o3d

    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(
        o3d.core.Tensor(np.ascontiguousarray(vertices, dtype=np.float32)),
        o3d.core.Tensor(np.ascontiguousarray(faces, dtype=np.uint32)),
    )
    origins, dirs = camera_rays(cam)
    rays = np.concatenate([origins, dirs], axis=-1).astype(np.float32)  # [n, n, 6]
    hit = {k: v.numpy() for k, v in scene.cast_rays(o3d.core.Tensor(rays), nthreads=1).items()}
    hit["dirs"] = dirs
    return hit


def _facing(hit: dict[str, np.ndarray]) -> np.ndarray:
    """Hit normals turned towards the camera (marching-cubes meshes are not consistently
    oriented): [n, n, 3]."""
    normals = hit["primitive_normals"].astype(np.float64)
    flip = np.sum(normals * hit["dirs"], axis=-1) > 0
    normals[flip] *= -1
    return normals


def render_normals(vertices: np.ndarray, faces: np.ndarray, cam: Camera) -> np.ndarray:
    """[size, size, 3] float in [0, 1]: the normal map of the mesh (white where no hit)."""
    img = np.ones((cam.size, cam.size, 3))
    hit = cast(vertices, faces, cam)
    if hit is None:
        return img
    mask = np.isfinite(hit["t_hit"])
    n = _facing(hit)
    cam_n = np.stack([n @ cam.right, n @ cam.up, -(n @ cam.forward)], axis=-1)  # [n, n, 3]
    img[mask] = np.clip(0.5 + 0.5 * cam_n[mask], 0.0, 1.0)
    return img


def _shade(hit: dict[str, np.ndarray], mask: np.ndarray) -> np.ndarray:
    """Headlight shading factor [H] of the hit pixels: 0.45 + 0.55 |n · d|."""
    return 0.45 + 0.55 * np.abs(np.sum(_facing(hit)[mask] * hit["dirs"][mask], axis=-1))


def render_error(
    vertices: np.ndarray, faces: np.ndarray, distance: Any, vmax: float, cam: Camera
) -> np.ndarray:
    """[size, size, 3] in [0, 1]: each pixel's hit point coloured by `distance` (a callable
    [N, 3] -> [N], e.g. meshdata.DistanceTo of the other surface) on the scale [0, vmax],
    headlight-shaded; white background."""
    img = np.ones((cam.size, cam.size, 3))
    hit = cast(vertices, faces, cam)
    if hit is None:
        return img
    mask = np.isfinite(hit["t_hit"])
    points = cam.eye + hit["dirs"][mask] * hit["t_hit"][mask][:, None].astype(np.float64)
    c = error_colors(distance(points), vmax)
    img[mask] = np.clip(c * _shade(hit, mask)[:, None], 0.0, 1.0)
    return img


def error_colors(distances: np.ndarray, vmax: float) -> np.ndarray:
    """[V, 3] colours of distances on the fixed scale [0, vmax] (clipped above)."""
    import matplotlib

    cmap = matplotlib.colormaps[COLORMAP]
    d = np.nan_to_num(np.asarray(distances, dtype=np.float64), nan=vmax, posinf=vmax)
    return cmap(np.clip(d / vmax, 0.0, 1.0))[:, :3]


def scene_box(
    meshes: Sequence[tuple[np.ndarray, np.ndarray] | None],
) -> tuple[np.ndarray, np.ndarray] | None:
    """The bounding box of the first mesh given that has vertices (the GT first), or None."""
    for m in meshes:
        if m is not None and len(m[0]):
            return m[0].min(axis=0), m[0].max(axis=0)
    return None


def _figure(rows: int, cols: int, size: int, extra_h: float) -> tuple[Any, Any]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    label_w = 1.1  # inches for the row labels
    w = cols * size / 100.0 + label_w + 0.2
    h = rows * size / 100.0 + extra_h
    fig = plt.figure(figsize=(w, h), dpi=100)
    axes = [
        [
            fig.add_axes(
                (
                    (label_w + c * size / 100.0) / w,
                    1.0 - (0.6 + (r + 1) * size / 100.0) / h,
                    size / 100.0 / w,
                    size / 100.0 / h,
                )
            )
            for c in range(cols)
        ]
        for r in range(rows)
    ]
    return fig, axes


def _save(fig: Any, out_png: Path) -> None:
    import matplotlib.pyplot as plt

    out_png.parent.mkdir(parents=True, exist_ok=True)
    save_png(fig, out_png)
    plt.close(fig)


def _row_label(fig: Any, ax: Any, text: str) -> None:
    box = ax.get_position()
    lines = textwrap.fill(text, width=16)
    fig.text(0.01, box.y0 + box.height / 2, lines, ha="left", va="center", fontsize=8)


def error_card(
    title: str,
    run: tuple[np.ndarray, np.ndarray],
    gt: tuple[np.ndarray, np.ndarray],
    to_gt: Any,
    to_run: Any,
    views: Sequence[ViewSpec],
    size: int,
    tau: float,
    out_png: Path,
) -> None:
    """Rows = views; columns = accuracy (the run's surface coloured by `to_gt`, its distance to
    the GT) and completeness (the GT's surface coloured by `to_run`, its distance to the run),
    on the scale [0, 2τ] with its colour bar. `run` and `gt` are the meshes drawn (previews)."""
    import matplotlib
    import matplotlib.pyplot as plt

    box = scene_box([gt, run])
    fig, axes = _figure(len(views), 2, size, extra_h=1.4)
    vmax = 2.0 * tau
    for (ax_a, ax_c), view in zip(axes, views):
        cam = frame_camera(box[0], box[1], view, size=size)
        ax_a.imshow(render_error(run[0], run[1], to_gt, vmax, cam))
        ax_c.imshow(render_error(gt[0], gt[1], to_run, vmax, cam))
        for ax in (ax_a, ax_c):
            ax.set_axis_off()
        _row_label(fig, ax_a, view.label)
    axes[0][0].set_title("accuracy: reconstruction\ncoloured by distance to GT", fontsize=8)
    axes[0][1].set_title("completeness: GT coloured\nby distance to reconstruction", fontsize=8)
    fig.text(0.01, 1.0 - 0.08 / fig.get_size_inches()[1], title, fontsize=9, va="top")
    w, h = fig.get_size_inches()
    cax = fig.add_axes((1.1 / w, 0.42 / h, 2 * size / 100.0 / w, 0.14 / h))
    norm = matplotlib.colors.Normalize(0.0, vmax)
    bar = fig.colorbar(
        matplotlib.cm.ScalarMappable(norm=norm, cmap=COLORMAP), cax=cax, orientation="horizontal"
    )
    bar.set_ticks([0.0, tau / 2, tau, 1.5 * tau, vmax])
    bar.set_ticklabels(
        [f"{x:g}" for x in (0.0, tau / 2, tau)] + [f"{1.5 * tau:g}", f"≥ {vmax:g}"], fontsize=7
    )
    bar.set_label(f"distance (scene units; τ = {tau:g})", fontsize=8)
    _save(fig, out_png)
    plt.close("all")


def gt_card(
    gt: tuple[np.ndarray, np.ndarray], views: Sequence[ViewSpec], size: int, out_png: Path
) -> None:
    """The ground truth normal-shaded from each view (rows), for reference beside the cards."""
    box = scene_box([gt])
    fig, axes = _figure(len(views), 1, size, extra_h=0.8)
    for (ax,), view in zip(axes, views):
        cam = frame_camera(box[0], box[1], view, size=size)
        ax.imshow(render_normals(gt[0], gt[1], cam))
        ax.set_axis_off()
        _row_label(fig, ax, view.label)
    axes[0][0].set_title("ground truth\n(normal-shaded)", fontsize=8)
    fig.text(0.01, 1.0 - 0.08 / fig.get_size_inches()[1], "ground truth", fontsize=9, va="top")
    _save(fig, out_png)
