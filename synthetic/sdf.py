"""Analytic signed distance functions: primitives, rigid transforms, scaling and CSG.

Pure, batched torch functions over points `p` of shape [P, 3]; every one returns [P] and works on
any device and float dtype (parameters follow the points' dtype and device). Negative inside.

Exactness: the primitives return the exact Euclidean signed distance, and a rigid transform or a
uniform scale keeps it exact (distance scales by s). `union` of disjoint shapes is exact outside.
`intersection`, `subtraction` and `smooth_union` are only *bounds* of the true distance away from
the surface (|f| <= true distance, f stays 1-Lipschitz), but their zero level set is exactly the
surface. Sphere tracing stays safe on bounds; the ground-truth points are projected onto the zero
level set with Newton steps, which needs only the level set to be exact.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch

__all__ = [
    "sphere",
    "box",
    "rounded_box",
    "torus",
    "capsule",
    "cylinder",
    "cone",
    "plane",
    "rotation_matrix",
    "to_local",
    "union",
    "intersection",
    "subtraction",
    "smooth_union",
]

Vec3 = Sequence[float]


def _vec(v: Vec3 | torch.Tensor, like: torch.Tensor) -> torch.Tensor:
    return torch.as_tensor(v, dtype=like.dtype, device=like.device)


# Norms are taken as sqrt(max(|v|², 1e-24)): the value moves by at most 1e-12 at v = 0, and the
# gradient stays finite there. A plain sqrt has an infinite derivative at 0, which turns into NaN
# normals through the branch a min/max/where did not select (0 · inf = NaN in autograd).
_TINY = 1e-24


def _length2(x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
    return torch.sqrt((x * x + y * y).clamp(min=_TINY))


def _length3(v: torch.Tensor) -> torch.Tensor:  # [P, 3] -> [P]
    x, y, z = v.unbind(dim=-1)
    return torch.sqrt((x * x + y * y + z * z).clamp(min=_TINY))


def _max3(v: torch.Tensor) -> torch.Tensor:  # [P, 3] -> [P]; elementwise (a reduction is slow)
    x, y, z = v.unbind(dim=-1)
    return torch.maximum(torch.maximum(x, y), z)


def sphere(p: torch.Tensor, radius: float) -> torch.Tensor:
    """f(p) = |p| - r.  Example: sphere([[2, 0, 0]], 1) = [1]."""
    return _length3(p) - radius


def box(p: torch.Tensor, half_size: Vec3) -> torch.Tensor:
    """Axis-aligned box with half extents b, centred at the origin.

    q = |p| - b;  f(p) = |max(q, 0)| + min(max(q_x, q_y, q_z), 0).
    Example: box([[2, 0, 0]], (1, 1, 1)) = [1]; box([[2, 2, 0]], (1, 1, 1)) = [sqrt(2)].
    """
    q = p.abs() - _vec(half_size, p)  # [P, 3]
    outside = _length3(q.clamp(min=0.0))
    inside = _max3(q).clamp(max=0.0)
    return outside + inside


def rounded_box(p: torch.Tensor, half_size: Vec3, radius: float) -> torch.Tensor:
    """Box of outer half extents b with edges rounded by r <= min(b): f = box(p, b - r) - r."""
    inner = [float(b) - radius for b in half_size]
    return box(p, inner) - radius


def torus(p: torch.Tensor, major_radius: float, minor_radius: float) -> torch.Tensor:
    """Torus around the z axis: f(p) = |(|p_xy| - R, p_z)| - r."""
    q = _length2(p[:, 0], p[:, 1]) - major_radius
    return _length2(q, p[:, 2]) - minor_radius


def capsule(p: torch.Tensor, a: Vec3, b: Vec3, radius: float) -> torch.Tensor:
    """Segment a-b swept by a ball of radius r.

    h = clamp((p - a)·(b - a) / |b - a|², 0, 1);  f(p) = |p - a - h (b - a)| - r.
    """
    a_t, b_t = _vec(a, p), _vec(b, p)
    pa, ba = p - a_t, b_t - a_t
    h = ((pa @ ba) / (ba @ ba)).clamp(0.0, 1.0)  # [P]
    return _length3(pa - h[:, None] * ba) - radius


def cylinder(p: torch.Tensor, radius: float, half_height: float) -> torch.Tensor:
    """Capped cylinder around the z axis, z in [-h, h].

    d = (|p_xy| - r, |p_z| - h);  f(p) = |max(d, 0)| + min(max(d_0, d_1), 0).
    """
    d0 = _length2(p[:, 0], p[:, 1]) - radius
    d1 = p[:, 2].abs() - half_height
    outside = _length2(d0.clamp(min=0.0), d1.clamp(min=0.0))
    return outside + torch.maximum(d0, d1).clamp(max=0.0)


def cone(
    p: torch.Tensor, radius_bottom: float, radius_top: float, half_height: float
) -> torch.Tensor:
    """Capped cone (frustum) around the z axis: radius r1 at z = -h, r2 at z = +h.

    In the half-plane q = (|p_xy|, p_z): the distance to the caps is |ca| with
    ca = (q_x - min(q_x, r(q_z)), |q_z| - h) where r = r1 below 0 and r2 above; the distance to the
    slanted side is |cb| with cb = q - k1 + k2 clamp((k1 - q)·k2 / |k2|², 0, 1), k1 = (r2, h),
    k2 = (r2 - r1, 2h). f = s · min(|ca|, |cb|), s = -1 when cb_x < 0 and ca_y < 0 (inside).
    """
    qx = _length2(p[:, 0], p[:, 1])
    qy = p[:, 2]
    r_cap = torch.where(qy < 0, torch.full_like(qx, radius_bottom), torch.full_like(qx, radius_top))
    ca_x = qx - torch.minimum(qx, r_cap)
    ca_y = qy.abs() - half_height
    k1x, k1y = radius_top, half_height
    k2x, k2y = radius_top - radius_bottom, 2.0 * half_height
    t = (((k1x - qx) * k2x + (k1y - qy) * k2y) / (k2x * k2x + k2y * k2y)).clamp(0.0, 1.0)
    cb_x = qx - k1x + k2x * t
    cb_y = qy - k1y + k2y * t
    inside = (cb_x < 0) & (ca_y < 0)
    d2 = torch.minimum(ca_x * ca_x + ca_y * ca_y, cb_x * cb_x + cb_y * cb_y)
    dist = torch.sqrt(d2.clamp(min=_TINY))
    return torch.where(inside, -dist, dist)


def plane(p: torch.Tensor, normal: Vec3, offset: float = 0.0) -> torch.Tensor:
    """Half-space below the plane n·p = offset: f(p) = n̂·p - offset (n normalised)."""
    n = _vec(normal, p)
    return p @ (n / n.norm()) - offset


def rotation_matrix(euler_deg: Vec3) -> torch.Tensor:
    """R = Rz(γ) Ry(β) Rx(α) from XYZ Euler angles in degrees (rotate about x first), float64."""
    ax, ay, az = (math.radians(float(a)) for a in euler_deg)
    cx, sx, cy, sy, cz, sz = (
        math.cos(ax),
        math.sin(ax),
        math.cos(ay),
        math.sin(ay),
        math.cos(az),
        math.sin(az),
    )
    rx = torch.tensor([[1, 0, 0], [0, cx, -sx], [0, sx, cx]], dtype=torch.float64)
    ry = torch.tensor([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]], dtype=torch.float64)
    rz = torch.tensor([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]], dtype=torch.float64)
    return rz @ ry @ rx


def to_local(
    p: torch.Tensor, rotation: torch.Tensor, translation: Vec3, scale: float = 1.0
) -> torch.Tensor:
    """World points of a shape placed by x_world = s R x_local + t:  x_local = Rᵀ (p - t) / s.

    The child's distance must then be multiplied by s (uniform scaling keeps distances exact).
    Row vectors: (p - t) Rᵀ-transposed is (p - t) @ R.
    """
    r = rotation.to(dtype=p.dtype, device=p.device)
    return ((p - _vec(translation, p)) @ r) / scale


def union(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """A ∪ B: min(a, b). Exact outside when the shapes are disjoint; a bound inside overlaps."""
    return torch.minimum(a, b)


def intersection(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """A ∩ B: max(a, b). A bound of the distance; the zero level set is exact."""
    return torch.maximum(a, b)


def subtraction(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """A minus B: max(a, -b). A bound of the distance; the zero level set is exact."""
    return torch.maximum(a, -b)


def smooth_union(a: torch.Tensor, b: torch.Tensor, k: float) -> torch.Tensor:
    """Polynomial smooth minimum with blend radius k > 0 (k = 0 is the plain union).

    h = clamp(1/2 + (b - a) / 2k, 0, 1);  f = b (1 - h) + a h - k h (1 - h).
    Equals min(a, b) when |a - b| >= k and min - k/4 where a = b. A bound, exact level set.
    """
    if k <= 0:
        return torch.minimum(a, b)
    h = (0.5 + 0.5 * (b - a) / k).clamp(0.0, 1.0)
    return b * (1.0 - h) + a * h - k * h * (1.0 - h)
