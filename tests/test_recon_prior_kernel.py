"""The compiled PatchMatch cost (kernels/patchmatch.cpp) against its twins: the batched torch
cost (recon.prior.patchmatch.torch_plane_cost) and the loop reference (plane_cost_plain)."""

from __future__ import annotations

import os

import numpy as np
import pytest
import torch
from test_recon_prior import _cam_normal, _plane_dataset

import kernels
from recon.prior import patchmatch as pm
from recon.prior.cache import prior_key
from recon.prior.mvs import mvs_prior
from recon.prior.patchmatch import MVSConfig, make_views

pytestmark = pytest.mark.skipif(
    os.environ.get("SURFBENCH_KERNELS", "on").lower() in ("off", "0", "no"),
    reason="SURFBENCH_KERNELS=off",
)


@pytest.fixture(scope="module")
def plane():
    return _plane_dataset()


def hypotheses(ds, views, n=3000, seed=0):
    """Pixels everywhere (borders included), depths around the true ones and beyond, normals
    from the exact one to grazing ones, and some nan hypotheses."""
    gen = torch.Generator().manual_seed(seed)
    ref = views[0]
    h, w = ref.hw
    uv = torch.stack(
        [torch.randint(0, w, (n,), generator=gen), torch.randint(0, h, (n,), generator=gen)], -1
    )
    exact = torch.tensor(ds.depth[0][uv[:, 1], uv[:, 0]])
    depth = exact * (1 + 0.3 * (torch.rand(n, generator=gen) - 0.5))
    q0 = pm._rays(ref, uv)
    normal = _cam_normal(ds, 0).expand(n, 3) + torch.randn(n, 3, generator=gen) * 0.6
    normal = pm._facing(normal, q0)
    depth[:20] = float("nan")
    normal[20:40] = float("nan")
    depth[40:60] = -1.0  # behind the camera
    return uv, depth, normal


@pytest.mark.parametrize("sigma_color", [0.0, 0.2])
@pytest.mark.parametrize("patch", [5, 3])
def test_the_compiled_cost_equals_the_batched_torch_cost(plane, sigma_color, patch):
    cfg = MVSConfig(sigma_color=sigma_color, patch=patch, best_k=2)
    views = make_views(plane.images, plane.K, plane.c2w)
    ref, srcs = views[0], views[1:]
    assert pm.compiled_covers(ref, srcs, cfg)
    uv, depth, normal = hypotheses(plane, views)
    got = pm.plane_cost(ref, srcs, uv, depth, normal, cfg)
    want = pm.torch_plane_cost(ref, srcs, uv, depth, normal, cfg)
    assert torch.equal(torch.isinf(got), torch.isinf(want)) and torch.isinf(got[:40]).all()
    fin = torch.isfinite(want)
    torch.testing.assert_close(got[fin], want[fin], rtol=0, atol=2e-5)
    assert (want[fin] < 0.1).any() and (want[fin] == 2.0).any()  # matches and invalid warps
    for k in (100, 500, 900):
        plain = pm.plane_cost_plain(
            ref, srcs, int(uv[k, 0]), int(uv[k, 1]), float(depth[k]), normal[k].double(), cfg
        )
        assert got[k].item() == pytest.approx(plain, abs=1e-4)


def test_the_compiled_cost_is_the_same_at_one_and_two_threads(plane):
    views = make_views(plane.images, plane.K, plane.c2w)
    uv, depth, normal = hypotheses(plane, views)
    before = torch.get_num_threads()
    try:
        out = []
        for threads in (1, 2):
            torch.set_num_threads(threads)
            out.append(pm.plane_cost(views[0], views[1:], uv, depth, normal, MVSConfig()))
    finally:
        torch.set_num_threads(before)
    assert torch.equal(out[0], out[1])


def test_a_prior_on_the_kernel_is_the_torch_priors_within_float_rounding(plane, monkeypatch):
    """The whole light prior of one view, grown on either cost from the same seeds with the same
    random draws: the same pixels and nearly all depths the same, a near tie between two costs
    now and then going the other way (then the other plane is within the MVS accuracy)."""
    points = torch.tensor(
        [[x, y, 0.0] for x in np.linspace(-0.5, 0.5, 5) for y in np.linspace(-0.5, 0.5, 5)]
    ).numpy()
    cfg = MVSConfig()
    got = mvs_prior(plane, points, cfg, views=[0])
    monkeypatch.setattr(pm, "compiled_covers", lambda *a, **k: False)
    want = mvs_prior(plane, points, cfg, views=[0])
    assert want.mask.mean() > 0.5
    agree = (got.mask == want.mask).mean()
    assert agree > 0.995, agree
    both = got.mask & want.mask
    diff = np.abs(got.depth[both] - want.depth[both])
    assert (diff < 1e-5).mean() > 0.98 and diff.max() < got.accuracy


def test_the_prior_cache_key_and_record_name_the_compiled_cost(plane, monkeypatch):
    from recon.prior.cache import prior_record

    on = prior_key(plane, MVSConfig(), [0])
    assert prior_record(plane, MVSConfig())["impl"] == f"compiled-{pm.KERNEL_REVISION}"
    # a kernel that moves the costs by a rounding is another prior
    monkeypatch.setattr("recon.prior.cache.KERNEL_REVISION", pm.KERNEL_REVISION + 1)
    assert prior_key(plane, MVSConfig(), [0]) != on
    monkeypatch.undo()
    monkeypatch.setattr(kernels, "_loaded", {})
    monkeypatch.setattr(kernels, "_failed", {"reason": "off"})
    assert prior_key(plane, MVSConfig(), [0]) != on
    assert prior_record(plane, MVSConfig())["impl"] == "torch"
    views = make_views(plane.images, plane.K, plane.c2w)
    assert not pm.compiled_covers(views[0], views[1:], MVSConfig())


def test_views_the_kernel_does_not_cover_take_the_torch_cost(plane):
    views = make_views(plane.images, plane.K, plane.c2w)
    assert not pm.compiled_covers(views[0], [], MVSConfig())
    assert not pm.compiled_covers(views[0], views[1:], MVSConfig(patch=13))
    small = pm.View(views[1].grey[:32], views[1].K, views[1].Kinv, views[1].R, views[1].t)
    assert not pm.compiled_covers(views[0], [small, views[2]], MVSConfig())  # two image sizes


def test_the_prior_reports_each_view(plane):
    lines: list[str] = []
    points = np.array([[0.0, 0.0, 0.0], [0.2, 0.1, 0.0]])
    mvs_prior(plane, points, MVSConfig(), views=[0, 2], report=lines.append)
    assert len(lines) == 2 and lines[0].startswith("MVS prior (light): view 1/2, ")
    assert lines[1].endswith(" s/view")


def test_the_frontier_dilation_is_the_square_max_filter():
    """`_dilate` (a row pass, then a column pass) marks what one (2r + 1)^2 max filter marks."""
    import torch.nn.functional as F

    gen = torch.Generator().manual_seed(0)
    for r in (1, 2, 5):
        mask = torch.rand(37, 53, generator=gen) > 0.97
        mask[0, 0] = mask[-1, -1] = True  # the borders too
        square = F.max_pool2d(mask[None, None].float(), 2 * r + 1, 1, r)[0, 0] > 0
        assert torch.equal(pm._dilate(mask, r), square)


def _rounds(ds, cfg, monkeypatch):
    """The inputs of every growth round of view 0's light prior (grown on the twin's rounds),
    each with the generator's state before the round's draws."""
    points = np.array(
        [[x, y, 0.0] for x in np.linspace(-0.5, 0.5, 5) for y in np.linspace(-0.5, 0.5, 5)]
    )
    captured = []
    twin = pm._grow

    def spy(ref, srcs, uv, active, depth, normal, offsets, accuracy, cfg, gen):
        state = [x.clone() if isinstance(x, torch.Tensor) else x for x in (uv, active, depth)]
        captured.append((ref, srcs, *state, normal.clone(), offsets, accuracy, gen.get_state()))
        return twin(ref, srcs, uv, active, depth, normal, offsets, accuracy, cfg, gen)

    with monkeypatch.context() as m:
        m.setattr(pm, "_grow", spy)
        m.setattr(pm, "compiled_grows", lambda *a: False)
        mvs_prior(ds, points, cfg, views=[0])
    return captured


def _round(fn, args, cfg):
    *state, gen_state = args
    return fn(*state, cfg, torch.Generator().set_state(gen_state))


@pytest.mark.parametrize(
    "cfg",
    [
        MVSConfig(),
        MVSConfig(sigma_color=0.2),
        MVSConfig(refine=0, patch=3),
        MVSConfig(distinct_range=0.5, distinct_margin=0.0),
    ],
    ids=["plain", "bilateral", "no-refine", "distinct"],
)
def test_a_growth_round_on_the_kernel_is_the_twins_round(plane, cfg, monkeypatch):
    """From the same state and the same draws, the compiled round accepts the same candidates
    with the same planes as the twin's (which tests planarity for every candidate, where the
    kernel tests it only for those under the cost threshold); the costs differ by a rounding."""
    rounds = _rounds(plane, cfg, monkeypatch)
    assert len(rounds) >= 3
    ref, srcs = rounds[0][0], rounds[0][1]
    assert pm.compiled_grows(ref, srcs, cfg)
    accepted = 0
    for args in rounds:
        ok0, d0, n0, c0 = _round(pm._grow, args, cfg)
        ok1, d1, n1, c1 = _round(pm._grow_compiled, args, cfg)
        assert torch.equal(ok0, ok1)
        torch.testing.assert_close(d1[ok0], d0[ok0], rtol=1e-6, atol=1e-6)
        torch.testing.assert_close(n1[ok0], n0[ok0], rtol=1e-6, atol=1e-6)
        torch.testing.assert_close(c1[ok0], c0[ok0], rtol=0, atol=2e-5)
        accepted += int(ok0.sum())
    # the rounds accepted pixels, and rejected some (the threshold and the tests had work)
    assert accepted > 1000 and accepted < sum(a[2].shape[0] for a in rounds)


def test_a_growth_round_on_the_kernel_is_the_same_at_one_and_two_threads(plane, monkeypatch):
    cfg = MVSConfig()
    args = _rounds(plane, cfg, monkeypatch)[2]
    before = torch.get_num_threads()
    try:
        out = []
        for threads in (1, 2):
            torch.set_num_threads(threads)
            out.append(_round(pm._grow_compiled, args, cfg))
    finally:
        torch.set_num_threads(before)
    for a, b in zip(*out):
        torch.testing.assert_close(a, b, rtol=0, atol=0, equal_nan=True)


def test_the_growth_rounds_run_on_the_kernel_only_where_the_cost_does(plane, monkeypatch):
    views = make_views(plane.images, plane.K, plane.c2w)
    assert pm.compiled_grows(views[0], views[1:], MVSConfig())
    assert not pm.compiled_grows(views[0], views[1:], MVSConfig(refine=65))
    monkeypatch.setattr(kernels, "_loaded", {})
    monkeypatch.setattr(kernels, "_failed", {"reason": "off"})
    assert not pm.compiled_grows(views[0], views[1:], MVSConfig())


def test_a_growth_round_counts_the_hypotheses_it_evaluates(plane, monkeypatch):
    """A candidate under no cost threshold evaluates its active proposers and its refinements;
    one that passes it evaluates the planarity test's hypotheses beside them."""
    cfg = MVSConfig()
    ref, srcs, uv, active, depth, normal, offsets, accuracy, state = _rounds(
        plane, cfg, monkeypatch
    )[2]
    seen = []
    real = pm.grow_round
    monkeypatch.setattr(pm, "grow_round", lambda *a: seen.append(real(*a)) or seen[-1])
    ok, _, _, cost = _round(pm._grow_compiled, (ref, srcs, uv, active, depth, normal, offsets,
                                                 accuracy, state), cfg)  # fmt: skip
    evaluated = seen[0][4].long()
    h, w = ref.hw
    pix = uv[:, None, :] + offsets[None]
    inside = (pix[..., 0] >= 0) & (pix[..., 0] < w) & (pix[..., 1] >= 0) & (pix[..., 1] < h)
    proposers = (inside & active[pix[..., 1].clamp(0, h - 1), pix[..., 0].clamp(0, w - 1)]).sum(1)
    failed = ~(cost < cfg.max_cost)
    assert failed.any() and ok.any()
    assert torch.equal(evaluated[failed], proposers[failed] + cfg.refine)
    assert (evaluated[ok] > proposers[ok] + cfg.refine).all()


@pytest.mark.parametrize("cfg", [MVSConfig(), MVSConfig(sigma_color=0.2, refine=2)],
                         ids=["plain", "bilateral"])  # fmt: skip
def test_a_refinement_sweep_on_the_kernel_is_the_twins_sweep(plane, cfg, monkeypatch):
    """From the same state and draws, the compiled sweep changes the same pixels to the same
    planes as the twin's; the costs differ by a rounding."""
    points = np.array(
        [[x, y, 0.0] for x in np.linspace(-0.5, 0.5, 5) for y in np.linspace(-0.5, 0.5, 5)]
    )
    captured = []
    twin = pm._sweep

    def spy(ref, srcs, active, depth, normal, cost, step, cfg_, gen):
        state = [t.clone() for t in (active, depth, normal, cost)]
        captured.append((ref, srcs, *state, step, gen.get_state()))
        return twin(ref, srcs, active, depth, normal, cost, step, cfg_, gen)

    with monkeypatch.context() as m:
        m.setattr(pm, "_sweep", spy)
        m.setattr(pm, "compiled_grows", lambda *a: False)
        mvs_prior(plane, points, cfg, views=[0])
    assert len(captured) == cfg.refine_sweeps
    changed = 0
    for ref, srcs, active, depth, normal, cost, step, state in captured:
        out = []
        for fn in (pm._sweep, pm._sweep_compiled):
            d, n, c = depth.clone(), normal.clone(), cost.clone()
            fn(ref, srcs, active, d, n, c, step, cfg, torch.Generator().set_state(state))
            out.append((d, n, c))
        (d0, n0, c0), (d1, n1, c1) = out
        moved0, moved1 = d0 != depth, d1 != depth
        assert torch.equal(moved0 & active, moved1 & active)
        torch.testing.assert_close(d1[active], d0[active], rtol=1e-6, atol=1e-6)
        torch.testing.assert_close(n1[active], n0[active], rtol=1e-6, atol=1e-6)
        torch.testing.assert_close(c1[active], c0[active], rtol=0, atol=2e-5)
        assert not torch.isfinite(d1[~active]).any()
        changed += int((moved0 & active).sum())
    assert changed > 100  # the sweeps had work
