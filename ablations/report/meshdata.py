"""Mesh previews and their error distances, in one small file format that both the pictures
(Python) and the 3-D viewer (JavaScript, opened from file://) read.

A browser opening index.html from disk may not fetch() files or import modules, but it may run
a classic `<script src>`: so a preview is a script, `surfbenchData({...});`, whose JSON carries
the mesh in base64 (positions quantised to uint16 over the mesh's bounding box: a step of
extent / 65535, 3e-5 scene units for a [-1, 1]³ scene, far below the decimation's own error;
triangle indices as uint16 below 65536 vertices, else uint32). Python reads the same JSON back.

- `<stem>.preview.js` beside a run's mesh (and beside the GT mesh): the mesh decimated (quadric)
  to at most PREVIEW_FACES triangles, about 150 kB. It is written the first time a report needs
  it, from the full mesh, or from an older report's `<stem>.preview.ply` when the full mesh is
  gone (a committed report keeps previews, not the 5–25 MB meshes).
- `<stem>.points.js` beside the GT mesh: points sampled uniformly on the GT preview, which the
  viewer colours (a decimated mesh's flat faces are single large triangles: per-vertex colours
  would smear the distance across them).
- `<stem>.errors.js` beside a run's preview, the viewer's colours: the distance at each vertex
  of the run's preview to the GT surface (accuracy: where the run invents surface) and at each
  GT point to the run's surface (completeness: where it misses surface), as
  uint8 over the colour scale [0, 2τ], each against the full mesh when it is there, else the
  preview (recorded). Written once and kept (redone when a full mesh has appeared since, or a
  preview or τ changed), so a checkout with only the committed files shows the same colours.

The pictures (ablations/report/pictures.py) measure the distance at every rendered pixel's hit
point instead, with `DistanceTo`, against the full mesh when it is there.
"""

from __future__ import annotations

import base64
import hashlib
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "PREVIEW_FACES",
    "GT_PREVIEW_FACES",
    "GT_POINTS",
    "Points",
    "points_path",
    "gt_points",
    "Preview",
    "DistanceTo",
    "Target",
    "target",
    "preview_path",
    "legacy_preview_path",
    "errors_path",
    "load_mesh",
    "encode_preview",
    "read_preview",
    "preview_mesh",
    "point_distances",
    "viewer_errors",
    "read_js_data",
]

# 12k triangles: 0.0014 scene units of worst-case deviation from a 40k-triangle mesh of thin-rods'
# GT (mean 2e-5), 0.002 on csg-object's (mean 7e-5); τ is 0.01.
PREVIEW_FACES = 12_000
# The GT previews (one per scene, not per run) keep more: they are every picture's reference.
GT_PREVIEW_FACES = 40_000
GT_POINTS = 50_000  # the viewer's GT points (0.6 MB per scene; 50 kB of colours per run)
_CALL = "surfbenchData("


@dataclass(frozen=True)
class Preview:
    vertices: np.ndarray  # [V, 3] float64 (dequantised)
    faces: np.ndarray  # [F, 3] int64
    digest: str  # 16 hex digits of the file's sha256: what an errors file was computed for


def preview_path(mesh: Path) -> Path:
    """Where the preview of `mesh` lives: beside it, `<stem>.preview.js`."""
    mesh = Path(mesh)
    return mesh.with_name(f"{mesh.stem}.preview.js")


def legacy_preview_path(mesh: Path) -> Path:
    """The PLY preview of earlier reports (40k triangles, 0.76 MB), read when the mesh is gone."""
    mesh = Path(mesh)
    return mesh.with_name(f"{mesh.stem}.preview.ply")


def errors_path(mesh: Path) -> Path:
    mesh = Path(mesh)
    return mesh.with_name(f"{mesh.stem}.errors.js")


def load_mesh(path: Path | None) -> tuple[np.ndarray, np.ndarray] | None:
    """(vertices [V, 3], faces [F, 3]) of a mesh file (PLY, OBJ, … or a .preview.js), or None
    when missing or unreadable."""
    if path is None or not Path(path).is_file():
        return None
    if Path(path).name.endswith(".preview.js"):
        p = read_preview(Path(path))
        return None if p is None else (p.vertices, p.faces)
    import trimesh

    try:
        mesh = trimesh.load(path, force="mesh", process=False)
    except Exception:  # a corrupt file is a missing panel, not a crashed report
        return None
    return np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, dtype=np.int64)


def _b64(a: np.ndarray) -> str:
    return base64.b64encode(np.ascontiguousarray(a).tobytes()).decode("ascii")


def _unb64(s: str, dtype: Any) -> np.ndarray:
    return np.frombuffer(base64.b64decode(s), dtype=dtype)


def _js(data: dict) -> str:
    return f"{_CALL}{json.dumps(data, sort_keys=True, separators=(',', ':'))});\n"


def read_js_data(path: Path) -> dict | None:
    """The JSON object of a `surfbenchData({...});` file, or None when it is not one."""
    try:
        text = Path(path).read_text().strip()
    except (OSError, UnicodeDecodeError):
        return None
    if not (text.startswith(_CALL) and text.endswith(");")):
        return None
    try:
        data = json.loads(text[len(_CALL) : -2])
    except json.JSONDecodeError:
        return None
    return data if isinstance(data, dict) else None


def encode_preview(vertices: np.ndarray, faces: np.ndarray) -> str:
    """The preview file's text: positions as uint16 over [lo, hi], indices uint16/uint32."""
    v = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    lo, hi = (v.min(axis=0), v.max(axis=0)) if len(v) else (np.zeros(3), np.ones(3))
    span = np.where(hi > lo, hi - lo, 1.0)
    q = np.rint((v - lo) / span * 65535.0).astype("<u2")
    index = "uint16" if len(v) <= 65536 else "uint32"
    data = {
        "kind": "mesh", "lo": lo.tolist(), "hi": hi.tolist(), "vertices": len(v),
        "faces": len(f), "index": index, "positions_b64": _b64(q),
        "indices_b64": _b64(f.astype("<u2" if index == "uint16" else "<u4")),
    }  # fmt: skip
    return _js(data)


def read_preview(path: Path) -> Preview | None:
    data = read_js_data(path)
    if data is None or data.get("kind") != "mesh":
        return None
    lo, hi = np.asarray(data["lo"]), np.asarray(data["hi"])
    span = np.where(hi > lo, hi - lo, 1.0)
    q = _unb64(data["positions_b64"], "<u2").reshape(-1, 3).astype(np.float64)
    v = np.where(hi > lo, lo + q / 65535.0 * span, lo)
    f = _unb64(data["indices_b64"], "<u2" if data["index"] == "uint16" else "<u4")
    digest = hashlib.sha256(Path(path).read_bytes()).hexdigest()[:16]
    return Preview(v, f.reshape(-1, 3).astype(np.int64), digest)


def points_path(gt_mesh: Path) -> Path:
    gt_mesh = Path(gt_mesh)
    return gt_mesh.with_name(f"{gt_mesh.stem}.points.js")


@dataclass(frozen=True)
class Points:
    points: np.ndarray  # [N, 3] float64 (dequantised)
    normals: np.ndarray  # [N, 3] float64 unit (int8-quantised)
    digest: str


def _encode_points(points: np.ndarray, normals: np.ndarray, source: str) -> str:
    lo, hi = points.min(axis=0), points.max(axis=0)
    span = np.where(hi > lo, hi - lo, 1.0)
    q = np.rint((points - lo) / span * 65535.0).astype("<u2")
    n = np.rint(np.clip(normals, -1.0, 1.0) * 127.0).astype("i1")
    data = {
        "kind": "points", "lo": lo.tolist(), "hi": hi.tolist(), "count": len(points),
        "source": source, "positions_b64": _b64(q), "normals_b64": _b64(n),
    }  # fmt: skip
    return _js(data)


def gt_points(gt_mesh: Path, gt: Preview, count: int = GT_POINTS) -> Points:
    """`<stem>.points.js` beside the GT mesh: `count` points sampled uniformly by area on the GT
    preview (seeded, so the same preview gives the same points) with their face normals. The
    viewer colours them by their distance to a run: the preview's triangles are too large on
    flat faces to carry that per vertex. Rewritten when the GT preview changed."""
    path = points_path(gt_mesh)
    data = read_js_data(path) if path.is_file() else None
    if data is None or data.get("kind") != "points" or data.get("source") != gt.digest:
        import trimesh

        mesh = trimesh.Trimesh(gt.vertices, gt.faces, process=False)
        pts, face = trimesh.sample.sample_surface(mesh, count, seed=0)
        _write(path, _encode_points(np.asarray(pts), mesh.face_normals[face], gt.digest))
        data = read_js_data(path)
    lo, hi = np.asarray(data["lo"]), np.asarray(data["hi"])
    span = np.where(hi > lo, hi - lo, 1.0)
    q = _unb64(data["positions_b64"], "<u2").reshape(-1, 3).astype(np.float64)
    n = _unb64(data["normals_b64"], "i1").reshape(-1, 3).astype(np.float64) / 127.0
    digest = hashlib.sha256(path.read_bytes()).hexdigest()[:16]
    return Points(np.where(hi > lo, lo + q / 65535.0 * span, lo), n, digest)


def _decimate(v: np.ndarray, f: np.ndarray, max_faces: int) -> tuple[np.ndarray, np.ndarray]:
    if len(f) <= max_faces:
        return v, f
    import open3d as o3d

    m = o3d.geometry.TriangleMesh(
        o3d.utility.Vector3dVector(v), o3d.utility.Vector3iVector(f.astype(np.int32))
    )
    if len(f) > 8 * max_faces:
        # quadric decimation of a 1.3M-triangle GT mesh takes 31 s, vertex clustering to about
        # 4 x the target first 0.7 s and the two together 4 s (2026-12-17); the clustering's
        # error (under one voxel) is invisible at a preview's size. Triangles ~ 2 area / voxel^2.
        voxel = float(np.sqrt(2.0 * m.get_surface_area() / (4 * max_faces)))
        m = m.simplify_vertex_clustering(voxel_size=voxel)
    m = m.simplify_quadric_decimation(target_number_of_triangles=max_faces)
    return np.asarray(m.vertices), np.asarray(m.triangles).astype(np.int64)


def _write(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text)
    tmp.replace(path)  # atomic: a killed report never leaves half a file


def preview_mesh(mesh: Path | None, max_faces: int = PREVIEW_FACES) -> Path | None:
    """The preview of `mesh`, written if it is not there: from the mesh, else from an older
    report's PLY preview. None when there is nothing to make it from (or it cannot be read)."""
    if mesh is None:
        return None
    prev = preview_path(mesh)
    if prev.is_file():
        return prev
    loaded = load_mesh(mesh) or load_mesh(legacy_preview_path(mesh))
    if loaded is None:
        return None
    v, f = _decimate(*loaded, max_faces)
    _write(prev, encode_preview(v, f))
    return prev


class DistanceTo:
    """Unsigned distance to the triangles of one mesh (open3d's exact point-triangle distance),
    the mesh's scene built once for many queries."""

    def __init__(self, mesh: tuple[np.ndarray, np.ndarray]):
        import open3d as o3d

        v, f = mesh
        self.empty = len(f) == 0
        self._scene = o3d.t.geometry.RaycastingScene()
        if not self.empty:
            self._scene.add_triangles(
                o3d.core.Tensor(np.ascontiguousarray(v, dtype=np.float32)),
                o3d.core.Tensor(np.ascontiguousarray(f, dtype=np.uint32)),
            )

    def __call__(self, points: np.ndarray) -> np.ndarray:
        """[N] distances of points [N, 3]; +inf for every point when the mesh has no triangle."""
        if self.empty:
            return np.full(len(points), np.inf)
        import open3d as o3d

        q = o3d.core.Tensor(np.ascontiguousarray(points, dtype=np.float32).reshape(-1, 3))
        return self._scene.compute_distance(q, nthreads=1).numpy().astype(np.float64)


def point_distances(points: np.ndarray, mesh: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    """[N] unsigned distance of each point to the triangles of `mesh`."""
    return DistanceTo(mesh)(points)


@dataclass(frozen=True)
class Target:
    """The surface distances are measured against: the full mesh when present, else the
    preview, and which one it is."""

    mesh: tuple[np.ndarray, np.ndarray]
    full: bool


def target(mesh_path: Path | None, preview: Preview) -> Target:
    full = load_mesh(mesh_path) if mesh_path is not None else None
    if full is not None:
        return Target(full, True)
    return Target((preview.vertices, preview.faces), False)


def viewer_errors(
    run_mesh: Path,
    run_preview: Preview,
    gt_mesh: Path,
    gt_preview: Preview,
    points: Points,
    tau: float,
) -> Path:
    """`<stem>.errors.js` of a run, for the viewer's colours: at every vertex of the run's
    preview its distance to the GT surface (accuracy) and at every GT point (`gt_points`) its
    distance to the run's surface (completeness), as uint8 over [0, 2τ] (clipped; the colour
    scale's 256 steps), each against the full mesh where present. Kept when it was made for
    these previews, points and τ against meshes at least as good as those present now."""
    path = errors_path(run_mesh)
    full_run, full_gt = Path(run_mesh).is_file(), Path(gt_mesh).is_file()
    made_for = [run_preview.digest, gt_preview.digest, points.digest, tau]
    data = read_js_data(path) if path.is_file() else None
    if data is not None and data.get("kind") == "errors" and data.get("made_for") == made_for:
        better = (full_gt and not data.get("acc_full")) or (full_run and not data.get("comp_full"))
        if not better:
            return path
    gt, run = target(gt_mesh, gt_preview), target(run_mesh, run_preview)
    acc = DistanceTo(gt.mesh)(run_preview.vertices)
    comp = DistanceTo(run.mesh)(points.points)

    def u8(d: np.ndarray) -> str:
        scaled = np.nan_to_num(d / (2.0 * tau), nan=1.0, posinf=1.0)
        return _b64(np.rint(np.clip(scaled, 0.0, 1.0) * 255.0).astype("u1"))

    _write(
        path,
        _js({
            "kind": "errors", "made_for": made_for, "acc_full": gt.full, "comp_full": run.full,
            "acc_u8_b64": u8(acc), "comp_u8_b64": u8(comp),
        }),
    )  # fmt: skip
    return path
