"""The sphere tracer and renderer: closed-form depth, the plain twin, masks vs GT, determinism."""

from __future__ import annotations

import sys

import numpy as np
import pytest
import torch

import synthetic
from data.dataset import pixel_rays
from synthetic.trace import intra_op_threads, ray_box, sphere_trace, sphere_trace_plain

TINY = {"image.width": 16, "image.height": 16, "cameras.views": 2, "cameras.test_views": 1}
TINY_GT = {"gt.mesh_resolution": 32, "gt.points": 300}


@pytest.fixture(autouse=True)
def _cache(tmp_path_factory, monkeypatch):
    monkeypatch.setenv("SURFBENCH_CACHE", str(tmp_path_factory.getbasetemp() / "cache"))


def closed_form_sphere(o: np.ndarray, d: np.ndarray, r: float) -> tuple[np.ndarray, np.ndarray]:
    """|o + t d| = r:  t = -b - sqrt(b² - c), b = o·d, c = |o|² - r². Returns t [R], disc [R]."""
    b = (o * d).sum(-1)
    disc = b * b - ((o * o).sum(-1) - r * r)
    return -b - np.sqrt(np.maximum(disc, 0.0)), disc


def test_sphere_depth_matches_the_closed_form():
    scene = synthetic.load_scene("sphere", {**TINY, "image.width": 32, "image.height": 32})
    ds = synthetic.render(scene, ground_truth=False)
    r = scene.objects[0].shape.radius
    for v in range(ds.num_views):
        o, d = pixel_rays(torch.from_numpy(ds.K[v]), torch.from_numpy(ds.c2w[v]), 32, 32)
        t, disc = closed_form_sphere(o.numpy(), d.numpy(), r)
        clear = np.abs(disc) > 1e-3  # away from grazing rays the mask must be exact
        hit = disc.reshape(32, 32) > 0
        assert np.array_equal(ds.masks[v][clear.reshape(32, 32)], hit[clear.reshape(32, 32)])
        m = ds.masks[v]
        assert np.abs(ds.ray_depth[v][m] - t.reshape(32, 32)[m]).max() <= 1e-4
        z = t * (d.numpy() @ ds.c2w[v][:3, 2])
        assert np.abs(ds.depth[v][m] - z.reshape(32, 32)[m]).max() <= 1e-4
        p = o.numpy() + t[:, None] * d.numpy()
        n = (p / np.linalg.norm(p, axis=1, keepdims=True)).reshape(32, 32, 3)
        assert np.abs(ds.normals[v][m] - n[m]).max() <= 1e-4
        assert np.isinf(ds.depth[v][~m]).all() and (ds.normals[v][~m] == 0).all()


def test_compacted_trace_equals_the_plain_twin():
    scene = synthetic.load_scene("csg-object")
    gen = torch.Generator().manual_seed(0)
    o = torch.nn.functional.normalize(torch.randn(600, 3, generator=gen), dim=-1) * 3.0
    target = torch.rand(600, 3, generator=gen) - 0.5
    d = torch.nn.functional.normalize(target - o, dim=-1)
    tn, tf = ray_box(o, d, scene.bbox_tensor(torch.float32))
    args = (scene.sdf, o, d, tn, tf, 1e-5)
    with intra_op_threads(1):
        fast, plain = sphere_trace(*args), sphere_trace_plain(*args)
    assert torch.equal(fast.hit, plain.hit) and 0.2 < fast.hit.float().mean() < 0.9
    assert torch.allclose(fast.t, plain.t, atol=1e-5, rtol=0)
    assert fast.evals < plain.evals


def test_ray_box_edge_cases():
    box = torch.tensor([[-1.0, -1.0, -1.0], [1.0, 1.0, 1.0]])
    o = torch.tensor([[-3.0, 0.0, 0.0], [0.0, 0.0, 0.0], [-3.0, 2.0, 0.0], [0.0, 0.0, 3.0]])
    d = torch.tensor([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    tn, tf = ray_box(o, d, box)
    assert torch.allclose(tn[:2], torch.tensor([2.0, 0.0])) and torch.allclose(
        tf[:2], torch.tensor([4.0, 1.0])
    )
    assert (tn[2:] > tf[2:]).all()  # parallel outside the slab, and pointing away
    empty = ray_box(torch.zeros(0, 3), torch.zeros(0, 3), box)
    assert empty[0].shape == (0,)
    tr = sphere_trace(lambda p: p.norm(dim=-1) - 0.5, o[2:], d[2:], tn[2:], tf[2:], 1e-5)
    assert tr.evals == 0 and not tr.hit.any()  # rays that miss the box are never traced


def test_a_single_ray_hits_a_sphere_head_on():
    o, d = torch.tensor([[0.0, 0.0, -3.0]]), torch.tensor([[0.0, 0.0, 1.0]])
    tr = sphere_trace(
        lambda p: p.norm(dim=-1) - 1.0, o, d, torch.zeros(1), torch.full((1,), 9.0), 1e-6
    )
    assert tr.hit.item() and abs(tr.t.item() - 2.0) < 1e-5


def test_render_is_bit_identical_on_a_rerun():
    scene = synthetic.load_scene("varying-light", {**TINY, **TINY_GT})
    a, b = synthetic.render(scene), synthetic.render(scene)
    for key in ("images", "masks", "depth", "ray_depth", "normals", "K", "c2w", "gt_points"):
        assert np.array_equal(getattr(a, key), getattr(b, key)), key
    assert a.meta == b.meta


def test_gt_points_project_onto_mask_pixels_in_every_view():
    size = 48
    scene = synthetic.load_scene(
        "csg-object",
        {"image.width": size, "image.height": size, "cameras.views": 5, "cameras.test_views": 2}
        | {"gt.mesh_resolution": 64, "gt.points": 3000},
    )
    ds = synthetic.render(scene)
    assert ds.meta["gt_points"] > 2900 and ds.meta["gt_mesh_resolution"] == 64
    pts = np.concatenate([ds.gt_points, np.ones((len(ds.gt_points), 1))], axis=1)
    for v in range(ds.num_views):
        cam = (np.linalg.inv(ds.c2w[v]) @ pts.T).T[:, :3]  # [M, 3] camera coordinates
        uv = (ds.K[v] @ cam.T).T
        u, w = uv[:, 0] / uv[:, 2], uv[:, 1] / uv[:, 2]
        inside = (cam[:, 2] > 0) & (u >= 0) & (u < size) & (w >= 0) & (w < size)
        col, row = np.floor(u[inside]).astype(int), np.floor(w[inside]).astype(int)
        m = np.pad(ds.masks[v], 1)
        dilated = np.zeros_like(ds.masks[v])
        for dy in (0, 1, 2):  # 1-pixel tolerance at silhouettes
            for dx in (0, 1, 2):
                dilated |= m[dy : dy + size, dx : dx + size]
        assert inside.sum() > 1000 and dilated[row, col].all(), f"view {v}"


def test_training_exposure_varies_and_test_views_stay_nominal():
    ds = synthetic.render(synthetic.load_scene("varying-light", TINY), ground_truth=False)
    exposure = ds.meta["exposure"]
    assert len(exposure) == 3 and exposure[2] == 1.0 and exposure[0] != exposure[1]
    flat = synthetic.render(synthetic.load_scene("csg-object", TINY), ground_truth=False)
    assert flat.meta["exposure"] == [1.0, 1.0, 1.0]
    assert np.array_equal(flat.masks, ds.masks)  # lighting never moves the geometry


def test_shadows_darken_some_lit_pixels():
    over = {**TINY, "image.width": 32, "image.height": 32}
    lit = synthetic.render(synthetic.load_scene("textureless-planes", over), ground_truth=False)
    off = {**over, "lights.sun.shadows": False}
    unlit = synthetic.render(synthetic.load_scene("textureless-planes", off), ground_truth=False)
    diff = (unlit.images - lit.images).sum(-1)
    assert (diff >= -1e-6).all() and (diff > 0.1).sum() > 20


@pytest.mark.parametrize("name", synthetic.scene_names())
def test_every_bundled_scene_renders_at_a_tiny_size(name):
    ds = synthetic.render(synthetic.load_scene(name, {**TINY, **TINY_GT}))
    assert ds.images.shape == (3, 16, 16, 3) and ds.train_ids == [0, 1] and ds.test_ids == [2]
    assert all(ds.masks[v].any() for v in range(3)), "every view sees the surface"
    assert np.isfinite(ds.images).all() and 0 <= ds.images.min() and ds.images.max() <= 1
    n = np.linalg.norm(ds.normals[ds.masks], axis=-1)
    assert np.allclose(n, 1.0, atol=1e-4)
    assert (ds.ray_depth[ds.masks] >= ds.depth[ds.masks] - 1e-5).all()
    assert len(ds.gt_mesh.faces) > 0 and len(ds.gt_points) > 0
    assert ds.meta["scene"] == name and ds.meta["scene_file_hash"]


def test_render_restores_the_thread_setting():
    before = torch.get_num_threads()
    synthetic.render(synthetic.load_scene("sphere", TINY), ground_truth=False, threads=1)
    assert torch.get_num_threads() == before


@pytest.mark.gpu
def test_cuda_render_matches_cpu():
    scene = synthetic.load_scene("csg-object", {**TINY, "image.width": 32, "image.height": 32})
    cpu = synthetic.render(scene, ground_truth=False)
    gpu = synthetic.render(scene, device="cuda", ground_truth=False)
    both = cpu.masks & gpu.masks
    assert (cpu.masks != gpu.masks).mean() < 0.01
    assert np.abs(cpu.ray_depth[both] - gpu.ray_depth[both]).max() < 1e-4


@pytest.mark.scan
def test_mesh_scenes_ray_cast_the_same_surface_as_sphere_tracing(monkeypatch):
    render_mod = sys.modules["synthetic.render"]  # the module (the package exports the function)
    scene = synthetic.load_scene("bunny", {**TINY, "image.width": 24, "image.height": 24})
    cast = synthetic.render(scene, ground_truth=False)
    monkeypatch.setattr(render_mod, "_mesh_only", lambda s: False)  # force the sphere tracer
    traced = synthetic.render(scene, ground_truth=False)
    # Views from below see the scan's open base: ray casting looks through the holes, while the
    # parity-signed SDF flips sign across them, so the tracer stops there. Compare views above.
    above = [v for v in range(cast.num_views) if cast.c2w[v][2, 3] >= 0]
    assert len(above) == 2
    both = cast.masks[above] & traced.masks[above]
    assert (cast.masks[above] != traced.masks[above]).sum() <= 2 and both.sum() > 300
    assert np.abs(cast.ray_depth[above][both] - traced.ray_depth[above][both]).max() < 1e-4
    assert np.abs(cast.images[above][both] - traced.images[above][both]).max() < 1e-3
