"""Stress settings: training views only, seeded and recorded; held-out views and GT unchanged."""

from __future__ import annotations

import math

import numpy as np
import pytest

import synthetic
from synthetic.stress import (
    Stress,
    apply_to_training,
    corrupt_images,
    keep_views,
    perturb_poses,
    stress_value,
)

TINY = {"image.width": 16, "image.height": 16, "cameras.views": 8, "cameras.test_views": 2}
TINY_GT = {"gt.mesh_resolution": 32, "gt.points": 300}


@pytest.fixture(autouse=True)
def _cache(tmp_path_factory, monkeypatch):
    monkeypatch.setenv("SURFBENCH_CACHE", str(tmp_path_factory.getbasetemp() / "cache"))


@pytest.fixture(scope="module")
def clean():
    return synthetic.render(synthetic.load_scene("csg-object", {**TINY, **TINY_GT}))


def _stressed(**stress):
    over = {**TINY, **TINY_GT, **{f"stress.{k}": v for k, v in stress.items()}}
    return synthetic.render(synthetic.load_scene("csg-object", over))


def _held_out(ds):
    return ds.images[ds.test_ids], ds.c2w[ds.test_ids], ds.K[ds.test_ids], ds.masks[ds.test_ids]


def _assert_same_held_out_and_gt(a, b):
    for x, y in zip(_held_out(a), _held_out(b)):
        assert np.array_equal(x, y)
    assert np.array_equal(a.gt_points, b.gt_points)
    assert np.array_equal(a.gt_mesh.vertices, b.gt_mesh.vertices)
    assert np.array_equal(a.gt_mesh.faces, b.gt_mesh.faces)


def test_keep_views_spreads_the_kept_views_over_the_rig():
    assert keep_views(48, None) == list(range(48))
    assert keep_views(48, 60) == list(range(48))
    assert keep_views(48, 6) == [0, 9, 19, 28, 38, 47]
    assert keep_views(8, 2) == [0, 7]
    assert len(keep_views(48, 24)) == 24


@pytest.mark.parametrize(
    "stress", [{"views": 3}, {"pose_rot_deg": 2.0, "pose_trans": 0.01}, {"image_noise": 10.0}]
)
def test_a_stress_leaves_the_held_out_views_and_the_gt_bit_identical(clean, stress):
    _assert_same_held_out_and_gt(clean, _stressed(**stress))


def test_thinning_keeps_the_chosen_training_views_bit_identical(clean):
    ds = _stressed(views=3)
    kept = keep_views(len(clean.train_ids), 3)
    assert len(ds.train_ids) == 3 and ds.meta["stress"]["kept_views"] == kept
    for i, j in zip(ds.train_ids, kept):
        assert np.array_equal(ds.images[i], clean.images[clean.train_ids[j]])
        assert np.array_equal(ds.c2w[i], clean.c2w[clean.train_ids[j]])


def test_pose_noise_moves_the_cameras_not_the_images(clean):
    ds = _stressed(pose_rot_deg=2.0)
    tr = ds.train_ids
    assert np.array_equal(ds.images[tr], clean.images[clean.train_ids])
    record = ds.meta["stress"]["pose_noise"]
    assert len(record) == len(tr)
    for i, rec in zip(tr, record):
        true, seen = clean.c2w[clean.train_ids[i]], ds.c2w[i]
        assert np.allclose(seen[:3, 3], true[:3, 3])  # no shift asked: the centre stays
        rel = seen[:3, :3] @ true[:3, :3].T
        angle = math.degrees(math.acos(np.clip((np.trace(rel) - 1) / 2, -1, 1)))
        assert angle == pytest.approx(np.linalg.norm(rec["rot_deg"]), abs=1e-5)
        assert angle > 0


def test_the_rotation_noise_has_the_asked_sigma():
    c2w = np.tile(np.eye(4), (4000, 1, 1))
    c2w[:, 2, 3] = 3.0
    out, record = perturb_poses(
        c2w, np.zeros(3), Stress(pose_rot_deg=1.0, pose_trans=0.02), np.random.default_rng(0)
    )
    rot = np.array([r["rot_deg"] for r in record])
    shift = np.array([r["shift"] for r in record])
    assert rot.std() == pytest.approx(1.0, rel=0.03)
    assert shift.std() == pytest.approx(0.02 * 3.0, rel=0.03)  # σ_t × the camera's distance
    assert np.allclose(out[:, :3, 3] - c2w[:, :3, 3], shift, atol=1e-7)
    assert np.allclose(np.linalg.det(out[:, :3, :3]), 1.0)


def test_the_draws_are_seeded_and_recorded():
    a = _stressed(pose_rot_deg=1.0, image_noise=5.0)
    b = _stressed(pose_rot_deg=1.0, image_noise=5.0)
    c = _stressed(pose_rot_deg=1.0, image_noise=5.0, seed=1)
    assert np.array_equal(a.images, b.images) and np.array_equal(a.c2w, b.c2w)
    assert a.meta["stress"] == b.meta["stress"]
    assert not np.array_equal(a.c2w[a.train_ids], c.c2w[c.train_ids])
    assert not np.array_equal(a.images[a.train_ids], c.images[c.train_ids])
    assert a.meta["stress"]["image_noise"] == 5.0 and a.meta["stress"]["seed"] == 0


def test_image_noise_has_the_asked_sigma_in_8_bit_units():
    grey = np.full((2, 64, 64, 3), 0.5, np.float32)
    out = corrupt_images(grey, Stress(image_noise=10.0), np.random.default_rng(0))
    assert ((out - 0.5) * 255).std() == pytest.approx(10.0, rel=0.03)
    assert np.allclose(out * 255, np.round(out * 255), atol=1e-3)  # 8-bit values
    assert corrupt_images(grey, Stress(), np.random.default_rng(0)) is grey


def test_jpeg_quantises_and_stays_close():
    gen = np.random.default_rng(0)
    smooth = np.repeat(np.linspace(0, 1, 32, dtype=np.float32)[None, :, None], 32, 0)
    images = np.repeat(smooth[None, :, :, :], 3, axis=3)
    out = corrupt_images(images, Stress(jpeg_quality=20), gen)
    assert out.shape == images.shape and not np.array_equal(out, images)
    assert np.abs(out - images).mean() < 0.05


def test_texture_swaps_the_shading_not_the_geometry(clean):
    flat = _stressed(texture="constant")
    assert np.array_equal(flat.gt_points, clean.gt_points)
    assert np.array_equal(flat.masks, clean.masks)  # the same surface, seen from the same rig
    assert not np.array_equal(flat.images, clean.images)
    # constant albedo under one light: the lit pixels of a view take fewer distinct colours
    tr = flat.train_ids[0]
    assert len(np.unique(flat.images[tr][flat.masks[tr]], axis=0)) <= len(
        np.unique(clean.images[tr][clean.masks[tr]], axis=0)
    )


def test_apply_to_training_is_the_identity_when_nothing_is_asked():
    c2w, images = np.tile(np.eye(4), (3, 1, 1)), np.zeros((3, 4, 4, 3), np.float32)
    poses, out, record = apply_to_training(c2w, images, np.zeros(3), Stress())
    assert poses is c2w and out is images and record == []


def test_stress_value_reads_defaults_and_the_rig_count():
    scene = synthetic.load_scene("csg-object", TINY)
    assert stress_value(scene, "stress.views") == 8
    assert stress_value(scene, "stress.pose_rot_deg") == 0.0
    assert stress_value(scene, "lights.variation.exposure_std") == 0.0
    with pytest.raises(KeyError, match="no 'nope'"):
        stress_value(scene, "stress.nope")


@pytest.mark.parametrize(
    "key, value",
    [
        ("stress.views", 1),
        ("stress.pose_rot_deg", -1),
        ("stress.image_noise", float("nan")),
        ("stress.texture", "plaid"),
        ("stress.jpeg_quality", 0),
        ("stress.blur", 1),
    ],
)
def test_bad_stress_values_are_scene_errors(key, value):
    with pytest.raises(synthetic.SceneError, match="stress"):
        synthetic.load_scene("csg-object", {key: value})


def test_the_scene_cli_rejects_a_bad_stress_with_one_line(capsys):
    from synthetic.cli import main

    argv = ["render", "--scene", "csg-object", "--set", "stress.views=1", "--out", "/nonexistent"]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "stress.views" in err[0]
