"""NeRF layout: transforms.json (nerfstudio, instant-ngp) or transforms_{train,test}.json (Blender).

Poses are camera-to-world in the OpenGL/Blender camera convention (x right, y up, z backwards);
ours are OpenCV (x right, y down, z forward): c2w_gl = c2w_cv · diag(1, −1, −1, 1), and back
with the same matrix (it is its own inverse). Intrinsics are in pixels with pixel centres at
(u + 0.5, v + 0.5), as nerfstudio and instant-ngp generate rays, so K passes through unchanged.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from data.cameras import pinhole_params
from data.dataset import Dataset
from data.formats.common import (
    FormatError,
    bbox_from_cameras,
    every_nth_split,
    read_images,
    read_masks,
    write_mask,
    write_rgb,
)

__all__ = ["CV_TO_GL", "TRANSFORMS", "BLENDER_SPLITS", "write_nerf", "read_nerf"]

CV_TO_GL = np.diag([1.0, -1.0, -1.0, 1.0])  # flips the camera's y and z axes
TRANSFORMS = "transforms.json"
BLENDER_SPLITS = ("transforms_train.json", "transforms_test.json")  # _val.json is not read
INTRINSIC_KEYS = ("fl_x", "fl_y", "cx", "cy")


def _intrinsics(ds: Dataset, i: int) -> dict[str, float]:
    """fl_x, fl_y, cx, cy of view i; a round-off skew is taken as zero (data/cameras.py)."""
    params = pinhole_params(ds.K[i], ds.hw[0], i, "NeRF's transforms.json")
    return dict(zip(INTRINSIC_KEYS, params))


def _frame(ds: Dataset, i: int, common: dict[str, float]) -> dict[str, Any]:
    frame: dict[str, Any] = {
        "file_path": f"images/{i:06d}.png",
        "transform_matrix": (ds.c2w[i] @ CV_TO_GL).tolist(),
    }
    if ds.masks is not None:
        frame["mask_path"] = f"masks/{i:06d}.png"
    # nerfstudio reads per-frame intrinsics that override the shared ones
    own = _intrinsics(ds, i)
    frame.update({k: v for k, v in own.items() if v != common[k]})
    return frame


def write_nerf(ds: Dataset, out: Path) -> None:
    """Write images/, masks/ (when ds has masks) and one transforms.json with every view.

    The split is stored as nerfstudio's `train_filenames` / `test_filenames`, the bbox as `aabb`.
    """
    (out / "images").mkdir()
    if ds.masks is not None:
        (out / "masks").mkdir()
    h, w = ds.hw
    common = _intrinsics(ds, 0)
    frames = []
    for i in range(ds.num_views):
        write_rgb(out / "images" / f"{i:06d}.png", ds.images[i])
        if ds.masks is not None:
            write_mask(out / "masks" / f"{i:06d}.png", ds.masks[i])
        frames.append(_frame(ds, i, common))
    doc = {
        "camera_model": "OPENCV",
        **common,
        "w": w,
        "h": h,
        "camera_angle_x": 2.0 * math.atan(0.5 * w / common["fl_x"]),
        "camera_angle_y": 2.0 * math.atan(0.5 * h / common["fl_y"]),
        "aabb": np.asarray(ds.bbox, dtype=np.float64).tolist(),
        "train_filenames": [frames[i]["file_path"] for i in ds.train_ids],
        "test_filenames": [frames[i]["file_path"] for i in ds.test_ids],
        "frames": frames,
    }
    (out / TRANSFORMS).write_text(json.dumps(doc, indent=1))


def _load_json(path: Path) -> dict[str, Any]:
    try:
        doc = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise FormatError(f"{path}: not valid JSON ({e})") from e
    if not isinstance(doc, dict):
        raise FormatError(f"{path}: expected a JSON object with a 'frames' list")
    frames = doc.get("frames")
    if not isinstance(frames, list) or not frames:
        raise FormatError(f"{path}: no 'frames' (need a non-empty list of camera frames)")
    return doc


def _resolve(root: Path, rel: str, path: Path) -> Path:
    p = root / rel
    if p.is_file():
        return p
    if (root / f"{rel}.png").is_file():  # Blender's file_path has no extension
        return root / f"{rel}.png"
    raise FormatError(f"{path}: frame file {rel!r} not found under {root}")


def _focal(doc: dict, frame: dict, axis: str, size: int, path: Path) -> float:
    key, angle = f"fl_{axis}", f"camera_angle_{axis}"
    for src in (frame, doc):
        if key in src:
            return float(src[key])
    for src in (frame, doc):
        if angle in src:
            return 0.5 * size / math.tan(0.5 * float(src[angle]))
    if axis == "y":
        return _focal(doc, frame, "x", size, path)
    raise FormatError(f"{path}: no 'fl_x' nor 'camera_angle_x' (the focal length is required)")


def _camera(doc: dict, frame: dict, h: int, w: int, path: Path) -> tuple[np.ndarray, np.ndarray]:
    """(K [3, 3], OpenCV c2w [4, 4]) of one frame; frame keys override the file's."""
    m = np.asarray(frame.get("transform_matrix"), dtype=np.float64)
    if m.shape != (4, 4) or not np.all(np.isfinite(m)):
        raise FormatError(f"{path}: frame {frame.get('file_path')!r}: transform_matrix is not 4x4")
    for key, size in (("w", w), ("h", h)):
        if int(frame.get(key, doc.get(key, size))) != size:
            raise FormatError(
                f"{path}: frame {frame.get('file_path')!r}: {key} = {frame.get(key, doc.get(key))}"
                f" but the image is {w}x{h}; point file_path at the images the file describes"
            )
    K = np.eye(3)
    K[0, 0], K[1, 1] = _focal(doc, frame, "x", w, path), _focal(doc, frame, "y", h, path)
    K[0, 2] = float(frame.get("cx", doc.get("cx", 0.5 * w)))
    K[1, 2] = float(frame.get("cy", doc.get("cy", 0.5 * h)))
    return K, m @ CV_TO_GL


def _split_ids(doc: dict, key: str, path: Path) -> list[int] | None:
    """Frame indices named by nerfstudio's `train_filenames` / `test_filenames`, else None."""
    if key not in doc:
        return None
    names = [os.path.normpath(str(f.get("file_path"))) for f in doc["frames"]]
    wanted = [os.path.normpath(str(n)) for n in doc[key]]
    missing = [n for n in wanted if n not in names]
    if missing:
        raise FormatError(f"{path}: {key} {missing[:3]} are not file_paths of its frames")
    return [names.index(n) for n in wanted]


def _collect(
    root: Path,
) -> tuple[list[tuple[Path, dict, dict]], list[int] | None, list[int] | None]:
    """([(file, doc, frame)], train ids or None, test ids or None) over transforms*.json."""
    if (root / TRANSFORMS).is_file():
        path = root / TRANSFORMS
        doc = _load_json(path)
        items = [(path, doc, f) for f in doc["frames"]]
        return (
            items,
            _split_ids(doc, "train_filenames", path),
            _split_ids(doc, "test_filenames", path),
        )
    items, ids = [], []
    for name in BLENDER_SPLITS:
        path = root / name
        if not path.is_file():
            raise FormatError(f"{path}: file not found (a Blender layout needs both splits)")
        doc = _load_json(path)
        ids.append(list(range(len(items), len(items) + len(doc["frames"]))))
        items += [(path, doc, f) for f in doc["frames"]]
    return items, ids[0], ids[1]


def read_nerf(root: Path, progress: bool = False) -> Dataset:
    """Read a NeRF folder; RGBA images are composited on white (Blender's convention)."""
    items, train, test = _collect(root)
    main = items[0][1]
    files = [_resolve(root, str(f.get("file_path", "")), p) for p, _, f in items]
    images, alpha = read_images(files, white_background=True, progress=progress)
    n, h, w = images.shape[:3]
    cams = [_camera(doc, f, h, w, p) for p, doc, f in items]
    masks = alpha
    if all("mask_path" in f for _, _, f in items):
        mask_files = [_resolve(root, str(f["mask_path"]), p) for p, _, f in items]
        masks = read_masks(mask_files, progress=progress)
    if train is None and test is None:
        train, test = every_nth_split(n)
    elif test is None:
        test = [i for i in range(n) if i not in set(train)]
    elif train is None:
        train = [i for i in range(n) if i not in set(test)]
    c2w = np.stack([c for _, c in cams])
    bbox = np.asarray(main["aabb"], dtype=np.float64) if "aabb" in main else bbox_from_cameras(c2w)
    if bbox.shape != (2, 3):
        raise FormatError(f"{items[0][0]}: 'aabb' must be [[xmin, ymin, zmin], [xmax, ymax, zmax]]")
    return Dataset(
        name=root.resolve().name,
        images=images,
        K=np.stack([k for k, _ in cams]),
        c2w=c2w,
        train_ids=train,
        test_ids=test,
        bbox=bbox,
        masks=masks,
        meta={"source_format": "nerf", "source_path": str(root)},
    )
