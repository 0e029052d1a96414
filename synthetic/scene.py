"""A scene is data: a YAML file of shapes (a CSG tree), materials, lights, cameras and image size.

`load_scene(name_or_path, overrides)` parses and validates the file strictly (unknown keys,
types, enums, ranges) and returns a `Scene`; every error is a `SceneError` naming the file, the
YAML path of the key (e.g. `objects[2].radius`) and the fix. The schema is in docs/scenes.md.
"""

from __future__ import annotations

import copy
import hashlib
import json
import re
from collections.abc import Mapping
from functools import cached_property
from pathlib import Path
from typing import Annotated, Any

import torch
import yaml
from pydantic import AfterValidator, Field, PrivateAttr, field_validator, model_validator

from schema import (
    AS_TUPLE,
    Count,
    Inline,
    NonNegativeInt,
    Positive,
    StrictModel,
    did_you_mean,
    located,
    parse_override_args,
    parse_value,
)
from synthetic import csg_program
from synthetic.cameras import AnyRig
from synthetic.materials import AnyBackground, AnyMaterial, Lights, SkyBackground
from synthetic.schema import SceneError, validate
from synthetic.shapes import AnyShape
from synthetic.stress import Stress

__all__ = ["Scene", "SceneObject", "ImageSpec", "GtSpec", "RenderSpec", "parse_scene"]
__all__ += ["load_scene_file", "apply_yaml_overrides", "TOP_KEYS"]

Vec3 = Annotated[tuple[float, float, float], AS_TUPLE]


def _non_empty(text: str) -> str:
    if not text.strip():
        raise ValueError("expected a non-empty string")
    return text


NonEmptyStr = Annotated[str, AfterValidator(_non_empty)]


class ImageSpec(StrictModel):
    """The size of every rendered image."""

    width: Count = Field(128, description="image width in pixels")
    height: Count = Field(128, description="image height in pixels")


class GtSpec(StrictModel):
    """The ground truth: the GT mesh and the GT surface points."""

    mesh_resolution: Annotated[int, Field(ge=8)] = Field(
        512, description="marching-cubes grid of the GT mesh (cells per axis)"
    )
    points: NonNegativeInt = Field(100_000, description="number of GT surface points")
    newton_steps: Count = Field(10, description="Newton steps projecting GT points onto f = 0")
    # repr=False: the GT cache key hashes this spec's repr, and τ scores the GT, it is not in it
    tau: Positive | None = Field(
        None,
        repr=False,
        description="the F-score's primary threshold τ in scene units, scored with τ/2 and 2τ "
        "beside it (null: the protocol's 0.01); a large scene sets a fixed fraction of its "
        'extent (docs/metrics.md, "Scene-scaled τ")',
    )

    def taus(self) -> tuple[float, ...] | None:
        """(τ, τ/2, 2τ), or None for the protocol's defaults."""
        return None if self.tau is None else (self.tau, self.tau / 2, 2 * self.tau)


class RenderSpec(StrictModel):
    """Sphere tracing."""

    max_steps: Count = Field(256, description="sphere-tracing step limit per ray")
    step_scale: Annotated[float, Field(gt=0, le=1)] = Field(
        0.95, description="safety factor on each step (CSG gives bounds)"
    )
    hit_eps: Annotated[float, Field(gt=0, lt=0.1)] = Field(
        1e-5, description="hit when f < hit_eps × bbox half-diagonal"
    )
    refine_steps: NonNegativeInt = Field(1, description="Newton steps along the ray after a hit")
    shadow_bias: Annotated[float, Field(gt=0, lt=0.1)] = Field(
        2e-3, description="shadow-ray start offset × bbox half-diagonal"
    )


class SceneObject(StrictModel):
    """A top-level object: the keys of one shape (by `type`) and its `material`."""

    shape: Annotated[AnyShape, Inline()] = Field(description="the shape type")
    material: str = Field(description="the name of one of the scene's `materials`")


class Scene(StrictModel):
    """A scene file (synthetic/scenes/*.yaml, or a user's): shapes, materials, lights, cameras,
    image size and GT settings. `sdf` is the exact signed distance of the union of its objects."""

    name: NonEmptyStr = Field(description="the scene's name (a bundled scene: its file name)")
    description: NonEmptyStr = Field(description="what the scene tests, one line in `synth list`")
    seed: NonNegativeInt = Field(
        0, description="seeds the noise textures and the per-view lighting changes"
    )
    image: ImageSpec = Field(ImageSpec(), description="image size")
    cameras: AnyRig = Field(description="the camera rig (by `rig`)")
    lights: Lights = Field(Lights(), description="ambient light and the sun")
    background: AnyBackground = Field(SkyBackground(), description="what rays that miss see")
    materials: Annotated[dict[str, AnyMaterial], Field(min_length=1)] = Field(
        description="named materials (by `type`) that the objects refer to"
    )
    objects: Annotated[tuple[SceneObject, ...], AS_TUPLE, Field(min_length=1)] = Field(
        description="the shapes; at a surface point the nearest object's material applies"
    )
    bbox: Annotated[tuple[Vec3, Vec3], AS_TUPLE] = Field(
        ((-1.0, -1.0, -1.0), (1.0, 1.0, 1.0)),
        description="the box that holds the surface: [[xmin, ymin, zmin], [xmax, ymax, zmax]]",
    )
    gt: GtSpec = Field(GtSpec(), description="ground-truth settings")
    render: RenderSpec = Field(RenderSpec(), description="sphere-tracing settings")
    stress: Stress = Field(
        Stress(), description="corruptions of the training views (docs/stress.md)"
    )
    _source: str = PrivateAttr("")
    _file_hash: str = PrivateAttr("")
    _data: dict[str, Any] = PrivateAttr(default_factory=dict)

    @field_validator("description")
    @classmethod
    def _one_line(cls, text: str) -> str:
        return " ".join(text.split())

    @field_validator("bbox")
    @classmethod
    def _ordered(cls, bbox: tuple[Vec3, Vec3]) -> tuple[Vec3, Vec3]:
        lo, hi = bbox
        if not all(a < b for a, b in zip(lo, hi)):
            raise ValueError(f"min corner {lo} must be below max corner {hi}")
        return bbox

    @model_validator(mode="after")
    def _known_materials(self) -> Scene:
        for i, obj in enumerate(self.objects):
            if obj.material not in self.materials:
                names = list(self.materials)
                raise located(
                    ("objects", i, "material"),
                    f"{obj.material!r} is not a material of this scene ({names})."
                    f"{did_you_mean(obj.material, names)}",
                )
        return self

    @property
    def source(self) -> str:
        """The scene file it was read from ("" when built in Python)."""
        return self._source

    @property
    def file_hash(self) -> str:
        """16 hex digits of the file's bytes."""
        return self._file_hash

    @property
    def data(self) -> dict[str, Any]:
        """The YAML document (file plus overrides) it was validated from."""
        return self._data

    @cached_property
    def csg_program(self) -> csg_program.Program | None:
        """The objects' trees as a program of the compiled CSG kernel (None: a mesh in one)."""
        return csg_program.program(self)

    def sdf(self, points: torch.Tensor) -> torch.Tensor:
        """f(p) = min_i f_i(p) over the objects.  points: [P, 3] -> [P]; negative inside.

        On the CPU without a gradient to take, the compiled CSG kernel evaluates it (the same
        formulas; synthetic/csg_program.py), else the torch shapes do."""
        fast = csg_program.sdf(self, points)
        if fast is not None:
            return fast
        out = self.objects[0].shape(points)
        for obj in self.objects[1:]:
            out = torch.minimum(out, obj.shape(points))
        return out

    __call__ = sdf

    def object_index(self, points: torch.Tensor) -> torch.Tensor:
        """Index of the nearest object at each point (decides the material).  [P, 3] -> [P]."""
        if len(self.objects) == 1:
            return torch.zeros(points.shape[0], dtype=torch.long, device=points.device)
        d = torch.stack([o.shape(points) for o in self.objects], dim=-1)  # [P, n_obj]
        return d.argmin(dim=-1)

    def bbox_tensor(self, dtype: torch.dtype = torch.float64, device: Any = None) -> torch.Tensor:
        return torch.tensor(self.bbox, dtype=dtype, device=device)  # [2, 3]

    @property
    def scale(self) -> float:
        """Half the bbox diagonal: the unit of the relative tolerances."""
        lo, hi = self.bbox
        return 0.5 * sum((b - a) ** 2 for a, b in zip(lo, hi)) ** 0.5

    def geometry_key(self) -> str:
        """Hash of the geometry (shapes, bbox, GT settings, mesh file digests): the GT cache key
        and the seed of the GT point sampling. It hashes the nodes' repr, so a shape's repr (its
        fields in order, the `type` tag left out) must not change."""
        digests = [
            leaf.file_digest()
            for o in self.objects
            for leaf in o.shape.leaves()
            if hasattr(leaf, "file_digest")
        ]
        payload = repr(([o.shape for o in self.objects], self.bbox, self.gt, digests))
        return hashlib.sha256(payload.encode()).hexdigest()[:20]

    def scene_hash(self) -> str:
        """Hash of the resolved scene data (file plus overrides)."""
        text = json.dumps(self.data, sort_keys=True, default=str)
        return hashlib.sha256(text.encode()).hexdigest()[:16]


TOP_KEYS = tuple(Scene.model_fields)


def parse_scene(data: Any, where: str, file_hash: str = "", source: str = "") -> Scene:
    """Validate a scene mapping (the YAML document) and build the Scene."""
    scene = validate(Scene, data, where)
    scene._source, scene._file_hash = source, file_hash
    scene._data = copy.deepcopy(dict(data))
    return scene


_INDEX = re.compile(r"^(\w[\w-]*)\[(\d+)\]$")


def _split_key(key: str) -> list[str | int]:
    """'objects[2].radius' or 'objects.2.radius' -> ['objects', 2, 'radius']."""
    parts: list[str | int] = []
    for part in key.split("."):
        m = _INDEX.match(part)
        if m:
            parts += [m.group(1), int(m.group(2))]
        elif part.isdigit():
            parts.append(int(part))
        elif part:
            parts.append(part)
        else:
            raise SceneError(f"override {key!r}: empty key part; use dotted keys like image.width")
    return parts


def apply_yaml_overrides(data: dict, overrides: Mapping[str, Any] | list[str] | None) -> dict:
    """Set dotted keys in a copy of the YAML document; the result is validated like a file."""
    if not overrides:
        return data
    if not isinstance(overrides, Mapping):
        overrides = parse_override_args(overrides, SceneError, "image.width=64")
    out = copy.deepcopy(data)
    for key, value in overrides.items():
        parts = _split_key(str(key))
        node: Any = out
        for i, part in enumerate(parts[:-1]):
            where = ".".join(map(str, parts[: i + 1]))
            if isinstance(part, int):
                if not isinstance(node, list) or part >= len(node):
                    raise SceneError(f"override {key!r}: {where} is not an existing list item")
                node = node[part]
            else:
                if not isinstance(node, dict):
                    raise SceneError(f"override {key!r}: {where} is not a section")
                if node.get(part) is None:  # absent or an empty YAML section
                    node[part] = {}
                node = node[part]
        last = parts[-1]
        if isinstance(last, int):
            if not isinstance(node, list) or last >= len(node):
                raise SceneError(f"override {key!r}: no list item {last} to set")
        elif not isinstance(node, dict):
            raise SceneError(f"override {key!r}: its parent is not a section")
        node[last] = parse_value(value) if isinstance(value, str) else value
    return out


def load_scene_file(path: Path, overrides: Mapping[str, Any] | list[str] | None = None) -> Scene:
    """Read, validate and override one scene YAML file."""
    where = f"scene file {str(path)!r}"
    try:
        raw = path.read_bytes()
    except OSError as e:
        raise SceneError(f"{where}: cannot be read ({e.strerror}); check the path") from None
    try:
        data = yaml.safe_load(raw)
    except yaml.YAMLError as e:
        raise SceneError(f"{where}: is not valid YAML ({e}); fix the syntax") from None
    digest = hashlib.sha256(raw).hexdigest()[:16]
    scene = parse_scene(data, where, digest, str(path))
    if overrides:
        text = (
            ", ".join(overrides)
            if not isinstance(overrides, Mapping)
            else ", ".join(f"{k}={v}" for k, v in overrides.items())
        )
        merged = apply_yaml_overrides(data, overrides)
        scene = parse_scene(merged, f"{where} with overrides [{text}]", digest, str(path))
    return scene
