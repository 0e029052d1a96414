"""Doctored priors (recon.prior.oracle) and train()'s prior_transform hook."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from test_recon_train import TINY

import recon.train as rt
from recon.config import make_config
from recon.prior.mvs import MVSPrior
from recon.prior.oracle import oracle_prior

MS = {"prior.enabled": True, "sampling.mode": "proposal"}


def _hand_prior(ds):
    """Views 0 and 1; in view 0 four confident pixels: exact + 0.01, exact + 0.05, exact - 0.015
    and one on the background; every other pixel is not confident."""
    views = [0, 1]
    gt = ds.depth[views].astype(np.float32)
    fg = np.isfinite(gt)
    vv, uu = np.nonzero(fg[0])
    (a, b, c), bg = list(zip(vv[:3], uu[:3])), tuple(np.argwhere(~fg[0])[0])
    depth = np.full(gt.shape, np.nan, np.float32)
    mask = np.zeros(gt.shape, bool)
    for (v, u), off in zip((a, b, c), (0.01, 0.05, -0.015)):
        depth[0, v, u], mask[0, v, u] = gt[0, v, u] + off, True
    depth[0][bg], mask[0][bg] = 3.0, True
    normal = np.where(mask[..., None], 1.0, np.nan).astype(np.float32)
    cost = np.where(mask, 0.1, np.nan).astype(np.float32)
    prior = MVSPrior(views, depth, normal, cost, mask, 0.01, {"seeds": [1, 1]})
    return prior, gt, fg, (a, b, c, bg)


def test_oracles_by_hand(tiny_sphere):
    prior, gt, fg, (a, b, c, bg) = _hand_prior(tiny_sphere)
    exact = oracle_prior(prior, tiny_sphere, "exact")
    assert np.array_equal(exact.mask, fg)  # every foreground pixel, the background one dropped
    np.testing.assert_array_equal(exact.depth[fg], gt[fg])
    assert np.isnan(exact.depth[~fg]).all() and exact.info["oracle"] == "exact"

    on_mvs = oracle_prior(prior, tiny_sphere, "exact_on_mvs")
    assert sorted(zip(*np.nonzero(on_mvs.mask[0]))) == sorted([a, b, c])
    assert not on_mvs.mask[1].any()
    for v, u in (a, b, c):
        assert on_mvs.depth[0, v, u] == gt[0, v, u]
        assert on_mvs.cost[0, v, u] == pytest.approx(0.1)  # kept where the mask keeps a pixel

    within = oracle_prior(prior, tiny_sphere, "mvs_within", tol=0.02)
    assert sorted(zip(*np.nonzero(within.mask[0]))) == sorted([a, c])  # b is 0.05 off
    assert within.depth[0][a] == pytest.approx(gt[0][a] + 0.01)  # the MVS depth, not the truth
    assert within.info["oracle_tol"] == 0.02
    assert oracle_prior(prior, tiny_sphere, "mvs_within", tol=0.06).mask.sum() == 3
    # the input prior is not modified
    assert prior.mask.sum() == 4 and prior.depth[0][bg] == 3.0


def test_oracle_errors(tiny_sphere):
    prior, *_ = _hand_prior(tiny_sphere)
    with pytest.raises(ValueError, match="unknown oracle 'perfect'"):
        oracle_prior(prior, tiny_sphere, "perfect")
    with pytest.raises(ValueError, match="has no exact depth"):
        oracle_prior(prior, dataclasses.replace(tiny_sphere, depth=None), "exact")


def test_prior_transform_replaces_the_prior_and_marks_the_run(tiny_sphere, tmp_path, monkeypatch):
    over = {**TINY, **MS, "train.steps": 4, "prior.stage1_steps": 2, "train.log_every": 1}
    over.update({"prior.proposal_samples": [16, 8], "eval.render_test_views": False})

    def empty(ds, **kw):  # a real prior with no confident pixel
        prior, *_ = _hand_prior(ds)
        prior.mask[:] = False
        return prior, 2.0

    monkeypatch.setattr(rt, "load_or_build_prior", empty)

    def exact(prior, ds):
        return oracle_prior(prior, ds, "exact")

    res = rt.train(make_config(over), tiny_sphere, tmp_path / "run", False, prior_transform=exact)
    assert res.status == "ok", res.reason
    log = [r for r in map(json.loads, res.log_path.read_text().splitlines()) if "losses" in r]
    assert log[0]["losses"]["prop"] > 0.0  # the empty prior alone would give exactly 0
    saved = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert saved["prior_transform"] == "exact" and saved["cost"]["prior_s"] == 2.0
    # the doctored run's checkpoint never resumes a plain run in the same folder
    with pytest.raises(ValueError, match="checkpoint"):
        rt.train(make_config(over), tiny_sphere, tmp_path / "run", progress=False)


def test_prior_transform_without_a_prior_is_an_error(tiny_sphere, tmp_path):
    with pytest.raises(ValueError, match="prior.enabled"):
        rt.train(make_config(TINY), tiny_sphere, tmp_path, False, prior_transform=lambda p, d: p)
