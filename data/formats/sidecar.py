"""What no public layout can hold: `surfbench.json` and the exact ground truth in `gt/`.

Every exporter writes its own layout plus these two (see docs/formats.md): surfbench.json (name,
split, bbox, image size, meta) and gt/ (exact mesh, surface points, depth, normals as float
arrays, so nothing is lost to 8-bit PNGs).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import trimesh

from data.dataset import Dataset
from data.formats.common import SIDECAR, FormatError

__all__ = ["GT_DIR", "write_sidecar", "read_sidecar", "apply_sidecar", "write_gt", "read_gt"]

GT_DIR = "gt"


# --- surfbench.json -----------------------------------------------------------------------------


def _jsonable(value: Any) -> tuple[bool, Any]:
    """(ok, value converted to plain JSON types); numpy scalars become floats/ints, tuples lists."""
    if isinstance(value, np.generic):
        value = value.item()
    if value is None or isinstance(value, (bool, int, str)):
        return True, value
    if isinstance(value, float):
        return math.isfinite(value), value
    if isinstance(value, (list, tuple)):
        items = [_jsonable(v) for v in value]
        return all(ok for ok, _ in items), [v for _, v in items]
    if isinstance(value, dict):
        out = {str(k): _jsonable(v) for k, v in value.items()}
        return True, {k: v for k, (ok, v) in out.items() if ok}
    return False, None


def write_sidecar(ds: Dataset, out_dir: Path, fmt: str) -> None:
    """Write `surfbench.json`: what the public layouts cannot carry (split, bbox, name, meta)."""
    _, meta = _jsonable(ds.meta)
    h, w = ds.hw
    doc = {
        "surfbench_format_version": 1,
        "name": ds.name,
        "format": fmt,
        "num_views": ds.num_views,
        "height": h,
        "width": w,
        "bbox": np.asarray(ds.bbox, dtype=np.float64).tolist(),
        "train_ids": [int(i) for i in ds.train_ids],
        "test_ids": [int(i) for i in ds.test_ids],
        "has_masks": ds.masks is not None,
        "meta": meta,
        "meta_dropped": sorted(set(map(str, ds.meta)) - set(meta)),
    }
    (out_dir / SIDECAR).write_text(json.dumps(doc, indent=1))


def _sidecar_field(doc: dict, key: str, path: Path) -> Any:
    if key not in doc:
        raise FormatError(f"{path}: missing key {key!r} (re-export the dataset or delete the file)")
    return doc[key]


def read_sidecar(root: Path) -> dict | None:
    """The parsed `surfbench.json` of a dataset folder, or None when the folder has none."""
    path = root / SIDECAR
    if not path.exists():
        return None
    try:
        doc = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise FormatError(f"{path}: not valid JSON ({e})") from e
    if not isinstance(doc, dict):
        raise FormatError(f"{path}: expected a JSON object at the top level")
    return doc


def apply_sidecar(ds: Dataset, root: Path, doc: dict) -> Dataset:
    """Overwrite the derived name/split/bbox/meta of `ds` with the recorded ones, check sizes."""
    path = root / SIDECAR
    n, (h, w) = ds.num_views, ds.hw
    recorded = (
        _sidecar_field(doc, "num_views", path),
        _sidecar_field(doc, "height", path),
        _sidecar_field(doc, "width", path),
    )
    if recorded != (n, h, w):
        raise FormatError(
            f"{path}: records {recorded[0]} views of {recorded[1]}x{recorded[2]} but the folder "
            f"holds {n} views of {h}x{w}; re-export the dataset"
        )
    ds.name = str(_sidecar_field(doc, "name", path))
    ds.train_ids = [int(i) for i in _sidecar_field(doc, "train_ids", path)]
    ds.test_ids = [int(i) for i in _sidecar_field(doc, "test_ids", path)]
    bbox = np.asarray(_sidecar_field(doc, "bbox", path), dtype=np.float64)
    if bbox.shape != (2, 3):
        raise FormatError(f"{path}: 'bbox' must be [[xmin, ymin, zmin], [xmax, ymax, zmax]]")
    ds.bbox = bbox
    ds.sphere = None  # the recorded bbox is the region to reconstruct (no IDR sphere)
    ds.meta = dict(_sidecar_field(doc, "meta", path))
    if not doc.get("has_masks", True):
        ds.masks = None  # IDR always writes mask/ (NeuS needs it); all-255 masks mean "none"
    return ds


# --- gt/ ----------------------------------------------------------------------------------------


def write_ply_double(path: Path, vertices: np.ndarray, faces: np.ndarray) -> None:
    """Binary PLY with float64 vertices: trimesh 5.2 writes float32, which is not exact."""
    vertices = np.ascontiguousarray(vertices, dtype="<f8")  # [V, 3]
    faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)  # [F, 3]
    header = (
        "ply\nformat binary_little_endian 1.0\ncomment surfbench ground truth\n"
        f"element vertex {len(vertices)}\nproperty double x\nproperty double y\n"
        f"property double z\nelement face {len(faces)}\n"
        "property list uchar int vertex_indices\nend_header\n"
    )
    packed = np.zeros(len(faces), dtype=[("n", "u1"), ("idx", "<i4", (3,))])
    packed["n"], packed["idx"] = 3, faces
    path.write_bytes(header.encode("ascii") + vertices.tobytes() + packed.tobytes())


def write_gt(ds: Dataset, out_dir: Path) -> None:
    """Write the exact ground truth that exists: gt_mesh.ply, gt_points.npy, depth/normals .npy."""
    gt = out_dir / GT_DIR
    arrays = {"depth": ds.depth, "ray_depth": ds.ray_depth, "normals": ds.normals}
    if ds.gt_mesh is None and ds.gt_points is None and all(a is None for a in arrays.values()):
        return
    gt.mkdir(exist_ok=True)
    if ds.gt_mesh is not None:
        write_ply_double(gt / "gt_mesh.ply", ds.gt_mesh.vertices, ds.gt_mesh.faces)
    if ds.gt_points is not None:
        np.save(gt / "gt_points.npy", np.asarray(ds.gt_points))
    for key, arr in arrays.items():
        if arr is not None:
            np.save(gt / f"{key}.npy", np.asarray(arr, dtype=np.float32))


def _load_npy(path: Path, shape: tuple[int, ...] | None) -> np.ndarray:
    try:
        arr = np.load(path, allow_pickle=False)
    except (OSError, ValueError) as e:
        raise FormatError(f"{path}: cannot read ({e})") from e
    if shape is not None and arr.shape != shape:
        raise FormatError(f"{path}: shape {arr.shape}, expected {shape} to match the images")
    return arr


def read_gt(ds: Dataset, root: Path, per_pixel: bool = True) -> Dataset:
    """Attach whatever `gt/` holds to `ds` (in place) and return it; without `per_pixel` the
    depth, ray depth and normals are not read (a downscaled read drops them anyway)."""
    gt = root / GT_DIR
    if not gt.is_dir():
        return ds
    n, (h, w) = ds.num_views, ds.hw
    if (gt / "gt_mesh.ply").exists():
        try:
            ds.gt_mesh = trimesh.load(gt / "gt_mesh.ply", process=False, force="mesh")
        except Exception as e:  # trimesh raises many types on a corrupt file
            raise FormatError(f"{gt / 'gt_mesh.ply'}: cannot read mesh ({e})") from e
    if (gt / "gt_points.npy").exists():
        ds.gt_points = _load_npy(gt / "gt_points.npy", None)
    for key, shape in (("depth", (n, h, w)), ("ray_depth", (n, h, w)), ("normals", (n, h, w, 3))):
        if per_pixel and (gt / f"{key}.npy").exists():
            setattr(ds, key, _load_npy(gt / f"{key}.npy", shape))
    return ds
