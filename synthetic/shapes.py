"""Shape nodes: the scene-file vocabulary of primitives and CSG operations as callables.

Each node is a frozen dataclass parsed from one YAML mapping (`type: sphere`, `radius: 0.5`, ...)
and called as `node(points)  # [P, 3] -> [P]`. Every node may carry a placement
(`translate`, `rotate` as XYZ Euler degrees, uniform `scale`): x_world = s R x_local + t, and the
distance is s · f_local(x_local), which keeps exact distances exact (see synthetic/sdf.py).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import torch

from synthetic import sdf
from synthetic.schema import param, positive

__all__ = ["Shape", "SHAPES", "Sphere", "Box", "RoundedBox", "Torus", "Capsule", "Cylinder"]
__all__ += ["Cone", "Plane", "Union", "Intersection", "Subtraction", "SmoothUnion", "register"]

Vec3 = tuple[float, float, float]
SHAPES: dict[str, type] = {}


def register(name: str):
    """Class decorator: make a Shape available as `type: name` in scene files."""

    def deco(cls: type) -> type:
        cls.type_name = name
        SHAPES[name] = cls
        return cls

    return deco


@dataclass(frozen=True, kw_only=True)
class Shape:
    """Base node: placement fields shared by every shape and operation."""

    translate: Vec3 = param("translation t of the shape (world units)", (0.0, 0.0, 0.0))
    rotate: Vec3 = param("rotation as XYZ Euler angles in degrees (x first)", (0.0, 0.0, 0.0))
    scale: float = param("uniform scale s > 0 (distances scale by s)", 1.0, positive)
    _rot: torch.Tensor = field(init=False, repr=False, compare=False)
    _placed: bool = field(init=False, repr=False, compare=False)
    _consts: dict = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_rot", sdf.rotation_matrix(self.rotate))
        moved = any(self.translate) or any(self.rotate) or self.scale != 1.0
        object.__setattr__(self, "_placed", moved)
        object.__setattr__(self, "_consts", {})

    def _placement(self, p: torch.Tensor) -> tuple[torch.Tensor | None, torch.Tensor | None]:
        """Translation [3] and rotation [3, 3] in p's dtype/device (cached; None if identity)."""
        key = (p.dtype, p.device)
        if key not in self._consts:
            t = torch.tensor(self.translate, dtype=p.dtype, device=p.device)
            r = self._rot.to(dtype=p.dtype, device=p.device)
            self._consts[key] = (
                t if any(self.translate) else None,
                r if any(self.rotate) else None,
            )
        return self._consts[key]

    def __call__(self, p: torch.Tensor) -> torch.Tensor:  # [P, 3] -> [P]
        if not self._placed:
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


# The polymorphic YAML builder (schema._coerce) builds `Shape` fields through this registry.
Shape._tagged_registry = SHAPES


@register("sphere")
@dataclass(frozen=True, kw_only=True)
class Sphere(Shape):
    radius: float = param("radius", check=positive)

    def local(self, p: torch.Tensor) -> torch.Tensor:
        return sdf.sphere(p, self.radius)


@register("box")
@dataclass(frozen=True, kw_only=True)
class Box(Shape):
    half_size: Vec3 = param("half extents along x, y, z", check=positive)

    def local(self, p: torch.Tensor) -> torch.Tensor:
        return sdf.box(p, self.half_size)


@register("rounded_box")
@dataclass(frozen=True, kw_only=True)
class RoundedBox(Shape):
    half_size: Vec3 = param("outer half extents along x, y, z", check=positive)
    radius: float = param("edge rounding radius, <= the smallest half extent", check=positive)

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.radius > min(self.half_size):
            raise ValueError(
                f"radius {self.radius} exceeds the smallest half_size {min(self.half_size)}; "
                "lower radius or enlarge half_size"
            )

    def local(self, p: torch.Tensor) -> torch.Tensor:
        return sdf.rounded_box(p, self.half_size, self.radius)


@register("torus")
@dataclass(frozen=True, kw_only=True)
class Torus(Shape):
    major_radius: float = param("radius of the centre circle (in the xy plane)", check=positive)
    minor_radius: float = param("radius of the tube", check=positive)

    def local(self, p: torch.Tensor) -> torch.Tensor:
        return sdf.torus(p, self.major_radius, self.minor_radius)


@register("capsule")
@dataclass(frozen=True, kw_only=True)
class Capsule(Shape):
    a: Vec3 = param("first end point of the axis segment")
    b: Vec3 = param("second end point of the axis segment")
    radius: float = param("radius", check=positive)

    def __post_init__(self) -> None:
        super().__post_init__()
        if tuple(self.a) == tuple(self.b):
            raise ValueError("a and b are the same point; use a sphere or move b")

    def local(self, p: torch.Tensor) -> torch.Tensor:
        return sdf.capsule(p, self.a, self.b, self.radius)


@register("cylinder")
@dataclass(frozen=True, kw_only=True)
class Cylinder(Shape):
    radius: float = param("radius", check=positive)
    height: float = param("full height along z (centred at 0)", check=positive)

    def local(self, p: torch.Tensor) -> torch.Tensor:
        return sdf.cylinder(p, self.radius, 0.5 * self.height)


@register("cone")
@dataclass(frozen=True, kw_only=True)
class Cone(Shape):
    radius_bottom: float = param("radius at z = -height/2 (>= 0)")
    radius_top: float = param("radius at z = +height/2 (>= 0)")
    height: float = param("full height along z (centred at 0)", check=positive)

    def __post_init__(self) -> None:
        super().__post_init__()
        if min(self.radius_bottom, self.radius_top) < 0 or self.radius_bottom == self.radius_top:
            raise ValueError(
                "radius_bottom and radius_top must be >= 0 and differ (equal radii: use cylinder)"
            )

    def local(self, p: torch.Tensor) -> torch.Tensor:
        return sdf.cone(p, self.radius_bottom, self.radius_top, 0.5 * self.height)


@register("plane")
@dataclass(frozen=True, kw_only=True)
class Plane(Shape):
    normal: Vec3 = param("outward normal (normalised); solid on the other side", (0.0, 0.0, 1.0))
    offset: float = param("plane n·x = offset", 0.0)

    def __post_init__(self) -> None:
        super().__post_init__()
        if not any(self.normal):
            raise ValueError("normal is the zero vector; give a direction such as [0, 0, 1]")

    def local(self, p: torch.Tensor) -> torch.Tensor:
        return sdf.plane(p, self.normal, self.offset)


@dataclass(frozen=True, kw_only=True)
class _Op(Shape):
    children: tuple[Shape, ...] = param("the operand shapes (a list of shape mappings)")

    def __post_init__(self) -> None:
        super().__post_init__()
        if len(self.children) < 1:
            raise ValueError("children is empty; give at least one shape")

    def leaves(self) -> list[Shape]:
        return [leaf for c in self.children for leaf in c.leaves()]

    def local(self, p: torch.Tensor) -> torch.Tensor:
        out = self.children[0](p)
        for child in self.children[1:]:
            out = self.combine(out, child(p))
        return out

    def combine(self, a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
        raise NotImplementedError


@register("union")
@dataclass(frozen=True, kw_only=True)
class Union(_Op):
    def combine(self, a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
        return sdf.union(a, b)


@register("intersection")
@dataclass(frozen=True, kw_only=True)
class Intersection(_Op):
    def combine(self, a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
        return sdf.intersection(a, b)


@register("subtraction")
@dataclass(frozen=True, kw_only=True)
class Subtraction(_Op):
    """The first child minus every later child."""

    def combine(self, a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
        return sdf.subtraction(a, b)


@register("smooth_union")
@dataclass(frozen=True, kw_only=True)
class SmoothUnion(_Op):
    k: float = param("blend radius of the polynomial smooth minimum", check=positive)

    def combine(self, a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
        return sdf.smooth_union(a, b, self.k)


def shape_fields(cls: type) -> list[dataclasses.Field]:
    """The YAML keys of a shape class (for docs and did-you-mean), placement last."""
    own = [f for f in dataclasses.fields(cls) if f.init and f.name not in Shape.__annotations__]
    base = [f for f in dataclasses.fields(cls) if f.init and f.name in Shape.__annotations__]
    return own + base
