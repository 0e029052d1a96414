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
