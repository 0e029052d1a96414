"""Shape nodes: the scene-file vocabulary of primitives and CSG operations as callables.

Each node is a frozen model parsed from one YAML mapping (`type: sphere`, `radius: 0.5`, ...)
and called as `node(points)  # [P, 3] -> [P]`. Every node may carry a placement
(`translate`, `rotate` as XYZ Euler degrees, uniform `scale`): x_world = s R x_local + t, and the
distance is s · f_local(x_local), which keeps exact distances exact (see synthetic/sdf.py).
`AnyShape` is the tagged union of them all (by `type`); docs/config.md lists every key.
"""

from __future__ import annotations

from functools import cached_property
from pathlib import Path
from typing import Annotated, Any, Literal

import torch
from pydantic import Field, field_validator, model_validator

from schema import AS_TUPLE, Count, NonNegative, Positive, StrictModel, tag_field, tagged_union
from synthetic import sdf
from synthetic.meshsdf import (
    file_digest,
    load_normalised_mesh,
    mesh_distance,
    mesh_engine,
    resolve_data_path,
)

__all__ = ["Shape", "AnyShape", "SHAPES", "Sphere", "Box", "RoundedBox", "Torus", "Capsule"]
__all__ += ["Cylinder", "Cone", "Plane", "MeshShape", "Union", "Intersection", "Subtraction"]
__all__ += ["SmoothUnion"]

Vec3 = Annotated[tuple[float, float, float], AS_TUPLE]
PositiveVec3 = Annotated[tuple[Positive, Positive, Positive], AS_TUPLE]
_TYPE = "the shape type"


class _Derived:
    """What a node computes once from its fields: the rotation, whether it is placed at all, and
    its constants per dtype / device. Any two compare equal, so that a node equals another by
    its fields alone (pydantic compares the instance dicts, where this one is cached)."""

    __slots__ = ("rot", "placed", "consts")

    def __init__(self, node: Shape) -> None:
        self.rot = sdf.rotation_matrix(node.rotate)  # [3, 3] float64
        self.placed = any(node.translate) or any(node.rotate) or node.scale != 1.0
        self.consts: dict[tuple, tuple[torch.Tensor | None, torch.Tensor | None]] = {}

    def __eq__(self, other: object) -> bool:
        return isinstance(other, _Derived)

    __hash__ = None  # never hashed: a node's hash is its fields'


class Shape(StrictModel):
    """Base node: placement fields shared by every shape and operation."""

    translate: Vec3 = Field((0.0, 0.0, 0.0), description="translation t of the shape (world units)")
    rotate: Vec3 = Field(
        (0.0, 0.0, 0.0), description="rotation as XYZ Euler angles in degrees (x first)"
    )
    scale: Positive = Field(1.0, description="uniform scale s > 0 (distances scale by s)")

    @cached_property
    def _derived(self) -> _Derived:
        # a cached property, not a pydantic private attribute: a private attribute is read
        # through pydantic's __getattr__ fallback, tens of times slower than this instance-dict
        # read, and the renderer reads it on every SDF call of every node
        return _Derived(self)

    @property
    def type_name(self) -> str:
        """The `type` of the node in a scene file ('sphere', 'union', ...)."""
        return self.type  # every concrete node has its tag field

    def _placement(self, p: torch.Tensor) -> tuple[torch.Tensor | None, torch.Tensor | None]:
        """Translation [3] and rotation [3, 3] in p's dtype/device (cached; None if identity)."""
        consts, key = self._derived.consts, (p.dtype, p.device)
        if key not in consts:
            t = torch.tensor(self.translate, dtype=p.dtype, device=p.device)
            r = self._derived.rot.to(dtype=p.dtype, device=p.device)
            consts[key] = (t if any(self.translate) else None, r if any(self.rotate) else None)
        return consts[key]

    def __call__(self, p: torch.Tensor) -> torch.Tensor:  # [P, 3] -> [P]
        if not self._derived.placed:
            return self.local(p)
        # x_local = Rᵀ (p - t) / s (sdf.to_local), skipping identity parts; f = s · f_local.
        t, r = self._placement(p)
        q = p - t if t is not None else p
        q = q @ r if r is not None else q  # row vectors: (Rᵀ x)ᵀ = xᵀ R
        if self.scale == 1.0:
            return self.local(q)
        return self.scale * self.local(q / self.scale)

    def local(self, p: torch.Tensor) -> torch.Tensor:
        raise NotImplementedError

    def leaves(self) -> list[Shape]:
        return [self]


class Sphere(Shape):
    type: Literal["sphere"] = tag_field("sphere", _TYPE)
    radius: Positive = Field(description="radius")

    def local(self, p: torch.Tensor) -> torch.Tensor:
        return sdf.sphere(p, self.radius)


class Box(Shape):
    type: Literal["box"] = tag_field("box", _TYPE)
    half_size: PositiveVec3 = Field(description="half extents along x, y, z")

    def local(self, p: torch.Tensor) -> torch.Tensor:
        return sdf.box(p, self.half_size)


class RoundedBox(Shape):
    type: Literal["rounded_box"] = tag_field("rounded_box", _TYPE)
    half_size: PositiveVec3 = Field(description="outer half extents along x, y, z")
    radius: Positive = Field(description="edge rounding radius, <= the smallest half extent")

    @model_validator(mode="after")
    def _radius_fits(self) -> RoundedBox:
        if self.radius > min(self.half_size):
            raise ValueError(
                f"radius {self.radius} exceeds the smallest half_size {min(self.half_size)}; "
                "lower radius or enlarge half_size"
            )
        return self

    def local(self, p: torch.Tensor) -> torch.Tensor:
        return sdf.rounded_box(p, self.half_size, self.radius)


class Torus(Shape):
    type: Literal["torus"] = tag_field("torus", _TYPE)
    major_radius: Positive = Field(description="radius of the centre circle (in the xy plane)")
    minor_radius: Positive = Field(description="radius of the tube")

    def local(self, p: torch.Tensor) -> torch.Tensor:
        return sdf.torus(p, self.major_radius, self.minor_radius)


class Capsule(Shape):
    type: Literal["capsule"] = tag_field("capsule", _TYPE)
    a: Vec3 = Field(description="first end point of the axis segment")
    b: Vec3 = Field(description="second end point of the axis segment")
    radius: Positive = Field(description="radius")

    @model_validator(mode="after")
    def _two_ends(self) -> Capsule:
        if tuple(self.a) == tuple(self.b):
            raise ValueError("a and b are the same point; use a sphere or move b")
        return self

    def local(self, p: torch.Tensor) -> torch.Tensor:
        return sdf.capsule(p, self.a, self.b, self.radius)


class Cylinder(Shape):
    type: Literal["cylinder"] = tag_field("cylinder", _TYPE)
    radius: Positive = Field(description="radius")
    height: Positive = Field(description="full height along z (centred at 0)")

    def local(self, p: torch.Tensor) -> torch.Tensor:
        return sdf.cylinder(p, self.radius, 0.5 * self.height)


class Cone(Shape):
    type: Literal["cone"] = tag_field("cone", _TYPE)
    radius_bottom: NonNegative = Field(description="radius at z = -height/2 (>= 0)")
    radius_top: NonNegative = Field(description="radius at z = +height/2 (>= 0)")
    height: Positive = Field(description="full height along z (centred at 0)")

    @model_validator(mode="after")
    def _radii_differ(self) -> Cone:
        if self.radius_bottom == self.radius_top:
            raise ValueError(
                "radius_bottom and radius_top must be >= 0 and differ (equal radii: use cylinder)"
            )
        return self

    def local(self, p: torch.Tensor) -> torch.Tensor:
        return sdf.cone(p, self.radius_bottom, self.radius_top, 0.5 * self.height)


class Plane(Shape):
    type: Literal["plane"] = tag_field("plane", _TYPE)
    normal: Vec3 = Field(
        (0.0, 0.0, 1.0), description="outward normal (normalised); solid on the other side"
    )
    offset: float = Field(0.0, description="plane n·x = offset")

    @field_validator("normal")
    @classmethod
    def _not_zero(cls, normal: tuple[float, float, float]) -> tuple[float, float, float]:
        if not any(normal):
            raise ValueError("is the zero vector; give a direction such as [0, 0, 1]")
        return normal

    def local(self, p: torch.Tensor) -> torch.Tensor:
        return sdf.plane(p, self.normal, self.offset)


class MeshShape(Shape):
    """A triangle mesh file (resolved under the data roots), normalised into [-1, 1]^3; its
    signed distance, normalisation and ray casting are in synthetic/meshsdf.py."""

    type: Literal["mesh"] = tag_field("mesh", _TYPE)
    path: str = Field(
        description="mesh file, relative to SURFBENCH_DATA / ../shared/data / shared/data"
    )
    normalize: bool = Field(
        True, description="centre and scale the mesh into [-(1-margin), 1-margin]^3"
    )
    margin: Annotated[float, Field(ge=0, le=0.9)] = Field(
        0.1, description="free margin inside [-1, 1]^3 after normalising"
    )
    sign_rays: Count = Field(7, description="parity rays voted for the inside test (odd)")

    @field_validator("path")
    @classmethod
    def _exists(cls, path: str) -> str:
        resolve_data_path(path)  # a ValueError that names the roots searched
        return path

    @field_validator("sign_rays")
    @classmethod
    def _odd(cls, sign_rays: int) -> int:
        if sign_rays % 2 == 0:
            raise ValueError(f"sign_rays must be odd (a majority vote), got {sign_rays}")
        return sign_rays

    @cached_property
    def resolved(self) -> Path:
        """The mesh file under the first data root that has it."""
        return resolve_data_path(self.path)

    @property
    def mesh(self) -> Any:
        return load_normalised_mesh(str(self.resolved), self.normalize, self.margin)

    @property
    def engine(self) -> Any:
        return mesh_engine(str(self.resolved), self.normalize, self.margin, self.sign_rays)

    def local(self, p: torch.Tensor) -> torch.Tensor:
        if p.shape[0] == 0:
            return p.new_zeros(0)
        return mesh_distance(p, self.engine)

    def world_mesh(self) -> Any:
        """The normalised mesh placed in the world: x = s R x_local + t."""
        import numpy as np
        import trimesh

        rot = self._derived.rot.numpy()
        verts = self.scale * np.asarray(self.mesh.vertices) @ rot.T + np.asarray(self.translate)
        return trimesh.Trimesh(verts, np.asarray(self.mesh.faces), process=False)

    def file_digest(self) -> str:
        return file_digest(str(self.resolved))


class _Op(Shape):
    children: Annotated[tuple[AnyShape, ...], AS_TUPLE, Field(min_length=1)] = Field(
        description="the operand shapes (a list of shape mappings)"
    )

    def leaves(self) -> list[Shape]:
        return [leaf for c in self.children for leaf in c.leaves()]

    def local(self, p: torch.Tensor) -> torch.Tensor:
        out = self.children[0](p)
        for child in self.children[1:]:
            out = self.combine(out, child(p))
        return out

    def combine(self, a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
        raise NotImplementedError


class Union(_Op):
    type: Literal["union"] = tag_field("union", _TYPE)

    def combine(self, a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
        return sdf.union(a, b)


class Intersection(_Op):
    type: Literal["intersection"] = tag_field("intersection", _TYPE)

    def combine(self, a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
        return sdf.intersection(a, b)


class Subtraction(_Op):
    """The first child minus every later child."""

    type: Literal["subtraction"] = tag_field("subtraction", _TYPE)

    def combine(self, a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
        return sdf.subtraction(a, b)


class SmoothUnion(_Op):
    type: Literal["smooth_union"] = tag_field("smooth_union", _TYPE)
    k: Positive = Field(description="blend radius of the polynomial smooth minimum")

    def combine(self, a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
        return sdf.smooth_union(a, b, self.k)


_MEMBERS = (Sphere, Box, RoundedBox, Torus, Capsule, Cylinder, Cone, Plane, MeshShape)
_MEMBERS += (Union, Intersection, Subtraction, SmoothUnion)
AnyShape = tagged_union(_MEMBERS, "type")
SHAPES: dict[str, type[Shape]] = {m.model_fields["type"].default: m for m in _MEMBERS}
for _op in (_Op, Union, Intersection, Subtraction, SmoothUnion):
    _op.model_rebuild()  # `children` refers to AnyShape, defined only now
