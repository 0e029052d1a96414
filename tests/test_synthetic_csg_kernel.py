"""The compiled CSG kernel (kernels/csg.cpp) against its torch twin (synthetic/sdf.py, shapes.py,
trace.py and visibility.py's tracing), on every bundled analytic scene."""

from __future__ import annotations

import os
from functools import partial

import numpy as np
import pytest
import torch

import kernels
import synthetic
from synthetic import csg_program
from synthetic.trace import ray_box, sphere_trace
from synthetic.visibility import point_camera_counts, train_cameras

pytestmark = pytest.mark.skipif(
    os.environ.get("SURFBENCH_KERNELS", "on").lower() in ("off", "0", "no"),
    reason="SURFBENCH_KERNELS=off",
)
SCENES = [
    "csg-object",
    "thin-rods",
    "bowl",
    "textureless-planes",
    "city-block",
    "city-block-wide",
    "city-shadows",
    "city-plaza",
    "varying-light",
    "chain",
    "sphere",
]  # every analytic bundled scene
ALL_SHAPES = """
name: every-shape
description: every analytic shape and operation, placed, rotated and scaled
cameras: {rig: sphere, views: 6, test_views: 1, radius: 3.0}
image: {width: 24, height: 24}
materials: {m: {type: constant, color: [0.5, 0.5, 0.5]}}
objects:
  - type: smooth_union
    material: m
    k: 0.1
    scale: 0.9
    rotate: [10, 20, 30]
    children:
      - {type: sphere, radius: 0.2, translate: [0.3, 0, 0]}
      - {type: box, half_size: [0.1, 0.2, 0.15], rotate: [0, 0, 45]}
      - {type: rounded_box, half_size: [0.2, 0.1, 0.1], radius: 0.05, translate: [0, 0.4, 0]}
  - type: intersection
    material: m
    children:
      - {type: torus, major_radius: 0.3, minor_radius: 0.08, translate: [0, 0, -0.5]}
      - {type: plane, normal: [0.2, 0.1, 1.0], offset: -0.5}
  - type: subtraction
    material: m
    translate: [-0.4, -0.4, 0.3]
    children:
      - {type: capsule, a: [0, 0, -0.2], b: [0.1, 0.2, 0.2], radius: 0.1}
      - {type: cylinder, radius: 0.05, height: 1.0, scale: 1.5}
  - type: union
    material: m
    children:
      - {type: cone, radius_bottom: 0.15, radius_top: 0.02, height: 0.4, translate: [0.5, -0.5, 0]}
      - {type: cone, radius_bottom: 0.0, radius_top: 0.1, height: 0.3, translate: [0.5, 0.5, 0]}
"""


def every_shape(tmp_path):
    path = tmp_path / "every-shape.yaml"
    path.write_text(ALL_SHAPES)
    return synthetic.load_scene(str(path))


def scenes(tmp_path):
    return [synthetic.load_scene(n) for n in SCENES] + [every_shape(tmp_path)]


def twin_sdf(scene, x):
    """The torch shapes' SDF (Scene.sdf without the kernel)."""
    out = scene.objects[0].shape(x)
    for obj in scene.objects[1:]:
        out = torch.minimum(out, obj.shape(x))
    return out


def box_points(scene, n, dtype, seed=0):
    lo, hi = scene.bbox_tensor(dtype)
    gen = torch.Generator().manual_seed(seed)
    return lo + (hi - lo) * torch.rand(n, 3, generator=gen, dtype=dtype)


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_the_sdf_equals_the_torch_shapes(tmp_path, dtype):
    tol = {torch.float32: 1e-6, torch.float64: 1e-14}[dtype]
    for scene in scenes(tmp_path):
        assert scene.csg_program is not None, scene.name
        x = box_points(scene, 20_000, dtype)
        got = csg_program.sdf(scene, x)
        assert got is not None and got.dtype == dtype
        scale = max(1.0, float(twin_sdf(scene, x).abs().max()))
        torch.testing.assert_close(got, twin_sdf(scene, x), rtol=0, atol=tol * scale)
        assert torch.equal(scene.sdf(x), got)  # Scene.sdf takes the kernel without grad


def test_a_gradient_takes_the_torch_shapes():
    scene = synthetic.load_scene("csg-object")
    x = box_points(scene, 100, torch.float32).requires_grad_()
    assert csg_program.sdf(scene, x) is None
    (g,) = torch.autograd.grad(scene.sdf(x).sum(), x)
    assert torch.isfinite(g).all()


def camera_rays(scene, n, seed=0):
    gen = torch.Generator().manual_seed(seed)
    o = torch.randn(n, 3, generator=gen)
    o = o / o.norm(dim=-1, keepdim=True) * 3.0 * scene.scale
    d = -o / o.norm(dim=-1, keepdim=True) + 0.3 * torch.randn(n, 3, generator=gen)
    return o, d / d.norm(dim=-1, keepdim=True)


def test_sphere_tracing_equals_the_torch_tracer(tmp_path):
    """Same hits; t within the hit tolerance (the last step lands within eps of the surface
    in both, from sums in another order); misses at max(t_far, 0)."""
    for scene in scenes(tmp_path):
        o, d = camera_rays(scene, 5_000)
        t_near, t_far = ray_box(o, d, scene.bbox_tensor(torch.float32))
        rs, eps = scene.render, scene.render.hit_eps * scene.scale
        ref = sphere_trace(partial(twin_sdf, scene), o, d, t_near, t_far, eps,
                           rs.max_steps, rs.step_scale)  # fmt: skip
        t, hit, steps, evals = csg_program.trace(
            scene, o, d, t_near, t_far, eps, rs.max_steps, rs.step_scale
        )
        assert torch.equal(hit, ref.hit), scene.name
        assert hit.any() and (~hit).any()
        torch.testing.assert_close(t[hit], ref.t[hit], rtol=0, atol=100 * eps)
        assert torch.equal(t[~hit], ref.t[~hit])
        assert steps <= rs.max_steps and evals > 0


def test_rays_outside_the_box_take_no_step_and_max_steps_ends_a_ray():
    scene = synthetic.load_scene("sphere")
    o = torch.tensor([[5.0, 5.0, 5.0], [0.0, 0.0, -3.0]])
    d = torch.tensor([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    t_near, t_far = ray_box(o, d, scene.bbox_tensor(torch.float32))
    t, hit, _, evals = csg_program.trace(scene, o, d, t_near, t_far, 1e-5, 256, 0.95)
    assert not hit[0] and t[0] == max(float(t_far[0]), 0.0) and hit[1]
    t, hit, steps, _ = csg_program.trace(scene, o[1:], d[1:], t_near[1:], t_far[1:], 1e-5, 2, 0.95)
    assert not hit[0] and steps == 2 and t[0] == t_far[1]  # out of steps: a miss


@pytest.mark.parametrize("name", ["csg-object", "city-block"])
def test_camera_counts_equal_the_torch_tracers(name, monkeypatch):
    """point_camera_counts on the kernel and on the torch tracer: the same counts (points in the
    box, in the open and inside and behind the shapes)."""
    scene = synthetic.load_scene(name)
    pts = box_points(scene, 800, torch.float64).numpy()
    got = point_camera_counts(scene, pts)
    monkeypatch.setattr(kernels, "_loaded", {})
    monkeypatch.setattr(kernels, "_failed", {"reason": "off for the twin"})
    assert not csg_program.uses_kernel(scene)
    want = point_camera_counts(scene, pts)
    assert got.dtype == want.dtype == np.uint16
    np.testing.assert_array_equal(got, want)
    assert 0 < want.mean() < len(train_cameras(scene)[0])


def test_the_gt_key_names_the_kernel(monkeypatch):
    """A GT built on the kernel sits under its own key (and the camera counts beside it)."""
    from synthetic.groundtruth import gt_key

    scene = synthetic.load_scene("bowl")
    on = gt_key(scene)
    monkeypatch.setattr(kernels, "_loaded", {})
    monkeypatch.setattr(kernels, "_failed", {"reason": "off"})
    assert on == gt_key(scene) + "-csg"


@pytest.mark.scan
def test_a_mesh_scene_has_no_program():
    """bunny (a mesh): distances and rays stay on the mesh engine."""
    scene = synthetic.load_scene("bunny")
    assert scene.csg_program is None and not csg_program.uses_kernel(scene)
    assert csg_program.sdf(scene, torch.zeros(2, 3)) is None


def test_a_malformed_program_is_refused():
    ops = kernels.load("csg")
    x = torch.zeros(4, 3)
    code = torch.tensor([[20, 0]], dtype=torch.int32)  # a combine with nothing on the stack
    with pytest.raises(RuntimeError, match="malformed"):
        ops.sdf(x, code, torch.zeros(0, dtype=torch.float64))
    with pytest.raises(RuntimeError, match="unknown opcode"):
        ops.sdf(x, torch.tensor([[99, 0]], dtype=torch.int32), torch.zeros(1, dtype=torch.float64))
