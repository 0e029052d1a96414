"""A scene's shape tree as a program for the compiled CSG kernel (kernels/csg.cpp).

The kernel evaluates the same formulas as synthetic/sdf.py (its twin) a point at a time, and
sphere-traces a ray at a time, instead of some 120 torch ops over the batch per SDF evaluation
(docs/scenes.md, "The compiled tracer"). `program(scene)` compiles the objects' trees into
postfix pairs (opcode, offset into the constants): a placed node opens a local frame
(q = ((p - t) R) / s) and closes it (f *= s), a leaf pushes its distance, an operation combines
the two values on top of the stack, and the scene's objects are joined by min. A tree with a mesh
in it has no program (None): mesh distances stay on their own engine.

`sdf(scene, points)` and `trace(scene, ...)` return None where the kernel does not run (no
program, no build, SURFBENCH_KERNELS=off, CUDA tensors, points that need a gradient), and the
callers take the torch path.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
import torch
from torch import Tensor

import kernels
from synthetic import shapes as sh

__all__ = ["Program", "program", "sdf", "seen", "trace", "uses_kernel"]

PUSH, POP = 0, 1
LEAF = {
    "sphere": 10, "box": 11, "rounded_box": 12, "torus": 13, "capsule": 14, "cylinder": 15,
    "cone": 16, "plane": 17,
}  # fmt: skip
COMBINE = {"union": 20, "intersection": 21, "subtraction": 22, "smooth_union": 23}


class Program(NamedTuple):
    code: Tensor  # int32 [n, 2]: opcode, offset into consts
    consts: Tensor  # float64 [m]


def _leaf_consts(node: sh.Shape) -> list[float]:
    """The constants of a leaf, as synthetic/shapes.py passes them to synthetic/sdf.py."""
    t = node.type_name
    if t == "sphere":
        return [node.radius]
    if t == "box":
        return list(node.half_size)
    if t == "rounded_box":
        return [float(b) - node.radius for b in node.half_size] + [node.radius]
    if t == "torus":
        return [node.major_radius, node.minor_radius]
    if t == "capsule":
        return [*node.a, *node.b, node.radius]
    if t == "cylinder":
        return [node.radius, 0.5 * node.height]
    if t == "cone":
        r1, r2, h = node.radius_bottom, node.radius_top, 0.5 * node.height
        k2x, k2y = r2 - r1, 2.0 * h  # the twin's Python floats (float64)
        return [r1, r2, h, k2x, k2y, k2x * k2x + k2y * k2y]
    if t == "plane":
        return [*node.normal, node.offset]
    raise ValueError(f"no program for shape type {t!r}")


def _emit(node: sh.Shape, code: list[tuple[int, int]], consts: list[float]) -> None:
    placed = node._derived.placed
    if placed:
        rot = node._derived.rot.flatten().tolist()
        has_t, has_r = float(any(node.translate)), float(any(node.rotate))
        code.append((PUSH, len(consts)))
        consts += [*node.translate, *rot, node.scale, has_t, has_r]
    if isinstance(node, sh._Op):
        _emit(node.children[0], code, consts)
        k = [node.k] if isinstance(node, sh.SmoothUnion) else []
        for child in node.children[1:]:
            _emit(child, code, consts)
            code.append((COMBINE[node.type_name], len(consts)))
            consts += k
    else:
        code.append((LEAF[node.type_name], len(consts)))
        consts += _leaf_consts(node)
    if placed:
        code.append((POP, len(consts)))
        consts.append(node.scale)


def program(scene: Any) -> Program | None:
    """The program of the union of the scene's objects, or None (a mesh in some tree)."""
    if any(isinstance(leaf, sh.MeshShape) for o in scene.objects for leaf in o.shape.leaves()):
        return None
    code: list[tuple[int, int]] = []
    consts: list[float] = []
    for i, obj in enumerate(scene.objects):
        _emit(obj.shape, code, consts)
        if i > 0:
            code.append((COMBINE["union"], len(consts)))
    return Program(
        torch.tensor(code, dtype=torch.int32).reshape(-1, 2),
        torch.tensor(consts, dtype=torch.float64),
    )


def _ready(scene: Any, *tensors: Tensor) -> Any | None:
    """The kernel's ops when it covers this call, else None."""
    if scene.csg_program is None:
        return None
    if any(
        t.device.type != "cpu" or t.dtype not in (torch.float32, torch.float64) for t in tensors
    ):
        return None
    return kernels.load("csg")


def uses_kernel(scene: Any) -> bool:
    """Whether a CPU evaluation of the scene runs on the kernel (the GT cache key says so)."""
    return scene.csg_program is not None and kernels.load("csg") is not None


def sdf(scene: Any, points: Tensor) -> Tensor | None:
    """f(points) [P] on the kernel, or None (see the module doc)."""
    if points.requires_grad and torch.is_grad_enabled():
        return None
    ops = _ready(scene, points)
    if ops is None:
        return None
    prog = scene.csg_program
    return ops.sdf(points.detach(), prog.code, prog.consts)


def trace(
    scene: Any,
    o: Tensor,
    d: Tensor,
    t_near: Tensor,
    t_far: Tensor,
    eps: float,
    max_steps: int,
    step_scale: float,
) -> tuple[Tensor, Tensor, int, int] | None:
    """(t, hit, steps, evals) as synthetic.trace.sphere_trace gives them, or None."""
    ops = _ready(scene, o, d, t_near, t_far)
    if ops is None:
        return None
    prog = scene.csg_program
    t, hit, evals = ops.trace(
        o.detach(), d.detach(), t_near.detach(), t_far.detach(), prog.code, prog.consts,
        float(eps), int(max_steps), float(step_scale),
    )  # fmt: skip
    steps = int(evals.max()) if evals.numel() else 0
    return t, hit, steps, int(evals.sum())


def seen(
    scene: Any,
    points: np.ndarray,
    K: np.ndarray,
    c2w: np.ndarray,
    hw: tuple[int, int],
    offset: float,
) -> np.ndarray | None:
    """[M] int32: how many of the cameras (K [V, 3, 3], c2w [V, 4, 4]) see each point, by
    synthetic.visibility.point_camera_counts's rule, or None where the kernel does not run."""
    if not uses_kernel(scene):
        return None
    rs, prog = scene.render, scene.csg_program
    counts = kernels.load("csg").seen(
        torch.from_numpy(np.ascontiguousarray(points, dtype=np.float64)),
        torch.from_numpy(np.ascontiguousarray(K, dtype=np.float64)),
        torch.from_numpy(np.ascontiguousarray(c2w, dtype=np.float64)),
        int(hw[0]), int(hw[1]), float(offset), scene.bbox_tensor(torch.float32),
        prog.code, prog.consts, float(rs.hit_eps * scene.scale), int(rs.max_steps),
        float(rs.step_scale),
    )  # fmt: skip
    return counts.numpy()
