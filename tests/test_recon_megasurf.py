"""MegaSurf's training side: L_prop, L_nocc, the interlevel loss, the proposal cascade, the two
stages of step_state, the prior's rays, the config rules and a short MS run end to end."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from test_recon_train import TINY
from torch import nn

import kernels
import recon.prior.patchmatch as pm
import recon.train as rt
from recon.config import VARIANTS, ConfigError, make_config
from recon.fields import Frame
from recon.losses import interlevel_loss, nocc_loss, prop_loss
from recon.model import SurfaceModel
from recon.proposal import edges_of, proposal_samples
from recon.rays import RayBank
from recon.schedule import step_state
from schema import identity_dict

MS = {"prior.enabled": True, "sampling.mode": "proposal"}


def test_prop_loss_hand_computed():
    t = torch.tensor([[1.0, 2.0, 3.0], [1.0, 2.0, 3.0]])
    w = torch.tensor([[0.2, 0.7, 0.1], [0.5, 0.0, 0.5]])
    # ray 0: window (1.5, 2.5) holds 0.7 -> 0.3; ray 1: window (2.5, 3.5) holds 0.5 -> 0.5
    got = prop_loss(t, w, torch.tensor([2.0, 3.0]), 0.5)
    assert got.item() == pytest.approx((0.3 + 0.5) / 2)
    assert prop_loss(t[:0], w[:0], torch.zeros(0), 0.5).item() == 0.0


def test_nocc_loss_hand_computed():
    t = torch.tensor([[1.0, 3.0]])
    w = torch.tensor([[0.5, 0.5]])
    c = torch.tensor([[[0.2, 0.4, 0.6], [1.0, 1.0, 1.0]]])
    assert nocc_loss(t, w, c, torch.tensor([2.5]), 0.1).item() == pytest.approx(0.6)
    # the buffer: a sample inside (t_prior - eps, ...) is not in front of the prior
    assert nocc_loss(t, w, c, torch.tensor([1.05]), 0.1).item() == 0.0
    # gradient flows to the weights and the colours of the front samples only
    w = w.clone().requires_grad_(True)
    nocc_loss(t, w, c, torch.tensor([2.5]), 0.1).backward()
    assert w.grad[0, 1].item() == 0.0 and w.grad[0, 0].item() == pytest.approx(1.2)


def test_interlevel_loss_hand_computed_and_zero_when_bounded():
    fine_t = torch.tensor([[0.0, 1.0]])
    coarse_t = torch.tensor([[0.0, 2.0]])
    got = interlevel_loss(fine_t, torch.tensor([[1.0]]), coarse_t, torch.tensor([[0.5]]))
    assert got.item() == pytest.approx(0.25)
    # coarse mass covering the fine mass: no loss; fine mass where the coarse has none: loss
    t = torch.tensor([[0.0, 1.0, 2.0, 3.0]])
    w = torch.tensor([[0.1, 0.6, 0.3]])
    assert interlevel_loss(t, w, t, w).item() == pytest.approx(0.0, abs=1e-9)
    empty = torch.tensor([[0.0, 0.0, 1.0]])
    assert interlevel_loss(t, w, t, empty).item() == pytest.approx(0.1 + 0.6, rel=1e-5)
    # the bound is the outer measure: a fine interval straddling two coarse ones gets both
    fine = torch.tensor([[0.5, 1.5]])
    bound = torch.tensor([[0.2, 0.3, 0.0]])
    assert interlevel_loss(fine, torch.tensor([[0.5]]), t, bound).item() == pytest.approx(0.0)


class _Slab(nn.Module):
    """A density that is 50 inside the slab |z| < 0.05 and 0 elsewhere."""

    def forward(self, x):
        return 50.0 * (x[:, 2].abs() < 0.05).float()


def test_proposal_cascade_draws_samples_at_the_density():
    r = 16
    origins = torch.tensor([[0.0, 0.0, -1.0]]).expand(r, 3)
    dirs = torch.tensor([[0.0, 0.0, 1.0]]).expand(r, 3)
    near, far = torch.zeros(r), torch.full((r,), 2.0)
    gen = torch.Generator().manual_seed(0)
    levels = proposal_samples(
        nn.ModuleList([_Slab(), _Slab()]), origins, dirs, near, far, (64, 16), 8, gen
    )
    assert [lv.t.shape[1] for lv in levels] == [64, 16]
    for lv in levels:
        assert (lv.t[:, 1:] >= lv.t[:, :-1]).all()
        assert lv.edges.shape[1] == lv.t.shape[1] + 1
    # level 0's stratified sections cross the whole slab: the ray is opaque
    assert torch.allclose(levels[0].weights.sum(-1), torch.ones(r), atol=0.02)
    # level 1's samples lie inside the slab, their sections cover most of it
    assert (levels[1].weights.sum(-1) > 0.85).all()
    final = levels[-1].next_t
    assert final.shape == (r, 8)
    assert ((final - 1.0).abs() < 0.06).float().mean() > 0.95  # the slab is at t = 1 +- 0.05
    assert torch.equal(edges_of(final, far)[:, -1], far)


def test_stage_switches_at_stage1_steps_and_only_with_the_prior():
    cfg = make_config({**MS, "prior.stage1_steps": 10})
    assert [step_state(cfg, s).stage for s in (0, 9, 10, 500)] == [1, 1, 2, 2]
    assert {step_state(make_config(), s).stage for s in (0, 10, 5000)} == {1}
    # the stage changes nothing else of the schedule
    for s in (0, 9, 10, 400):
        a, b = step_state(cfg, s), step_state(make_config(MS), s)
        assert (a.active_levels, a.eps, a.curvature_weight, a.lr_scale) == (
            b.active_levels,
            b.eps,
            b.curvature_weight,
            b.lr_scale,
        )


def test_config_rules_and_the_neutral_prior_section():
    with pytest.raises(ConfigError, match="sampling.mode=proposal"):
        make_config({"prior.enabled": True})
    with pytest.raises(ConfigError, match="proposal_samples"):
        make_config({**MS, "prior.proposal_samples": [1]})
    # the default prior section is left out of run identities: NG+P's ids did not change
    assert "prior" not in identity_dict(make_config())
    assert identity_dict(make_config(MS))["prior"]["enabled"] is True
    for name in ("MS", "MS-frozen", "MS-nocc"):
        make_config(VARIANTS[name])


def test_ray_bank_carries_the_prior_in_the_mlp_frame(tiny_sphere):
    frame = Frame.from_bbox(tiny_sphere.bbox, 0.05)
    h, w = tiny_sphere.hw
    v0 = tiny_sphere.train_ids[0]
    depth = np.full((h, w), np.nan, np.float32)
    depth[h // 2, w // 2] = 2.5
    bank = RayBank.from_dataset(tiny_sphere, [v0], frame, "cpu", {v0: depth})
    plain = RayBank.from_dataset(tiny_sphere, [v0], frame, "cpu")
    assert len(bank) == len(plain) and bank.rays.prior_t.shape == (len(bank),)
    finite = torch.isfinite(bank.rays.prior_t)
    assert finite.sum() == 1
    assert bank.rays.prior_t[finite].item() == pytest.approx(2.5 / frame.scale)
    batch = bank.sample(32, torch.Generator().manual_seed(0))
    assert batch.prior_t.shape == (32,)


def test_optimizer_has_a_proposal_group():
    cfg = make_config({**TINY, **MS, "prior.lr_proposal": 3e-3})
    model = SurfaceModel.from_config(cfg)
    groups = rt.make_optimizer(model, cfg).param_groups
    ids = [id(p) for g in groups for p in g["params"]]
    assert sorted(ids) == sorted(id(p) for p in model.parameters())
    props = {id(p) for p in model.sampler.networks.parameters()}
    (g,) = [g for g in groups if {id(p) for p in g["params"]} == props]
    assert g["lr"] == 3e-3 and g["weight_decay"] == 0.0


def _exact_prior(ds, view_every=1, min_consistent=0):
    """The prior a perfect MVS would give: the exact depth on every foreground pixel."""
    from recon.prior.mvs import MVSPrior

    views = list(ds.train_ids)[::view_every]
    depth = ds.depth[views].astype(np.float32)
    mask = np.isfinite(depth)
    nan3 = np.full(depth.shape + (3,), np.nan, np.float32)
    return MVSPrior(views, depth, nan3, np.zeros_like(depth), mask, 0.01), 1.5


def _empty_prior(ds, view_every=1, min_consistent=0):
    prior, s = _exact_prior(ds)
    prior.mask[:] = False
    return prior, s


def test_training_with_an_exact_prior_uses_it(tiny_sphere, tmp_path, monkeypatch):
    over = {**TINY, **MS, "train.steps": 4, "prior.stage1_steps": 2, "train.log_every": 1}
    over.update({"prior.proposal_samples": [16, 8], "eval.render_test_views": False})
    logs = {}
    for name, fake in (("exact", _exact_prior), ("empty", _empty_prior)):
        monkeypatch.setattr(rt, "load_or_build_prior", lambda ds, fake=fake, **kw: fake(ds))
        res = rt.train(make_config(over), tiny_sphere, tmp_path / name, progress=False)
        assert res.status == "ok", res.reason
        assert res.metrics["cost"]["prior_s"] == 1.5  # the build time the cache recorded
        logs[name] = [
            r for r in map(json.loads, res.log_path.read_text().splitlines()) if "losses" in r
        ]
    # three levels (two proposals + the geometry), each with weight mostly outside the window
    assert 1.0 < logs["exact"][0]["losses"]["prop"] <= 3.0
    # no confident pixel: no ray carries a prior, L_prop and L_nocc are exactly 0
    assert logs["empty"][0]["losses"]["prop"] == 0.0
    assert logs["empty"][-1]["losses"]["nocc"] == 0.0
    assert logs["exact"][-1]["stage"] == 2


@pytest.mark.parametrize(
    "variant",
    # the three share every path but one switch: MS in the default tier, the others slow
    [
        "MS",
        pytest.param("MS-frozen", marks=pytest.mark.slow),
        pytest.param("MS-nocc", marks=pytest.mark.slow),
    ],
)
def test_megasurf_variants_train_through_both_stages(tiny_sphere, tmp_path, monkeypatch, variant):
    monkeypatch.setenv("SURFBENCH_CACHE", str(tmp_path / "cache"))
    over = {**TINY, **VARIANTS[variant], "train.steps": 4, "prior.stage1_steps": 2}
    over.update({"prior.proposal_samples": [16, 8], "eval.render_test_views": False})
    res = rt.train(make_config(over), tiny_sphere, tmp_path / "run", progress=False)
    assert res.status == "ok", res.reason
    log = [r for r in map(json.loads, res.log_path.read_text().splitlines()) if "losses" in r]
    assert [r["stage"] for r in log] == [1, 2, 2]  # steps 0, 2, 3 (log_every 2 and the last)
    assert set(log[0]["losses"]) == {"prop", "eikonal", "curvature", "total"}
    assert log[0]["psnr"] is None
    stage2 = set(log[-1]["losses"])
    assert ("nocc" in stage2) == (variant != "MS-nocc")
    assert ("interlevel" in stage2) == (variant != "MS-frozen")
    assert res.metrics["cost"]["prior_s"] > 0
    cached = list((tmp_path / "cache" / "prior").glob("*.npz"))  # built once, cached
    assert len(cached) == 1
    from recon.prior.cache import PRIOR_VERSION

    # metrics.json says which prior: its code version and the key of the cached file
    every = make_config(over).prior.mvs_view_every  # the prior's reference views
    impl = f"compiled-{pm.KERNEL_REVISION}" if kernels.load("patchmatch") is not None else "torch"
    assert res.metrics["prior"] == {
        "version": PRIOR_VERSION, "cache_key": cached[0].stem,
        "views": len(list(tiny_sphere.train_ids)[::every]), "impl": impl,
    }  # fmt: skip
    # the build said where it was, a line per reference view, in the run folder
    lines = (tmp_path / "run" / "prior.log").read_text().splitlines()
    assert lines[0].startswith("SfM: ") and len(lines) == 1 + res.metrics["prior"]["views"]


def test_prior_cli_prints_the_figures_and_rejects_a_bad_scene(tmp_path, monkeypatch, capsys):
    from recon.prior.__main__ import main

    monkeypatch.setenv("SURFBENCH_CACHE", str(tmp_path / "cache"))
    assert main(["--scene", "no-such-scene"]) == 2
    assert main(["--scene", "sphere", "--set", "prior.mvs_pach=7"]) == 2  # a typo: did you mean
    assert "prior.mvs_patch" in capsys.readouterr().err
    assert main(["--scene", "sphere", "--set", "prior.mvs_patch=4"]) == 2  # even: no centre
    out = tmp_path / "stats.json"
    sets = ["image.width=32", "image.height=32", "cameras.views=10", "cameras.test_views=2"]
    args = ["--scene", "sphere", "--out", str(out)] + [
        a for kv in sets for a in ("--scene-set", kv)
    ]
    assert main(args) == 0
    stats = json.loads(out.read_text())
    assert stats["views"] == 5 and 0.0 <= stats["coverage"] <= 1.0  # every 2nd of 10 train views
    assert stats["parts"]["objects[0]:sphere"]["pixels"] > 0
