"""COLMAP layout: images/, a model in sparse/0/ (cameras, images, points3D, rigs, frames), masks/.

Written and read with pycolmap 4.x: one PINHOLE camera per distinct intrinsics, each camera with a
trivial rig, each image with a trivial frame that holds its pose `cam_from_world` (world→camera,
OpenCV axes, the same convention as ours, so c2w = cam_from_world⁻¹). Masks follow COLMAP's
`--ImageReader.mask_path` convention: masks/<image name>.png, 0 = not the object.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pycolmap

from data.cameras import pinhole_params
from data.dataset import Dataset
from data.formats.common import (
    FormatError,
    bbox_from_cameras,
    bbox_from_points,
    every_nth_split,
    read_images,
    read_masks,
    write_mask,
    write_rgb,
)

__all__ = ["MIN_POINTS_FOR_BBOX", "find_model", "write_colmap", "read_colmap", "read_points3D"]

MIN_POINTS_FOR_BBOX = 20  # fewer 3D points than this: derive the bbox from the cameras
MODEL_FILES = ("cameras.bin", "cameras.txt")


def _has_model(folder: Path) -> bool:
    return any((folder / f).is_file() for f in MODEL_FILES)


def find_model(root: Path) -> tuple[Path, Path] | None:
    """(model folder, images folder) of a COLMAP dataset at `root`, or None if it is not one.

    The model is root/sparse/0, root/sparse (image_undistorter output) or root itself; images/
    is looked for at root and up to two levels above (so a path to sparse/0 also works).
    """
    root = Path(root)
    model = next((m for m in (root / "sparse" / "0", root / "sparse", root) if _has_model(m)), None)
    if model is None:
        return None
    for base in (root, root.parent, root.parent.parent):
        if (base / "images").is_dir():
            return model, base / "images"
    return None


def _camera_id(cams: dict[tuple, int], rec: pycolmap.Reconstruction, ds: Dataset, i: int) -> int:
    """The id of view i's PINHOLE camera (a new one per distinct intrinsics); a round-off skew
    is taken as zero (data/cameras.py)."""
    hw = ds.hw
    key = tuple(pinhole_params(ds.K[i], hw[0], i, "COLMAP's PINHOLE camera"))
    if key not in cams:
        cams[key] = len(cams) + 1
        cam = pycolmap.Camera(
            model="PINHOLE", width=hw[1], height=hw[0], params=list(key), camera_id=cams[key]
        )
        rec.add_camera_with_trivial_rig(cam)
    return cams[key]


def write_colmap(ds: Dataset, out: Path, points: np.ndarray | None = None) -> None:
    """Write images/, masks/ (when ds has masks) and the binary model sparse/0/.

    `points` [P, 3], when given, become 3D points without tracks (grey). `save_dataset` passes
    none: exact surface points posing as SfM points would leak ground truth into an SfM prior.
    """
    (out / "images").mkdir()
    (out / "sparse" / "0").mkdir(parents=True)
    if ds.masks is not None:
        (out / "masks").mkdir()
    rec, cams = pycolmap.Reconstruction(), {}
    for i in range(ds.num_views):
        name = f"{i:06d}.png"
        write_rgb(out / "images" / name, ds.images[i])
        if ds.masks is not None:
            write_mask(out / "masks" / f"{name}.png", ds.masks[i])
        cam_id = _camera_id(cams, rec, ds, i)
        w2c = np.linalg.inv(ds.c2w[i])[:3, :4]
        image = pycolmap.Image(name=name, camera_id=cam_id, image_id=i + 1)
        rec.add_image_with_trivial_frame(image, pycolmap.Rigid3d(w2c))
    grey = np.full(3, 128, dtype=np.uint8)
    for xyz in np.asarray(points if points is not None else np.zeros((0, 3)), dtype=np.float64):
        rec.add_point3D(xyz, pycolmap.Track(), grey)
    rec.write(out / "sparse" / "0")


def _load_reconstruction(model: Path) -> pycolmap.Reconstruction:
    try:
        return pycolmap.Reconstruction(model)
    except (ValueError, RuntimeError) as e:
        raise FormatError(f"{model}: cannot read the COLMAP model ({e})") from e


def read_points3D(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """The sparse points of a COLMAP dataset or model folder.

    Returns (xyz [P, 3] float64, rgb [P, 3] uint8), ordered by point id.
    """
    found = find_model(Path(path))
    model = found[0] if found else Path(path)
    pts = [p for _, p in sorted(_load_reconstruction(model).points3D.items())]  # by point id
    xyz = np.array([p.xyz for p in pts], dtype=np.float64).reshape(-1, 3)
    rgb = np.array([p.color for p in pts], dtype=np.uint8).reshape(-1, 3)
    return xyz, rgb


def _intrinsics(cam: pycolmap.Camera, model: Path) -> np.ndarray:
    """K [3, 3] of an undistorted camera; distortion is refused rather than silently ignored."""
    params = np.asarray(cam.params, dtype=np.float64)
    extra = params[list(cam.extra_params_idxs())] if len(cam.extra_params_idxs()) else []
    if not cam.is_perspective() or np.any(np.asarray(extra) != 0.0):
        raise FormatError(
            f"{model}: camera {cam.camera_id} is {cam.model_name} with distortion "
            f"{np.asarray(extra).tolist()}; undistort first (colmap image_undistorter) and "
            "load its output folder"
        )
    return np.asarray(cam.calibration_matrix(), dtype=np.float64)


def _mask_files(root: Path, names: list[str]) -> list[Path] | None:
    folder = root / "masks"
    if not folder.is_dir():
        return None
    files = []
    for name in names:
        cands = [folder / f"{name}.png", (folder / name).with_suffix(".png")]
        found = next((c for c in cands if c.is_file()), None)
        if found is None:
            raise FormatError(f"{cands[0]}: mask not found (masks/ must hold one per image)")
        files.append(found)
    return files


def _poses(rec: pycolmap.Reconstruction, model: Path) -> tuple[list, np.ndarray, np.ndarray]:
    """(registered images sorted by name, K [N, 3, 3], c2w [N, 4, 4])."""
    images = sorted((im for im in rec.images.values() if im.has_pose), key=lambda im: im.name)
    if not images:
        raise FormatError(f"{model}: the model has no registered images")
    Ks = np.stack([_intrinsics(rec.cameras[im.camera_id], model) for im in images])
    c2w = np.tile(np.eye(4), (len(images), 1, 1))
    for i, im in enumerate(images):
        w2c = np.eye(4)
        w2c[:3] = im.cam_from_world().matrix()
        c2w[i] = np.linalg.inv(w2c)
    return images, Ks, c2w


def read_colmap(root: Path, progress: bool = False) -> Dataset:
    """Read a COLMAP folder; views sorted by image name, every 8th held out.

    bbox: the 1st–99th percentile box of the 3D points grown by 5 % per side, or from the
    cameras (common.bbox_from_cameras) when the model has fewer than 20 points.
    """
    found = find_model(root)
    if found is None:
        raise FormatError(f"{root}: no COLMAP model (sparse/0/cameras.bin or .txt) with images/")
    model, image_dir = found
    rec = _load_reconstruction(model)
    images, Ks, c2w = _poses(rec, model)
    files = [image_dir / im.name for im in images]
    for f in files:
        if not f.is_file():
            raise FormatError(f"{f}: image of the COLMAP model not found in {image_dir}")
    rgb, alpha = read_images(files, progress=progress)
    for im in images:
        cam = rec.cameras[im.camera_id]
        if (cam.height, cam.width) != rgb.shape[1:3]:
            raise FormatError(
                f"{image_dir / im.name}: image is {rgb.shape[2]}x{rgb.shape[1]} but camera "
                f"{cam.camera_id} is {cam.width}x{cam.height}; use the images the model was "
                "made for"
            )
    mask_files = _mask_files(image_dir.parent, [im.name for im in images])
    xyz = np.array([p.xyz for p in rec.points3D.values()], dtype=np.float64).reshape(-1, 3)
    bbox = bbox_from_points(xyz) if len(xyz) >= MIN_POINTS_FOR_BBOX else bbox_from_cameras(c2w)
    train, test = every_nth_split(len(images))
    return Dataset(
        name=root.resolve().name,
        images=rgb,
        K=Ks,
        c2w=c2w,
        train_ids=train,
        test_ids=test,
        bbox=bbox,
        masks=read_masks(mask_files, progress=progress) if mask_files else alpha,
        meta={"source_format": "colmap", "source_path": str(root), "num_points3D": len(xyz)},
    )
