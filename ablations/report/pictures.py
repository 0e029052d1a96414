"""Qualitative pictures: every variant's mesh normal-shaded from one camera, side by side.

Headless, without OpenGL: rays from a pinhole camera are cast with open3d's RaycastingScene;
the hit triangle's normal, turned towards the camera and expressed in camera axes, is the colour
(the usual normal map: c = ½ + ½ (n·right, n·up, −n·forward)); the background is white. The
camera looks at the ground-truth mesh's bounding box (else the union of the meshes') from
`pictures.direction`, so every panel of a scene shares it, as in the papers' figures.

Panels are drawn from each mesh's decimated preview (`<stem>.preview.ply`, at most
PREVIEW_FACES triangles, written beside the mesh the first time). A committed report keeps the
previews but not the full meshes (5–25 MB each), so `--report-only` in a fresh checkout
redraws the same pictures.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ablations.matrix import PictureSpec

__all__ = [
    "Camera",
    "frame_camera",
    "camera_rays",
    "render_normals",
    "load_mesh",
    "preview_path",
    "preview_mesh",
    "scene_picture",
]

PREVIEW_FACES = 40_000  # plenty for a panel of a few hundred pixels; 0.76 MB as binary PLY


@dataclass(frozen=True)
class Camera:
    eye: np.ndarray  # [3]
    forward: np.ndarray  # [3] unit, towards the target
    right: np.ndarray  # [3] unit
    up: np.ndarray  # [3] unit
    fov_deg: float
    size: int  # square image, pixels


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


def frame_camera(
    lo: np.ndarray, hi: np.ndarray, spec: PictureSpec, fov_deg: float = 30.0
) -> Camera:
    """A camera that sees the whole box [lo, hi]: distance = radius / sin(fov/2) · 1.1."""
    centre = (lo + hi) / 2.0
    radius = max(float(np.linalg.norm(hi - lo)) / 2.0, 1e-6)
    d = _unit(np.asarray(spec.direction, dtype=np.float64))
    up = np.asarray(spec.up, dtype=np.float64)
    if np.linalg.norm(np.cross(d, up)) < 1e-6 * np.linalg.norm(up):
        up = np.array([0.0, 1.0, 0.0]) if abs(d[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
    eye = centre + d * radius / np.sin(np.radians(fov_deg) / 2.0) * 1.1
    forward = _unit(centre - eye)
    right = _unit(np.cross(forward, up))
    return Camera(eye, forward, right, np.cross(right, forward), fov_deg, spec.size)


def camera_rays(cam: Camera) -> tuple[np.ndarray, np.ndarray]:
    """Origins and unit directions [size, size, 3] through pixel centres, row 0 at the top."""
    n = cam.size
    t = np.tan(np.radians(cam.fov_deg) / 2.0)
    s = (np.arange(n) + 0.5) / n * 2.0 - 1.0
    x, y = np.meshgrid(s * t, -s * t)  # [n, n] each: image x to the right, y up
    dirs = cam.forward + x[..., None] * cam.right + y[..., None] * cam.up  # [n, n, 3]
    dirs /= np.linalg.norm(dirs, axis=-1, keepdims=True)
    return np.broadcast_to(cam.eye, dirs.shape).copy(), dirs


def render_normals(vertices: np.ndarray, faces: np.ndarray, cam: Camera) -> np.ndarray:
    """[size, size, 3] float in [0, 1]: the normal map of the mesh (white where no hit)."""
    import open3d as o3d

    img = np.ones((cam.size, cam.size, 3))
    if len(faces) == 0:
        return img
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(
        o3d.core.Tensor(np.ascontiguousarray(vertices, dtype=np.float32)),
        o3d.core.Tensor(np.ascontiguousarray(faces, dtype=np.uint32)),
    )
    origins, dirs = camera_rays(cam)
    rays = np.concatenate([origins, dirs], axis=-1).astype(np.float32)  # [n, n, 6]
    hit = scene.cast_rays(o3d.core.Tensor(rays), nthreads=1)
    t_hit = hit["t_hit"].numpy()  # [n, n]
    normals = hit["primitive_normals"].numpy().astype(np.float64)  # [n, n, 3]
    mask = np.isfinite(t_hit)
    # Marching-cubes meshes are not consistently oriented: turn every normal to face the camera.
    flip = np.sum(normals * dirs, axis=-1) > 0
    normals[flip] *= -1
    cam_n = np.stack(
        [normals @ cam.right, normals @ cam.up, -(normals @ cam.forward)], axis=-1
    )  # [n, n, 3]
    img[mask] = np.clip(0.5 + 0.5 * cam_n[mask], 0.0, 1.0)
    return img


def load_mesh(path: Path | None) -> tuple[np.ndarray, np.ndarray] | None:
    """(vertices [V, 3], faces [F, 3]) of a mesh file, or None when missing or unreadable."""
    if path is None or not Path(path).is_file():
        return None
    import trimesh

    try:
        mesh = trimesh.load(path, force="mesh", process=False)
    except Exception:  # a corrupt file is a missing panel, not a crashed report
        return None
    return np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, dtype=np.int64)


def preview_path(mesh: Path) -> Path:
    """Where the preview of `mesh` lives: beside it, `<stem>.preview.ply`."""
    mesh = Path(mesh)
    return mesh.with_name(f"{mesh.stem}.preview.ply")


def preview_mesh(mesh: Path | None, max_faces: int = PREVIEW_FACES) -> Path | None:
    """The preview of `mesh`, written (quadric decimation) if the mesh is there and it is not.

    Returns None when neither exists or the mesh cannot be read; a mesh that is already small
    is copied as it is."""
    if mesh is None:
        return None
    prev = preview_path(mesh)
    if prev.is_file():
        return prev
    loaded = load_mesh(mesh)
    if loaded is None:
        return None
    import trimesh

    v, f = loaded
    if len(f) > max_faces:
        import open3d as o3d

        m = o3d.geometry.TriangleMesh(
            o3d.utility.Vector3dVector(v), o3d.utility.Vector3iVector(f.astype(np.int32))
        )
        m = m.simplify_quadric_decimation(target_number_of_triangles=max_faces)
        v, f = np.asarray(m.vertices), np.asarray(m.triangles)
    tmp = prev.with_suffix(".tmp.ply")
    trimesh.Trimesh(v.astype(np.float32), f, process=False).export(tmp)
    tmp.replace(prev)  # atomic: a killed report never leaves half a preview
    return prev


def _bounds(
    meshes: Sequence[tuple[np.ndarray, np.ndarray] | None],
) -> tuple[np.ndarray, np.ndarray] | None:
    pts = [v for m in meshes if m is not None for v in (m[0],) if len(v)]
    if not pts:
        return None
    allp = np.concatenate(pts)
    return allp.min(axis=0), allp.max(axis=0)


def scene_picture(
    panels: Sequence[tuple[str, Path | None]], gt: Path | None, spec: PictureSpec, out_png: Path
) -> bool:
    """Write one PNG: the GT (when given) then each (label, mesh path) panel; False if no mesh."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    gt_mesh = load_mesh(gt)
    meshes = [load_mesh(p) for _, p in panels]
    box = _bounds([gt_mesh]) or _bounds(meshes)
    if box is None:
        return False
    cam = frame_camera(box[0], box[1], spec)
    cols = ([("ground truth", gt_mesh)] if gt_mesh is not None else []) + [
        (label, m) for (label, _), m in zip(panels, meshes)
    ]
    fig, axes = plt.subplots(1, len(cols), figsize=(2.4 * len(cols), 2.7), squeeze=False)
    for ax, (label, mesh) in zip(axes[0], cols):
        if mesh is None:
            ax.imshow(np.full((spec.size, spec.size, 3), 0.92))
            ax.text(0.5, 0.5, "no mesh", ha="center", va="center", transform=ax.transAxes)
        else:
            ax.imshow(render_normals(mesh[0], mesh[1], cam))
        ax.set_title(label, fontsize=9)
        ax.axis("off")
    fig.tight_layout()
    out_png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out_png, dpi=100)
    plt.close(fig)
    return True
