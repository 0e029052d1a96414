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
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch
import yaml

from synthetic import meshsdf  # noqa: F401 - registers the `mesh` shape type
from synthetic.cameras import RIGS, Rig
from synthetic.materials import BACKGROUNDS, MATERIALS, Lights
from synthetic.schema import SceneError, at_least, build, build_tagged, did_you_mean, param
from synthetic.shapes import SHAPES, Shape

__all__ = ["Scene", "SceneObject", "ImageSpec", "GtSpec", "RenderSpec", "parse_scene"]
__all__ += ["load_scene_file", "apply_yaml_overrides", "TOP_KEYS"]

TOP_KEYS = ("name", "description", "seed", "image", "cameras", "lights", "background")
TOP_KEYS += ("materials", "objects", "bbox", "gt", "render")


@dataclass(frozen=True)
class ImageSpec:
    width: int = param("image width in pixels", 128, at_least(1))
    height: int = param("image height in pixels", 128, at_least(1))


@dataclass(frozen=True)
class GtSpec:
    mesh_resolution: int = param(
        "marching-cubes grid of the GT mesh (cells per axis)", 512, at_least(8)
    )
    points: int = param("number of GT surface points", 100_000, at_least(0))
    newton_steps: int = param("Newton steps projecting GT points onto f = 0", 10, at_least(1))


@dataclass(frozen=True)
class RenderSpec:
    max_steps: int = param("sphere-tracing step limit per ray", 256, at_least(1))
    step_scale: float = param("safety factor on each step (CSG gives bounds)", 0.95)
    hit_eps: float = param("hit when f < hit_eps × bbox half-diagonal", 1e-5)
    refine_steps: int = param("Newton steps along the ray after a hit", 1, at_least(0))
    shadow_bias: float = param("shadow-ray start offset × bbox half-diagonal", 2e-3)

    def __post_init__(self) -> None:
        if not 0 < self.step_scale <= 1:
            raise ValueError(f"render.step_scale {self.step_scale} must be in (0, 1]")
        if not 0 < self.hit_eps < 0.1 or not 0 < self.shadow_bias < 0.1:
            raise ValueError("render.hit_eps and render.shadow_bias must be in (0, 0.1)")


@dataclass(frozen=True)
class SceneObject:
    shape: Shape
    material: str


@dataclass(frozen=True)
class Scene:
    """A parsed scene. `sdf` is the exact signed distance of the union of its objects."""

    name: str
    description: str
    seed: int
    image: ImageSpec
    cameras: Rig
    lights: Lights
    background: Any
    materials: dict[str, Any]
    objects: tuple[SceneObject, ...]
    bbox: tuple[tuple[float, float, float], tuple[float, float, float]]
    gt: GtSpec
    render: RenderSpec
    source: str = ""
    file_hash: str = ""
    data: dict[str, Any] = field(default_factory=dict, repr=False, compare=False)

    def sdf(self, points: torch.Tensor) -> torch.Tensor:
        """f(p) = min_i f_i(p) over the objects.  points: [P, 3] -> [P]; negative inside."""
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
        """Hash of the geometry (shapes, bbox, GT settings, mesh file digests): the GT cache key."""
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


def _parse_objects(data: Any, materials: Mapping[str, Any], where: str) -> tuple[SceneObject, ...]:
    if not isinstance(data, list) or not data:
        raise SceneError(f"{where}: objects: expected a non-empty list of shapes")
    out = []
    for i, item in enumerate(data):
        path = f"objects[{i}]"
        if not isinstance(item, Mapping):
            raise SceneError(f"{where}: {path}: expected a mapping with a 'type' key")
        mat = item.get("material")
        if mat is None:
            raise SceneError(
                f"{where}: {path}.material: missing required key; one of {list(materials)}"
            )
        if mat not in materials:
            hint = did_you_mean(str(mat), list(materials))
            raise SceneError(
                f"{where}: {path}.material: {mat!r} is not a material of this scene "
                f"({list(materials)}).{hint}"
            )
        body = {k: v for k, v in item.items() if k != "material"}
        out.append(SceneObject(build_tagged(SHAPES, body, path, where), mat))
    return tuple(out)


def _parse_bbox(data: Any, where: str) -> tuple:
    ok = isinstance(data, list) and len(data) == 2
    ok = ok and all(isinstance(c, list) and len(c) == 3 for c in data)
    if not ok or not all(isinstance(x, (int, float)) for c in data for x in c):
        raise SceneError(f"{where}: bbox: expected [[xmin, ymin, zmin], [xmax, ymax, zmax]]")
    lo, hi = (tuple(float(x) for x in c) for c in data)
    if not all(a < b for a, b in zip(lo, hi)):
        raise SceneError(f"{where}: bbox: min corner {lo} must be below max corner {hi}")
    return lo, hi


def _parse_materials(data: Any, where: str) -> dict[str, Any]:
    if not isinstance(data, Mapping) or not data:
        raise SceneError(f"{where}: materials: expected a mapping name -> {{type: ..., ...}}")
    return {str(k): build_tagged(MATERIALS, v, f"materials.{k}", where) for k, v in data.items()}


def parse_scene(data: Any, where: str, file_hash: str = "", source: str = "") -> Scene:
    """Validate a scene mapping (the YAML document) and build the Scene."""
    if not isinstance(data, Mapping):
        raise SceneError(f"{where}: expected a mapping at the top level, got {type(data).__name__}")
    for key in data:
        if key not in TOP_KEYS:
            hint = did_you_mean(str(key), list(TOP_KEYS))
            raise SceneError(f"{where}: {key}: unknown key.{hint} Allowed: {', '.join(TOP_KEYS)}.")
    for key in ("name", "description", "cameras", "materials", "objects"):
        if key not in data:
            raise SceneError(f"{where}: {key}: missing required key (see docs/scenes.md)")
    for key in ("name", "description"):
        if not isinstance(data[key], str) or not data[key].strip():
            raise SceneError(f"{where}: {key}: expected a non-empty string")
    seed = data.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int):
        raise SceneError(f"{where}: seed: expected an integer, got {seed!r}")
    materials = _parse_materials(data["materials"], where)
    return Scene(
        name=data["name"],
        description=" ".join(data["description"].split()),
        seed=seed,
        image=build(ImageSpec, data.get("image", {}), "image", where),
        cameras=build_tagged(RIGS, data["cameras"], "cameras", where, tag="rig"),
        lights=build(Lights, data.get("lights", {}), "lights", where),
        background=build_tagged(
            BACKGROUNDS, data.get("background", {"type": "sky"}), "background", where
        ),
        materials=materials,
        objects=_parse_objects(data["objects"], materials, where),
        bbox=_parse_bbox(data.get("bbox", [[-1, -1, -1], [1, 1, 1]]), where),
        gt=build(GtSpec, data.get("gt", {}), "gt", where),
        render=build(RenderSpec, data.get("render", {}), "render", where),
        source=source,
        file_hash=file_hash,
        data=copy.deepcopy(dict(data)),
    )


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


def _parse_value(value: Any) -> Any:
    if not isinstance(value, str):
        return value
    try:
        return yaml.safe_load(value)
    except yaml.YAMLError:
        return value


def apply_yaml_overrides(data: dict, overrides: Mapping[str, Any] | list[str] | None) -> dict:
    """Set dotted keys in a copy of the YAML document; the result is validated like a file."""
    if not overrides:
        return data
    if not isinstance(overrides, Mapping):
        pairs = {}
        for item in overrides:
            if "=" not in str(item):
                raise SceneError(f"override {item!r} needs the form key=value, e.g. image.width=64")
            k, v = str(item).split("=", 1)
            pairs[k.strip()] = v.strip()
        overrides = pairs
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
        node[last] = _parse_value(value)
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
