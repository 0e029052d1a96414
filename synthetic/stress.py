"""Stress settings: seeded corruptions of the training views (docs/stress.md).

A scene's `stress` section thins the rig's training views, perturbs the cameras a method is
given, adds noise or JPEG quantisation to the training images, or swaps every material for a
standard texture. Each corruption touches the training views only: the held-out views, their
cameras and the GT are those of the clean scene (texture excepted: it changes the scene itself,
so the held-out views show the same texture, and only the GT geometry stays fixed). Every
random draw comes from `stress.seed`, and the draws are recorded in the dataset's meta.
"""

from __future__ import annotations

import io
import math
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import Field

from schema import NonNegative, NonNegativeInt, StrictModel
from synthetic.materials import CheckerMaterial, ConstantMaterial, NoiseMaterial

__all__ = ["Stress", "TEXTURES", "keep_views", "perturb_poses", "corrupt_images", "retextured"]
__all__ += ["stress_value", "stressed_meta", "apply_to_training"]

# every material of the scene replaced by one of these, in order of vanishing texture
TEXTURES = {
    "checker": CheckerMaterial(color_a=(0.85, 0.75, 0.55), color_b=(0.3, 0.22, 0.18), size=0.15),
    "noise": NoiseMaterial(color=(0.6, 0.5, 0.4), amplitude=0.3, frequency=10.0),
    "faint": NoiseMaterial(color=(0.6, 0.5, 0.4), amplitude=0.05, frequency=10.0),
    "constant": ConstantMaterial(color=(0.6, 0.5, 0.4)),
}


class Stress(StrictModel):
    """Corruptions of the training views, each off by default."""

    seed: NonNegativeInt = Field(0, description="seeds the pose and image noise draws")
    views: Annotated[int, Field(ge=2)] | None = Field(
        None,
        description="training views kept, evenly spaced along the rig's order (null: all of "
        "them); the held-out views stay",
    )
    pose_rot_deg: NonNegative = Field(
        0.0, description="σ (degrees) of each component of a per-view rotation vector"
    )
    pose_trans: NonNegative = Field(
        0.0,
        description="σ of each component of a per-view camera shift, as a fraction of the "
        "camera's distance to the bbox centre",
    )
    image_noise: NonNegative = Field(
        0.0, description="σ of Gaussian noise on 8-bit values (the images are then 8-bit)"
    )
    jpeg_quality: Annotated[int, Field(ge=1, le=100)] | None = Field(
        None, description="JPEG quality of a round trip through the codec (null: none)"
    )
    texture: Literal["scene", "checker", "noise", "faint", "constant"] = Field(
        "scene", description="every material replaced by a standard one (scene: as written)"
    )

    def active(self) -> bool:
        return self != Stress(seed=self.seed)


def keep_views(n_train: int, views: int | None) -> list[int]:
    """Indices of the training views kept: `views` evenly spaced over the rig's order."""
    if views is None or views >= n_train:
        return list(range(n_train))
    picks = np.linspace(0, n_train - 1, views).round().astype(int)
    return sorted(set(picks.tolist()))


def _rotation(rotvec: np.ndarray) -> np.ndarray:
    """Rodrigues: the rotation matrix of a rotation vector (radians)."""
    angle = float(np.linalg.norm(rotvec))
    if angle < 1e-15:
        return np.eye(3)
    k = rotvec / angle
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(angle) * kx + (1 - math.cos(angle)) * (kx @ kx)


def perturb_poses(
    c2w: np.ndarray, centre: np.ndarray, stress: Stress, gen: np.random.Generator
) -> tuple[np.ndarray, list[dict[str, Any]]]:
    """The cameras a method is given: each c2w [N, 4, 4] turned about its own centre by
    exp(ω), ω ~ N(0, σ_rot² I), and shifted by δ ~ N(0, (σ_t d)² I), d the camera's distance
    to `centre`. Returns the perturbed poses and one record per view (ω in degrees, δ)."""
    out = c2w.copy()
    record = []
    for i in range(c2w.shape[0]):
        rotvec = gen.normal(0.0, math.radians(stress.pose_rot_deg), 3)
        dist = float(np.linalg.norm(c2w[i, :3, 3] - centre))
        shift = gen.normal(0.0, stress.pose_trans * dist, 3)
        out[i, :3, :3] = _rotation(rotvec) @ c2w[i, :3, :3]
        out[i, :3, 3] = c2w[i, :3, 3] + shift
        record.append(
            {"rot_deg": np.degrees(rotvec).round(6).tolist(), "shift": shift.round(8).tolist()}
        )
    return out, record


def _jpeg(image: np.ndarray, quality: int) -> np.ndarray:
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(image).save(buf, format="JPEG", quality=quality)
    return np.asarray(Image.open(io.BytesIO(buf.getvalue())).convert("RGB"))


def corrupt_images(images: np.ndarray, stress: Stress, gen: np.random.Generator) -> np.ndarray:
    """Training images [N, H, W, 3] in [0, 1] with 8-bit Gaussian noise (σ in 8-bit units),
    then a JPEG round trip; unchanged when neither is set."""
    if stress.image_noise == 0 and stress.jpeg_quality is None:
        return images
    noisy = images.astype(np.float64) * 255.0
    if stress.image_noise > 0:
        noisy = noisy + gen.normal(0.0, stress.image_noise, images.shape)
    as8 = np.clip(np.round(noisy), 0, 255).astype(np.uint8)
    if stress.jpeg_quality is not None:
        as8 = np.stack([_jpeg(im, stress.jpeg_quality) for im in as8])
    return (as8.astype(np.float32) / 255.0).astype(images.dtype)


def retextured(materials: dict[str, Any], texture: str) -> dict[str, Any]:
    """The scene's materials, each replaced by TEXTURES[texture] (`scene`: unchanged)."""
    if texture == "scene":
        return materials
    return {name: TEXTURES[texture] for name in materials}


def stress_value(scene: Any, key: str) -> Any:
    """The value a scene has at a dotted key (`stress.views`, `lights.variation.exposure_std`),
    defaults included; `stress.views` unset is the rig's training view count."""
    node: Any = scene
    for part in key.split("."):
        if not hasattr(node, part):
            raise KeyError(f"{key!r} is not a key of the scene (no {part!r})")
        node = getattr(node, part)
    if key == "stress.views" and node is None:
        return len(keep_views(scene.cameras.poses()[0].shape[0], None))
    return node


def stressed_meta(stress: Stress, kept: list[int], poses: list[dict[str, Any]]) -> dict[str, Any]:
    """What the dataset's meta records of the stress: the settings and every draw."""
    return {
        **stress.model_dump(),
        "kept_views": kept,
        "pose_noise": poses,
    }


def apply_to_training(
    train_c2w: np.ndarray, train_images: np.ndarray, centre: np.ndarray, stress: Stress
) -> tuple[np.ndarray, np.ndarray, list[dict[str, Any]]]:
    """Perturbed cameras, corrupted images and the pose record of the (kept) training views:
    one generator from `stress.seed`, the poses drawn first."""
    gen = np.random.default_rng(stress.seed)
    poses, record = train_c2w, []
    if stress.pose_rot_deg > 0 or stress.pose_trans > 0:
        poses, record = perturb_poses(train_c2w, centre, stress, gen)
    return poses, corrupt_images(train_images, stress, gen), record
