"""Sparse SfM points from posed images: COLMAP (pycolmap 4.x) SIFT, exhaustive matching and
triangulation with the known poses (COLMAP's `point_triangulator`), no pose estimation.

MegaSurf starts its MVS from SfM points. With the cameras known (synthetic scenes, DTU), the
points come from triangulating verified SIFT matches, as COLMAP does for a posed model.
The bundled scenes are small (128 px), so the images are upsampled before SIFT
(`upsample`, default 2): at 128 px SIFT finds about 120 features a view, and the ratio test
rejects almost every match on a checker texture.
"""

from __future__ import annotations

import logging
import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pycolmap
import torch
import torch.nn.functional as F
from tqdm import tqdm

from data.cameras import pinhole_params
from data.dataset import Dataset
from data.formats.common import write_rgb

__all__ = ["COLMAP_LOG_ENV", "SparsePoints", "triangulate"]

# set (to anything) to let COLMAP's own log (glog, INFO lines by the hundred) through to stderr
COLMAP_LOG_ENV = "SURFBENCH_COLMAP_LOG"

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class SparsePoints:
    """Triangulated points in world units, with their track length (views) and mean
    reprojection error (pixels of the input images, not the upsampled ones)."""

    xyz: np.ndarray  # [P, 3] float64
    track_length: np.ndarray  # [P] int
    error_px: np.ndarray  # [P] float

    def __len__(self) -> int:
        return int(self.xyz.shape[0])

    def filtered(self, min_track: int = 3, max_error_px: float = 1.0) -> SparsePoints:
        """The points seen in at least `min_track` views with a small reprojection error."""
        keep = (self.track_length >= min_track) & (self.error_px <= max_error_px)
        return SparsePoints(self.xyz[keep], self.track_length[keep], self.error_px[keep])


def _write_images(ds: Dataset, views: list[int], folder: Path, upsample: int) -> list[str]:
    names = []
    for i in views:
        img = torch.from_numpy(ds.image(i)).permute(2, 0, 1)[None]
        if upsample > 1:
            img = F.interpolate(img, scale_factor=upsample, mode="bicubic").clamp(0.0, 1.0)
        name = f"{i:06d}.png"
        write_rgb(folder / name, img[0].permute(1, 2, 0).numpy())
        names.append(name)
    return names


def _scaled_params(K: np.ndarray, s: int) -> list[float]:
    # Pixel centres at (u + 0.5) * s after an s-fold upsampling: fx, fy, cx, cy all scale by s.
    # (A round-off skew is dropped: triangulate checks that it is one.)
    return [K[0, 0] * s, K[1, 1] * s, K[0, 2] * s, K[1, 2] * s]


@contextmanager
def _colmap_log() -> Iterator[None]:
    """COLMAP's glog quiet but for errors (unless $SURFBENCH_COLMAP_LOG is set), restored after."""
    before = pycolmap.logging.minloglevel
    if not os.environ.get(COLMAP_LOG_ENV):
        pycolmap.logging.minloglevel = 2  # glog: 0 INFO, 1 WARNING, 2 ERROR
    try:
        yield
    finally:
        pycolmap.logging.minloglevel = before


def _posed_model(db_path: Path, ds: Dataset, upsample: int) -> pycolmap.Reconstruction:
    """A reconstruction whose ids match the database's, one PINHOLE camera per image (the
    database's cameras are rewritten with the known intrinsics), the known poses, no points."""
    db = pycolmap.Database.open(db_path)
    try:
        images = db.read_all_images()
        rec = pycolmap.Reconstruction()
        h, w = ds.hw
        for cam in db.read_all_cameras():
            first = next(im for im in images if im.camera_id == cam.camera_id)
            params = _scaled_params(ds.K[int(first.name[:6])], upsample)
            cam.model = pycolmap.CameraModelId.PINHOLE
            cam.width, cam.height, cam.params = w * upsample, h * upsample, params
            db.update_camera(cam)
            rec.add_camera_with_trivial_rig(
                pycolmap.Camera(
                    model="PINHOLE",
                    width=w * upsample,
                    height=h * upsample,
                    params=params,
                    camera_id=cam.camera_id,
                )
            )
        for im in images:
            w2c = np.linalg.inv(ds.c2w[int(im.name[:6])])[:3, :4]
            image = pycolmap.Image(name=im.name, camera_id=im.camera_id, image_id=im.image_id)
            rec.add_image_with_trivial_frame(image, pycolmap.Rigid3d(w2c))
    finally:
        db.close()
    return rec


def triangulate(
    ds: Dataset,
    views: list[int] | None = None,
    upsample: int = 2,
    max_ratio: float = 0.9,
    min_inliers: int = 8,
    seed: int = 0,
    progress: bool = False,
) -> SparsePoints:
    """SIFT on `views` (default: the training views), exhaustive matching with geometric
    verification, triangulation with the known poses. One camera model per image, so views with
    different intrinsics are fine. Runs on the CPU, on one thread with `seed` fixed, so that
    the same views give the same points; about 13 s for 48 views of 128 px. A K whose skew is
    round-off (data/cameras.py) is taken as unskewed; a real skew raises FormatError naming the
    view. COLMAP's log is kept quiet (COLMAP_LOG_ENV); `progress`: a bar over its three steps."""
    views = list(ds.train_ids if views is None else views)
    if len(views) < 2:
        raise ValueError(f"triangulation needs at least two views, got {len(views)}")
    for i in views:
        pinhole_params(ds.K[i], ds.hw[0], i, "MegaSurf's SfM (COLMAP's PINHOLE camera)")
    bar = tqdm(total=3, desc=f"SfM on {len(views)} views", disable=not progress)
    with tempfile.TemporaryDirectory(prefix="surfbench-sfm-") as tmp, _colmap_log(), bar:
        root = Path(tmp)
        (root / "images").mkdir()
        (root / "tri").mkdir()
        names = _write_images(ds, views, root / "images", upsample)
        db_path = root / "database.db"
        # One thread and a fixed seed at every step. With pycolmap's defaults (all cores, seed
        # -1), three builds in one process gave 254, 227 and 235 points: three different priors.
        pycolmap.set_random_seed(seed)
        extraction = pycolmap.FeatureExtractionOptions()
        extraction.sift.peak_threshold = 0.002  # small synthetic images: keep weak corners
        extraction.num_threads = 1
        pycolmap.extract_features(
            db_path,
            root / "images",
            image_names=names,
            camera_mode=pycolmap.CameraMode.PER_IMAGE,
            extraction_options=extraction,
            device=pycolmap.Device.cpu,
        )
        bar.update()
        matching = pycolmap.FeatureMatchingOptions()
        matching.sift.max_ratio = max_ratio
        matching.sift.max_distance = 0.9
        matching.num_threads = 1
        verification = pycolmap.TwoViewGeometryOptions()
        verification.min_num_inliers = min_inliers
        verification.detect_watermark = False  # rendered views share a static background
        verification.ransac.random_seed = seed
        verification.ransac.num_threads = 1
        pycolmap.match_exhaustive(
            db_path,
            matching_options=matching,
            verification_options=verification,
            device=pycolmap.Device.cpu,
        )
        bar.update()
        rec = _posed_model(db_path, ds, upsample)
        tri = pycolmap.IncrementalPipelineOptions()
        tri.random_seed = seed
        tri.num_threads = 1
        rec = pycolmap.triangulate_points(rec, db_path, root / "images", root / "tri", options=tri)
        bar.update()
    pts = list(rec.points3D.values())
    log.info("triangulated %d points from %d views", len(pts), len(views))
    return SparsePoints(
        xyz=np.array([p.xyz for p in pts], dtype=np.float64).reshape(-1, 3),
        track_length=np.array([p.track.length() for p in pts], dtype=np.int64),
        error_px=np.array([p.error for p in pts], dtype=np.float64) / upsample,
    )
