from __future__ import annotations

import json

import pytest
import torch
import trimesh

import recon.train as rt
import synthetic
from recon.checkpoint import CheckpointMismatch
from recon.config import make_config
from recon.train import TrainResult, train

METRIC_KEYS = {
    "acc", "comp", "chamfer", "precision", "recall", "f1", "tau", "f1_at", "acc50", "acc95",
    "comp50", "comp95", "overall50", "overall95", "normal_consistency", "psnr", "ssim",
    "protocol", "status", "reason", "cost", "parts",
}  # fmt: skip
COST_KEYS = {
    "train_s",
    "extract_s",
    "geometry_s",
    "eval_s",
    "steps",
    "steps_per_s",
    "params",
    "peak_mem_mb",
    "device",
}
LOG_KEYS = {"step", "losses", "psnr", "active_levels", "eps", "eps_cells", "curvature_weight",
            "lr_scale", "stage", "inv_s"}  # fmt: skip

TINY = {
    "device": "cpu",
    "encoding.levels": 4,
    "encoding.log2_table_size": 12,
    "encoding.finest_resolution": 128,  # b = 2: resolutions 16, 32, 64, 128
    "schedule.start_levels": 2,
    "schedule.level_every": 2,
    "schedule.curvature_warmup": 4,
    "schedule.lr_warmup": 2,
    "sdf.init_radius": 0.7,
    "sampling.grid_resolution": 16,
    "sampling.grid_every": 2,
    "sampling.uniform_samples": 4,
    "sampling.importance_samples": 8,
    "sampling.march_steps": 32,
    "loss.box_points": 32,
    "train.steps": 6,
    "train.rays_per_batch": 64,
    "train.log_every": 2,
    "train.checkpoint_every": 3,
    "train.surface_check_every": 2,
    "extract.resolution": 32,
    "eval.geometry_points": 5000,
    "eval.parts_points": 5000,
    "eval.chunk_rays": 256,
}


def _log(path):
    """The loss records of a log.jsonl (curve points are lines of their own)."""
    return [r for r in map(json.loads, path.read_text().splitlines()) if "losses" in r]


def test_plumbing_files_and_keys(tiny_sphere, tmp_path):
    res = train(make_config(TINY), tiny_sphere, tmp_path, progress=False)
    assert isinstance(res, TrainResult) and res.status == "ok" and res.reason == ""
    for name in ("mesh.ply", "metrics.json", "config.yaml", "log.jsonl", "checkpoint.pt"):
        assert (tmp_path / name).is_file(), name
    m = json.loads((tmp_path / "metrics.json").read_text())
    assert METRIC_KEYS <= set(m) and COST_KEYS <= set(m["cost"])
    assert m["status"] == "ok" and m["protocol"] == "synthetic" and m["cost"]["steps"] == 6
    assert m["cost"]["device"] == "cpu" and m["cost"]["params"] > 0
    assert all(m["cost"][k] > 0 for k in ("extract_s", "geometry_s", "eval_s"))
    assert m["chamfer"] > 0 and 0 <= m["f1"] <= 1 and m["psnr"] > 0
    log = _log(tmp_path / "log.jsonl")
    assert [r["step"] for r in log] == [0, 2, 4, 5]
    assert (
        LOG_KEYS <= set(log[0]) and log[0]["active_levels"] == 2 and log[-1]["active_levels"] == 4
    )
    assert log[1]["eps"] == pytest.approx(1.0 / 64)  # step 2: 3 levels active, finest res 64
    mesh = trimesh.load(res.mesh_path)
    assert len(mesh.faces) > 0
    # the sanity sphere is one part, which carries all of the error
    assert set(m["parts"]) == {"objects[0]:sphere"}
    part = m["parts"]["objects[0]:sphere"]
    assert part["share_comp"] == pytest.approx(1.0) and part["comp"] > 0 and 0 <= part["f1"] <= 1
    cfg_back = make_config(
        {f"{k}.{kk}": vv for k, v in __import__("yaml").safe_load(
            (tmp_path / "config.yaml").read_text()).items() if isinstance(v, dict)
         for kk, vv in v.items()}
    )  # fmt: skip
    assert cfg_back.train.steps == 6


def test_nan_loss_ends_the_run_as_diverged(tiny_sphere, tmp_path, monkeypatch):
    import recon.objective as ro

    calls = {"n": 0}
    real = ro.rgb_loss

    def flaky(pred, target, kind="l1"):
        calls["n"] += 1
        out = real(pred, target, kind)
        return out * float("nan") if calls["n"] == 3 else out

    monkeypatch.setattr(ro, "rgb_loss", flaky)
    res = train(make_config(TINY), tiny_sphere, tmp_path, progress=False)
    assert res.status == "diverged" and "non-finite loss at step 2" in res.reason
    assert res.mesh_path is None
    m = json.loads((tmp_path / "metrics.json").read_text())
    assert m["status"] == "diverged" and m["chamfer"] is None and m["cost"]["steps"] == 2


def test_lost_surface_is_diverged(tiny_sphere, tmp_path):
    # a sphere of radius 3 contains the whole box: the SDF is negative everywhere in it
    res = train(make_config({**TINY, "sdf.init_radius": 3.0}), tiny_sphere, tmp_path, False)
    assert res.status == "diverged" and "lost its surface at step 0" in res.reason


def test_resume_continues_at_the_saved_step(tiny_sphere, tmp_path, monkeypatch):
    cfg = make_config(TINY)
    full = train(cfg, tiny_sphere, tmp_path / "full", progress=False)
    real_step = rt._step

    def killed_at_4(cfg_, run, step, *rest):
        if step == 4:
            raise KeyboardInterrupt
        return real_step(cfg_, run, step, *rest)

    monkeypatch.setattr(rt, "_step", killed_at_4)
    with pytest.raises(KeyboardInterrupt):
        train(cfg, tiny_sphere, tmp_path / "cut", progress=False)
    assert torch.load(tmp_path / "cut" / "checkpoint.pt", weights_only=False)["step"] == 3
    monkeypatch.setattr(rt, "_step", real_step)
    resumed = []
    monkeypatch.setattr(
        rt, "_step", lambda c, r, s, *k: resumed.append(s) or real_step(c, r, s, *k)
    )
    again = train(cfg, tiny_sphere, tmp_path / "cut", progress=False)
    assert resumed == [3, 4, 5] and again.status == "ok"
    log_full, log_cut = _log(full.log_path), _log(again.log_path)
    assert [r["step"] for r in log_cut] == [0, 2, 4, 5]
    assert [r["losses"] for r in log_cut] == [r["losses"] for r in log_full]  # same numbers


def test_same_seed_same_result_and_other_seed_differs(tiny_sphere, tmp_path):
    cfg = make_config({**TINY, "train.steps": 3, "eval.render_test_views": False})
    a = _log(train(cfg, tiny_sphere, tmp_path / "a", progress=False).log_path)
    b = _log(train(cfg, tiny_sphere, tmp_path / "b", progress=False).log_path)
    c = _log(train(make_config({**TINY, "train.steps": 3, "seed": 1,
                                "eval.render_test_views": False}),
                   tiny_sphere, tmp_path / "c", progress=False).log_path)  # fmt: skip
    assert [r["losses"] for r in a] == [r["losses"] for r in b]
    assert [r["losses"] for r in a] != [r["losses"] for r in c]


def test_checkpoint_of_another_config_is_refused(tiny_sphere, tmp_path):
    train(make_config({**TINY, "train.steps": 3}), tiny_sphere, tmp_path, progress=False)
    with pytest.raises(CheckpointMismatch, match="another config"):
        train(make_config({**TINY, "train.steps": 3, "seed": 5}), tiny_sphere, tmp_path, False)


@pytest.mark.slow
def test_sphere_training_lowers_the_loss_and_closes_the_mesh(tmp_path):
    scene = synthetic.load_scene(
        "sphere", {"image.width": 64, "image.height": 64, "cameras.views": 24,
                   "cameras.test_views": 2, "gt.mesh_resolution": 128},
    )  # fmt: skip
    ds = synthetic.render(scene)
    cfg = make_config(
        {
            "device": "cpu",
            "train.steps": 400,
            "schedule.level_every": 50,
            "extract.resolution": 128,
            "eval.geometry_points": 100_000,
        }
    )
    res = train(cfg, ds, tmp_path, progress=False)
    assert res.status == "ok"
    log = _log(res.log_path)
    first, last = log[0]["losses"]["rgb"], log[-1]["losses"]["rgb"]
    assert last < 0.5 * first
    mesh = trimesh.load(res.mesh_path)
    assert mesh.is_watertight
    assert res.metrics["chamfer"] < 0.02


@pytest.mark.parametrize(
    "overrides",
    [
        {"grad.mode": "analytic"},
        {"grad.mode": "analytic", "schedule.progressive": False},
        {"grad.taps": 6, "render.density": "volsdf"},
        {"sampling.mode": "neus", "sampling.coarse_samples": 8, "background.kind": "constant"},
        {"train.error_sampling": 0.5, "color.grid_levels": 0, "loss.mask_weight": 0.0},
    ],
)
def test_every_mode_trains(tiny_sphere, tmp_path, overrides):
    cfg = make_config({**TINY, "train.steps": 2, "eval.render_test_views": False, **overrides})
    res = train(cfg, tiny_sphere, tmp_path, progress=False)
    assert res.status == "ok", res.reason
    assert [r["step"] for r in _log(res.log_path)] == [0, 1]


def test_part_figures_only_for_synthetic_scenes(tiny_sphere):
    import dataclasses

    from eval.run_figures import part_figures

    mesh = tiny_sphere.gt_mesh
    parts = part_figures(mesh, tiny_sphere, 5000)
    assert set(parts) == {"objects[0]:sphere"}
    shrunk = mesh.copy().apply_scale(0.95)  # radius 0.8 -> 0.76: every point 0.04 off
    worse = part_figures(shrunk, tiny_sphere, 5000)["objects[0]:sphere"]
    assert worse["comp"] == pytest.approx(0.04, abs=0.01)
    assert worse["comp"] > parts["objects[0]:sphere"]["comp"] + 0.02
    imported = dataclasses.replace(tiny_sphere, scene=None)  # as from --data (idr, nerf, colmap)
    assert part_figures(mesh, imported, 5000) is None


def test_optimizer_groups_cover_every_parameter_once():
    from recon.model import SurfaceModel

    cfg = make_config(
        {**TINY, "optim.lr_background": 7e-3, "optim.lr_mlp": 3e-3, "optim.weight_decay": 0.05}
    )
    model = SurfaceModel.from_config(cfg)
    groups = rt.make_optimizer(model, cfg).param_groups
    ids = [id(p) for g in groups for p in g["params"]]
    assert sorted(ids) == sorted(id(p) for p in model.parameters())  # each one, once
    bg = {id(p) for p in model.background.parameters()}
    (g_bg,) = [g for g in groups if {id(p) for p in g["params"]} == bg]
    # the sky model learns at its own rate and is not decayed towards zero (black sky)
    assert g_bg["lr"] == g_bg["base_lr"] == 7e-3 and g_bg["weight_decay"] == 0.0
    (g_mlp,) = [g for g in groups if g["lr"] == 3e-3]
    assert g_mlp["weight_decay"] == 0.05 and not bg & {id(p) for p in g_mlp["params"]}


def test_a_bug_in_the_evaluation_propagates_and_no_surface_is_diverged(
    tiny_sphere, tmp_path, monkeypatch
):
    # only "no surface to extract" is a diverged run; any other error after training is a bug
    # that must show (the runner records it as failed, with its traceback)
    from eval import run_figures

    def broken(*args, **kwargs):
        raise RuntimeError("a bug in the evaluation")

    cfg = make_config({**TINY, "train.steps": 2, "eval.render_test_views": False})
    monkeypatch.setattr(run_figures, "geometry_figures", broken)
    with pytest.raises(RuntimeError, match="a bug in the evaluation"):
        train(cfg, tiny_sphere, tmp_path / "bug", progress=False)
    monkeypatch.undo()
    from recon.extract import NoSurface

    def no_surface(*args, **kwargs):
        raise NoSurface("the SDF has no zero crossing in the box (range 0.1..0.9)")

    monkeypatch.setattr(rt, "extract_mesh", no_surface)
    res = train(cfg, tiny_sphere, tmp_path / "flat", progress=False)
    assert res.status == "diverged" and res.reason.startswith("mesh extraction failed: the SDF")


def test_one_training_view_is_refused_before_training(tmp_path):
    """A single view fixes no depth: the run stops with a one-line reason (exit 2 at the
    command line, a recorded failure in a matrix) instead of training."""
    import synthetic
    from recon.config import make_config
    from recon.train import train

    ds = synthetic.render(
        synthetic.load_scene(
            "sphere",
            {
                "image.width": 16,
                "image.height": 16,
                "cameras.views": 1,
                "cameras.test_views": 1,
                "gt.mesh_resolution": 32,
            },  # fmt: skip
        )
    )
    with pytest.raises(ValueError, match="at least 2"):
        train(make_config({}), ds, tmp_path / "run", progress=False)
    assert not (tmp_path / "run" / "metrics.json").exists()
