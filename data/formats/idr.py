"""IDR / NeuS layout (the NeuS release of DTU): image/, mask/, cameras_sphere.npz.

`world_mat_i` = P_i (4×4: the 3×4 projection K[R|t] of the world→camera transform, padded with
[0, 0, 0, 1]); `scale_mat_i` (4×4) maps the normalised unit sphere to world. NeuS trains in the
normalised frame by decomposing P_i · scale_mat_i; we import into the ORIGINAL world frame by
decomposing P_i itself, which is the same camera with scale_mat applied back (for a similarity
scale_mat S = [[s·Q, c], [0, 1]], K[R|t]·S = s·K[R·Q | (R·c + t)/s], so K is unchanged and the
pose is S ∘ pose_normalised) and avoids one round-off.
"""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np
import scipy.linalg

from data.dataset import Dataset
from data.formats.common import (
    FormatError,
    bbox_from_cameras,
    every_nth_split,
    image_files,
    read_images,
    read_masks,
    write_mask,
    write_rgb,
)

__all__ = [
    "CAMERA_FILES",
    "IMAGE_DIRS",
    "image_folder",
    "load_K_Rt_from_P",
    "projection_matrix",
    "scale_mat_for_bbox",
    "write_idr",
    "read_idr",
]

CAMERA_FILES = ("cameras_sphere.npz", "cameras.npz")  # NeuS name first, IDR's DTU release second
IMAGE_DIRS = ("image", "images")  # the NeuS/IDR releases' name, and many published copies'
MASK_DIRS = ("mask", "masks")


def projection_matrix(K: np.ndarray, c2w: np.ndarray) -> np.ndarray:
    """P = [[K[R|t]], [0, 0, 0, 1]] with [R|t] = (c2w)⁻¹[:3] (world→camera).

    K: [3, 3], c2w: [4, 4] -> P: [4, 4].
    """
    P = np.eye(4)
    P[:3, :4] = K @ np.linalg.inv(c2w)[:3, :4]
    return P


def load_K_Rt_from_P(P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Decompose a projection P = K[R|t] (3×4 or 4×4) into K [3, 3] and c2w [4, 4].

    As NeuS's `load_K_Rt_from_P` (cv2.decomposeProjectionMatrix), with numpy/scipy:
    M = P[:, :3] = K·R by RQ decomposition; D = diag(sign(diag K)) makes diag(K) > 0
    (K ← K·D, R ← D·R, D² = I); P is defined up to scale, so P ← −P when det M < 0 makes
    det R = +1; K ← K / K₂₂; the camera centre is C = −M⁻¹·p₄ and c2w = [[Rᵀ, C], [0, 1]].

    >>> K, c2w = load_K_Rt_from_P(np.hstack([np.diag([2.0, 3.0, 1.0]), np.zeros((3, 1))]))
    >>> K[0, 0], K[1, 1], c2w[2, 3]
    (2.0, 3.0, 0.0)
    """
    P = np.asarray(P, dtype=np.float64)[:3, :4]
    M = P[:, :3]
    if not np.all(np.isfinite(P)) or abs(np.linalg.det(M)) < 1e-300:
        raise FormatError(f"projection matrix is singular or not finite:\n{P}")
    if np.linalg.det(M) < 0:
        P, M = -P, -M
    K, R = scipy.linalg.rq(M)
    D = np.diag(np.sign(np.diag(K)))
    K, R = K @ D, D @ R
    centre = -np.linalg.solve(M, P[:, 3])
    c2w = np.eye(4)
    c2w[:3, :3], c2w[:3, 3] = R.T, centre
    return K / K[2, 2], c2w


def scale_mat_for_bbox(bbox: np.ndarray) -> np.ndarray:
    """S = [[r·I, c], [0, 1]]: c = bbox centre, r = half its diagonal, so the bbox fits the sphere.

    Normalised points x_n map to world x = r·x_n + c; the bbox corners land on the unit sphere.
    """
    bbox = np.asarray(bbox, dtype=np.float64)
    centre, radius = bbox.mean(0), 0.5 * float(np.linalg.norm(bbox[1] - bbox[0]))
    S = np.eye(4)
    S[:3, :3] *= radius if radius > 0 else 1.0
    S[:3, 3] = centre
    return S


def write_idr(ds: Dataset, out: Path) -> None:
    """Write image/NNNNNN.png, mask/NNNNNN.png and cameras_sphere.npz.

    NeuS always reads mask/, so a dataset without masks gets all-255 ones (surfbench.json's
    has_masks = false turns them back into None on import).
    """
    (out / "image").mkdir()
    (out / "mask").mkdir()
    S = scale_mat_for_bbox(ds.bbox)
    cams: dict[str, np.ndarray] = {}
    for i in range(ds.num_views):
        write_rgb(out / "image" / f"{i:06d}.png", ds.images[i])
        mask = ds.masks[i] if ds.masks is not None else np.ones(ds.hw, dtype=bool)
        write_mask(out / "mask" / f"{i:06d}.png", mask)
        P = projection_matrix(ds.K[i], ds.c2w[i])
        cams[f"world_mat_{i}"], cams[f"world_mat_inv_{i}"] = P, np.linalg.inv(P)
        cams[f"scale_mat_{i}"], cams[f"scale_mat_inv_{i}"] = S, np.linalg.inv(S)
    np.savez(out / "cameras_sphere.npz", **cams)


def _camera_file(root: Path) -> Path:
    for name in CAMERA_FILES:
        if (root / name).is_file():
            return root / name
    raise FormatError(f"{root / CAMERA_FILES[0]}: file not found (IDR/NeuS camera file)")


def _read_cameras(path: Path, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(K [n, 3, 3], c2w [n, 4, 4], scale_mat_0 [4, 4]) from an IDR camera file."""
    try:
        with np.load(path, allow_pickle=False) as npz:
            cams = {k: np.asarray(npz[k], dtype=np.float64) for k in npz.files}
    except (OSError, ValueError, zipfile.BadZipFile) as e:
        raise FormatError(f"{path}: not a readable .npz file ({e})") from e
    Ks, c2ws = np.zeros((n, 3, 3)), np.zeros((n, 4, 4))
    for i in range(n):
        for key in (f"world_mat_{i}", f"scale_mat_{i}"):
            if key not in cams:
                raise FormatError(
                    f"{path}: missing key {key!r} ({n} images in image/ need world_mat_0.."
                    f"{n - 1} and scale_mat_0..{n - 1})"
                )
            if cams[key].shape not in ((4, 4), (3, 4)):
                raise FormatError(f"{path}: {key!r} has shape {cams[key].shape}, expected 4x4")
        try:
            Ks[i], c2ws[i] = load_K_Rt_from_P(cams[f"world_mat_{i}"])
        except FormatError as e:
            raise FormatError(f"{path}: 'world_mat_{i}': {e}") from e
    S = np.eye(4)
    S[: cams["scale_mat_0"].shape[0]] = cams["scale_mat_0"]
    return Ks, c2ws, S


def _sphere_bbox(S: np.ndarray, c2w: np.ndarray) -> np.ndarray:
    """Box of S·[−1, 1]³ (the normalised unit sphere's bounding cube, mapped to world)."""
    corners = np.array(np.meshgrid([-1.0, 1.0], [-1.0, 1.0], [-1.0, 1.0])).reshape(3, -1).T
    world = corners @ S[:3, :3].T + S[:3, 3]  # [8, 3]
    box = np.stack([world.min(0), world.max(0)])
    return box if np.all(box[1] > box[0]) else bbox_from_cameras(c2w)


def image_folder(root: Path) -> Path | None:
    """The image folder of an IDR/NeuS dataset: image/ (the NeuS and IDR releases) or images/
    (many published copies); None when there is neither. Both at once is an error."""
    found = [root / name for name in IMAGE_DIRS if (root / name).is_dir()]
    if len(found) > 1:
        raise FormatError(
            f"{root}: both image/ and images/ exist; an IDR/NeuS dataset has one image folder "
            "(remove or rename the other)"
        )
    return found[0] if found else None


def _mask_folder(root: Path) -> Path | None:
    found = [root / name for name in MASK_DIRS if (root / name).is_dir()]
    if len(found) > 1:
        raise FormatError(f"{root}: both mask/ and masks/ exist; keep one of them")
    return found[0] if found else None


def _roi_sphere(S: np.ndarray) -> np.ndarray:
    """[x, y, z, r] of S·(unit ball): centre S[:3, 3]; radius the largest singular value of
    S[:3, :3] (its scale for a similarity S = [[s·Q, c], [0, 1]]; the ball around the ellipsoid
    otherwise)."""
    radius = float(np.linalg.svd(S[:3, :3], compute_uv=False).max())
    return np.array([*S[:3, 3], radius], dtype=np.float64)


def read_idr(root: Path, progress: bool = False) -> Dataset:
    """Read an IDR/NeuS folder: every 8th view held out, bbox = box of scale_mat_0·[−1, 1]³,
    sphere = scale_mat_0·(unit ball), the region NeuS reconstructs."""
    cam_path = _camera_file(root)
    folder = image_folder(root)
    if folder is None:
        raise FormatError(f"{root}: no image/ (or images/) folder beside {cam_path.name}")
    files = image_files(folder)
    images, alpha = read_images(files, progress=progress)
    Ks, c2ws, S = _read_cameras(cam_path, len(files))
    masks = alpha
    mask_dir = _mask_folder(root)
    if mask_dir is not None:
        mask_files = image_files(mask_dir)
        if len(mask_files) != len(files):
            raise FormatError(
                f"{mask_dir}: {len(mask_files)} masks for {len(files)} images in {folder.name}/"
            )
        # paired by sorted order: DTU names masks 000.png, images 000000.png
        masks = read_masks(mask_files, progress=progress)
        if masks.shape != images.shape[:3]:
            raise FormatError(
                f"{mask_dir}: masks are {masks.shape[2]}x{masks.shape[1]}, images "
                f"{images.shape[2]}x{images.shape[1]}; they must have one size"
            )
    train, test = every_nth_split(len(files))
    return Dataset(
        name=root.resolve().name,
        images=images,
        K=Ks,
        c2w=c2ws,
        train_ids=train,
        test_ids=test,
        bbox=_sphere_bbox(S, c2ws),
        masks=masks,
        meta={"source_format": "idr", "source_path": str(root), "idr_scale_mat": S.tolist()},
        sphere=_roi_sphere(S) if abs(np.linalg.det(S[:3, :3])) > 0 else None,
    )
