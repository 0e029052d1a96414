"""Geometry against training time: when points are taken, what a point holds, and that taking
them changes nothing of the training."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import torch
import trimesh

from recon.config import make_config
from recon.curve import CurveTracker, curve_point, format_curve, gt_subsample
from recon.fields import Frame
from recon.train import train


def test_tracker_times_are_taken_once_each_at_the_first_step_past_them():
    tr = CurveTracker([10.0, 20.0])
    assert not tr.due(1, 9.9)
    assert tr.due(2, 10.0)
    tr.take(2, 10.0, lambda: {"chamfer": 0.1})
    assert not tr.due(3, 15.0)
    assert tr.due(4, 35.0)  # 20 s passed: one point, not one per missed time
    tr.take(4, 35.0, lambda: {"chamfer": 0.05})
    assert not tr.due(5, 39.0) and not tr.due(6, 1e9)
    assert [p["step"] for p in tr.points] == [2, 4] and tr.seconds >= 0
    assert tr.at(4) and not tr.at(3)


def test_tracker_steps_replace_times():
    tr = CurveTracker([1.0], steps=[3, 5])
    assert not tr.due(2, 100.0) and tr.due(3, 0.0)
    tr.take(3, 0.0, dict)
    assert not tr.due(3, 0.0) and tr.due(5, 0.0)


def test_gt_subsample_is_fixed_and_bounded():
    pts = np.random.default_rng(0).normal(size=(1000, 3))
    a, b = gt_subsample(pts, None, 100, 0), gt_subsample(pts, None, 100, 0)
    assert a.shape == (100, 3) and np.array_equal(a, b)
    assert gt_subsample(pts, None, 5000, 0).shape == (1000, 3)
    mesh = trimesh.creation.icosphere()
    assert gt_subsample(None, mesh, 50, 0).shape == (50, 3)
    assert gt_subsample(None, None, 50, 0) is None


def test_curve_point_of_an_exact_sphere_and_of_no_surface():
    frame = Frame((0.0, 0.0, 0.0), 1.0)
    gt = trimesh.sample.sample_surface(trimesh.creation.icosphere(5, radius=0.5), 20000, seed=0)[0]
    p = curve_point(lambda x: x.norm(dim=-1) - 0.5, frame, gt, 64, 20000, 0, "cpu")
    assert p["status"] == "ok"
    # the protocol's sampling floor for N points per side is 1/2 sqrt(area / N) (docs/metrics.md):
    # 0.0063 here; marching cubes at 64^3 (cell 0.032) adds little on top of it
    floor = 0.5 * math.sqrt(math.pi * 0.5**2 * 4 / 20000)
    assert 0.9 * floor < p["chamfer"] < 1.3 * floor and p["f1"] > 0.8
    none = curve_point(lambda x: x.norm(dim=-1) + 1.0, frame, gt, 32, 1000, 0, "cpu")
    assert none["status"] == "failed" and "zero crossing" in none["reason"]
    text = format_curve([{"step": 5, "train_s": 1.0, **p}, {"step": 9, "train_s": 2.0, **none}])
    assert text.splitlines()[0].split() == ["step", "train_s", "chamfer", "clamped", "f1"]
    assert text.splitlines()[2].split()[2] == "-"


def _records(path):
    return [json.loads(x) for x in path.read_text().splitlines()]


@pytest.fixture()
def one_thread():
    """Train at one torch thread (the runs compared here must take the same float paths), and
    give the process its setting back."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


@pytest.fixture()
def tiny_cfg():
    return {"train.steps": 12, "train.log_every": 4, "train.rays_per_batch": 64,
            "extract.resolution": 32, "eval.geometry_points": 5000, "eval.parts": False,
            "eval.render_test_views": False, "curve.resolution": 24, "curve.points": 2000,
            "curve.steps": [4, 8]}  # fmt: skip


def test_curve_points_are_logged_and_change_nothing_of_the_training(
    tiny_sphere, tmp_path, tiny_cfg, one_thread
):
    on = train(make_config(tiny_cfg), tiny_sphere, tmp_path / "on", progress=False)
    off = train(make_config({**tiny_cfg, "curve.enabled": False}), tiny_sphere, tmp_path / "off",
                progress=False)  # fmt: skip
    curve = on.metrics["curve"]
    assert [p["step"] for p in curve] == [4, 8, 12]  # the end point too
    assert all(p["train_s"] > 0 and "chamfer" in p and "f1" in p for p in curve)
    assert on.metrics["cost"]["curve_s"] == pytest.approx(sum(p["eval_s"] for p in curve))
    assert "curve" not in off.metrics and "curve_s" not in off.metrics["cost"]
    # the same training and the same final figures with the curve on or off
    losses = [[r["losses"] for r in _records(res.log_path) if "losses" in r] for res in (on, off)]
    assert losses[0] == losses[1]
    assert on.metrics["chamfer"] == off.metrics["chamfer"]
    logged = [r["curve"] for r in _records(on.log_path) if "curve" in r]
    assert [p["step"] for p in logged] == [4, 8, 12]
    assert all(math.isfinite(p["chamfer"]) for p in logged if p["status"] == "ok")


def test_a_resumed_run_keeps_its_curve(tiny_sphere, tmp_path, tiny_cfg, monkeypatch, one_thread):
    import recon.train as rt

    cfg = make_config({**tiny_cfg, "train.checkpoint_every": 6})
    full = train(cfg, tiny_sphere, tmp_path / "full", progress=False)
    real_step = rt._step

    def killed_at_9(cfg_, run, step, *rest):
        if step == 9:
            raise KeyboardInterrupt
        return real_step(cfg_, run, step, *rest)

    monkeypatch.setattr(rt, "_step", killed_at_9)
    with pytest.raises(KeyboardInterrupt):
        train(cfg, tiny_sphere, tmp_path / "cut", progress=False)
    monkeypatch.setattr(rt, "_step", real_step)
    # resumed from step 6: the point after step 4 is kept, the one after 8 is taken again
    again = train(cfg, tiny_sphere, tmp_path / "cut", progress=False)
    drop = ("train_s", "eval_s")
    strip = lambda c: [{k: v for k, v in p.items() if k not in drop} for p in c]  # noqa: E731
    assert strip(again.metrics["curve"]) == strip(full.metrics["curve"])
    assert again.metrics["cost"]["curve_s"] == pytest.approx(
        sum(p["eval_s"] for p in again.metrics["curve"])
    )
