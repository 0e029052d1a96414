"""Camera rigs: object-centric (Fibonacci sphere / hemisphere, rings) and airborne (drone grid).

Poses are camera-to-world matrices with OpenCV axes (x right, y down, z forward), world z up.
Held-out test views are distinct poses on the same rig: for the Fibonacci rigs the rig holds
views + test_views points and every k-th point (evenly spread over heights) is held out; rings
place test views half-way between training azimuths; the airborne grid interleaves them.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal

import torch
from pydantic import Field

from schema import AS_TUPLE, Count, NonNegativeInt, Positive, StrictModel, tag_field, tagged_union

__all__ = ["look_at", "intrinsics", "fibonacci_sphere", "RIGS", "Rig", "SphereRig"]
__all__ += ["HemisphereRig", "RingsRig", "AirborneRig", "AnyRig", "held_out_indices"]

Vec3 = tuple[float, float, float]
_RIG = "the camera rig"


def look_at(eye: torch.Tensor, target: torch.Tensor, up: Vec3 = (0.0, 0.0, 1.0)) -> torch.Tensor:
    """Camera-to-world [N, 4, 4] (OpenCV axes) for eyes [N, 3] looking at targets [N, 3].

    z = (target - eye)/|·|, x = z × up / |·|, y = z × x. Where z ∥ up (nadir) the up hint is +y.
    """
    fwd = target - eye
    fwd = fwd / fwd.norm(dim=-1, keepdim=True)
    up_t = torch.tensor(up, dtype=eye.dtype).expand_as(fwd)
    right = torch.linalg.cross(fwd, up_t)
    alt = torch.linalg.cross(fwd, torch.tensor([0.0, 1.0, 0.0], dtype=eye.dtype).expand_as(fwd))
    degenerate = right.norm(dim=-1, keepdim=True) < 1e-6
    right = torch.where(degenerate, alt, right)
    right = right / right.norm(dim=-1, keepdim=True)
    down = torch.linalg.cross(fwd, right)
    c2w = torch.eye(4, dtype=eye.dtype).repeat(eye.shape[0], 1, 1)
    c2w[:, :3, 0], c2w[:, :3, 1], c2w[:, :3, 2], c2w[:, :3, 3] = right, down, fwd, eye
    return c2w


def intrinsics(width: int, height: int, fov_deg: float) -> torch.Tensor:
    """Pinhole K [3, 3] from the horizontal fov: f = (W/2) / tan(fov/2), c = (W/2, H/2)."""
    f = 0.5 * width / math.tan(math.radians(fov_deg) / 2)
    return torch.tensor(
        [[f, 0.0, width / 2], [0.0, f, height / 2], [0.0, 0.0, 1.0]], dtype=torch.float64
    )


def fibonacci_sphere(n: int, z_min: float = -1.0) -> torch.Tensor:
    """n unit vectors evenly spread (golden-angle spiral) over the cap z in [z_min, 1], [n, 3].

    z_i = 1 - (1 - z_min)(i + 1/2)/n, φ_i = i · π(3 - √5); equal-area bands in z.
    """
    i = torch.arange(n, dtype=torch.float64)
    z = 1.0 - (1.0 - z_min) * (i + 0.5) / n
    phi = i * math.pi * (3.0 - math.sqrt(5.0))
    r = (1.0 - z * z).clamp(min=0).sqrt()
    return torch.stack([r * torch.cos(phi), r * torch.sin(phi), z], dim=-1)


def held_out_indices(n_total: int, n_test: int) -> list[int]:
    """n_test indices evenly spread over range(n_total): round((k + 1/2) n_total / n_test)."""
    if n_test == 0:
        return []
    return sorted({min(n_total - 1, int((k + 0.5) * n_total / n_test)) for k in range(n_test)})


def _split(poses: torch.Tensor, n_test: int) -> tuple[torch.Tensor, torch.Tensor]:
    test = held_out_indices(poses.shape[0], n_test)
    train = [i for i in range(poses.shape[0]) if i not in set(test)]
    return poses[train], poses[test]


class Rig(StrictModel):
    """Keys shared by every rig."""

    views: Count = Field(48, description="number of training views")
    test_views: NonNegativeInt = Field(
        8, description="number of held-out test views (distinct poses)"
    )
    fov_deg: Annotated[float, Field(ge=1, le=170)] = Field(
        45.0, description="horizontal field of view, degrees"
    )

    def poses(self) -> tuple[torch.Tensor, torch.Tensor]:
        """(train c2w [V, 4, 4], test c2w [T, 4, 4]), float64."""
        raise NotImplementedError


class SphereRig(Rig):
    """Cameras on a Fibonacci spiral over the whole sphere, looking at the target."""

    rig: Literal["sphere"] = tag_field("sphere", _RIG)
    radius: Positive = Field(3.0, description="distance of the cameras from the target")
    target: Annotated[Vec3, AS_TUPLE] = Field(
        (0.0, 0.0, 0.0), description="point every camera looks at"
    )

    def z_min(self) -> float:
        return -1.0

    def poses(self) -> tuple[torch.Tensor, torch.Tensor]:
        target = torch.tensor(self.target, dtype=torch.float64)
        dirs = fibonacci_sphere(self.views + self.test_views, self.z_min())
        eyes = target + self.radius * dirs
        return _split(look_at(eyes, target.expand_as(eyes)), self.test_views)


class HemisphereRig(SphereRig):
    """Fibonacci spiral over the upper cap: elevation from min_elevation_deg up to 90°."""

    rig: Literal["hemisphere"] = tag_field("hemisphere", _RIG)
    min_elevation_deg: Annotated[float, Field(ge=-90, le=89)] = Field(
        0.0, description="lowest camera elevation, degrees"
    )

    def z_min(self) -> float:
        return math.sin(math.radians(self.min_elevation_deg))


class RingsRig(Rig):
    """Rings of cameras at the given elevations; test views half-way between training azimuths."""

    rig: Literal["rings"] = tag_field("rings", _RIG)
    radius: Positive = Field(3.0, description="distance of the cameras from the target")
    target: Annotated[Vec3, AS_TUPLE] = Field(
        (0.0, 0.0, 0.0), description="point every camera looks at"
    )
    elevations_deg: Annotated[
        tuple[Annotated[float, Field(gt=-90, lt=90)], ...], AS_TUPLE, Field(min_length=1)
    ] = Field((15.0, 45.0), description="ring elevations, degrees")

    def _ring(self, counts: list[int], shift: float) -> torch.Tensor:
        eyes = []
        for ring, (el, n) in enumerate(zip(self.elevations_deg, counts)):
            e = math.radians(el)
            for j in range(n):
                az = 2 * math.pi * (j + shift) / max(n, 1) + 0.5 * ring
                eyes.append([math.cos(e) * math.cos(az), math.cos(e) * math.sin(az), math.sin(e)])
        return torch.tensor(eyes, dtype=torch.float64).reshape(-1, 3)

    def poses(self) -> tuple[torch.Tensor, torch.Tensor]:
        target = torch.tensor(self.target, dtype=torch.float64)
        k = len(self.elevations_deg)
        train_counts = [self.views // k + (i < self.views % k) for i in range(k)]
        test_counts = [self.test_views // k + (i < self.test_views % k) for i in range(k)]
        out = []
        for counts, shift in ((train_counts, 0.0), (test_counts, 0.5)):
            eyes = target + self.radius * self._ring(counts, shift)
            out.append(look_at(eyes, target.expand_as(eyes)))
        return out[0], out[1]


class AirborneRig(Rig):
    """A drone grid over the scene: at each grid point one nadir and four oblique views.

    Oblique views tilt by oblique_deg from nadir towards +x, +y, -x, -y (a five-camera oblique rig,
    as in UrbanScene3D captures) and look at the ground plane z = ground_z.
    """

    rig: Literal["airborne"] = tag_field("airborne", _RIG)
    height: Positive = Field(12.0, description="flight height above ground_z")
    center: Annotated[tuple[float, float], AS_TUPLE] = Field(
        (0.0, 0.0), description="centre of the flight grid (x, y)"
    )
    area: Annotated[tuple[Positive, Positive], AS_TUPLE] = Field(
        (6.0, 6.0), description="half extents (x, y) of the flight grid"
    )
    oblique_deg: Annotated[float, Field(ge=0, le=80)] = Field(
        35.0, description="tilt of the oblique views from nadir, degrees"
    )
    ground_z: float = Field(0.0, description="height of the ground the cameras look at")

    def _all_poses(self, n: int) -> torch.Tensor:
        g = max(1, math.ceil(math.sqrt(n / 5)))
        xs = torch.linspace(-1, 1, g, dtype=torch.float64) if g > 1 else torch.zeros(1)
        reach = self.height * math.tan(math.radians(self.oblique_deg))
        headings = [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (-1.0, 0.0), (0.0, -1.0)]
        eyes, targets = [], []
        for iy, y in enumerate(xs.tolist()):
            row = xs.tolist() if iy % 2 == 0 else xs.flip(0).tolist()  # lawnmower order
            for x in row:
                px = self.center[0] + x * self.area[0]
                py = self.center[1] + y * self.area[1]
                for hx, hy in headings:
                    eyes.append([px, py, self.ground_z + self.height])
                    targets.append([px + reach * hx, py + reach * hy, self.ground_z])
        c2w = look_at(torch.tensor(eyes, dtype=torch.float64), torch.tensor(targets))
        pick = torch.linspace(0, c2w.shape[0] - 1, n).round().long()
        return c2w[pick]

    def poses(self) -> tuple[torch.Tensor, torch.Tensor]:
        return _split(self._all_poses(self.views + self.test_views), self.test_views)


RIGS: dict[str, type[Rig]] = {
    "sphere": SphereRig,
    "hemisphere": HemisphereRig,
    "rings": RingsRig,
    "airborne": AirborneRig,
}
AnyRig = tagged_union(tuple(RIGS.values()), "rig")
