"""MegaSurf's MVS prior (recon/prior/): plane geometry, the NCC cost and its reference twin,
propagation from a seed, the consistency filter, SfM triangulation with known poses.

The test scene is a textured plane z = 0 seen by five cameras from above: every pixel's exact
depth is known in closed form, so the PatchMatch result is checked against it."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from data.dataset import Dataset, pixel_rays
from recon.prior import MVSConfig, mvs_prior, prior_stats, triangulate
from recon.prior.mvs import MVSPrior, consistency_filter
from recon.prior.patchmatch import (
    _ncc_cost,
    bilateral_weights,
    make_views,
    patch_offsets,
    plane_cost,
    plane_cost_plain,
    plane_depth,
    propagate_view,
    select_sources,
)
from synthetic.cameras import intrinsics, look_at

SIZE = 64


def _texture(x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
    """A band-limited texture on the plane (a few sinusoids at 6-8 px periods in the images)."""
    t = 0.5 + 0.18 * torch.sin(23.0 * x + 3.0 * y) + 0.14 * torch.sin(19.0 * y - 7.0 * x + 1.0)
    return t + 0.1 * torch.sin(31.0 * x + 29.0 * y + 2.0)


def _plane_dataset(n_views: int = 5, texture=_texture, eyes=None) -> Dataset:
    """Cameras on a ring at height 3 (plus one at the zenith; or at `eyes`) looking at the
    origin; the plane z = 0 fills every image. Exact z-depth from the ray-plane intersection."""
    if eyes is None:
        eyes = [[0.0, 0.0, 3.0]] + [
            [1.2 * math.cos(a), 1.2 * math.sin(a), 3.0]
            for a in np.linspace(0, 2 * math.pi, n_views - 1, endpoint=False)
        ]
    n_views = len(eyes)
    eye = torch.tensor(eyes, dtype=torch.float64)
    c2w = look_at(eye, torch.zeros_like(eye), up=(0.0, 1.0, 0.0))
    K = intrinsics(SIZE, SIZE, 50.0)
    images, depth = [], []
    for i in range(n_views):
        o, d = pixel_rays(K, c2w[i], SIZE, SIZE)
        t = -o[:, 2] / d[:, 2]
        p = o + t[:, None] * d
        images.append(texture(p[:, 0], p[:, 1]).reshape(SIZE, SIZE, 1).expand(-1, -1, 3))
        z_axis = c2w[i][:3, 2]
        depth.append((t[:, None] * d @ z_axis).reshape(SIZE, SIZE))
    return Dataset(
        name="plane",
        images=torch.stack(images).float().numpy(),
        K=np.repeat(K.numpy()[None], n_views, 0),
        c2w=c2w.numpy(),
        train_ids=list(range(n_views)),
        test_ids=[],
        bbox=np.array([[-1.0, -1.0, -0.2], [1.0, 1.0, 0.2]]),
        depth=torch.stack(depth).float().numpy(),
    )


@pytest.fixture(scope="module")
def plane() -> Dataset:
    return _plane_dataset()


def _cam_normal(ds: Dataset, i: int) -> torch.Tensor:
    """The plane's normal (0, 0, 1) in camera i's frame, turned to face the camera."""
    n = torch.tensor(ds.c2w[i][:3, :3].T @ np.array([0.0, 0.0, 1.0]), dtype=torch.float32)
    return -n if n[2] > 0 else n


def test_plane_depth_fronto_parallel_and_tilted():
    q0 = torch.tensor([0.0, 0.0, 1.0])
    q = torch.tensor([[0.3, -0.2, 1.0], [0.0, 0.5, 1.0]])
    # a fronto-parallel plane at z = 2: every ray meets it at z-depth 2
    d = plane_depth(q, torch.tensor(2.0), torch.tensor([0.0, 0.0, -1.0]), q0)
    assert torch.allclose(d, torch.tensor([2.0, 2.0]))
    # the plane y + z = 2 (normal (0, -1, -1)/sqrt2) through (0, 0, 2): t (q_y + 1) = 2
    n = torch.tensor([0.0, -1.0, -1.0]) / math.sqrt(2.0)
    d = plane_depth(q, torch.tensor(2.0), n, q0)
    assert torch.allclose(d, torch.tensor([2.0 / 0.8, 2.0 / 1.5]))
    # a ray parallel to the plane has no intersection
    assert torch.isnan(plane_depth(torch.tensor([0.0, -1.0, 1.0]), torch.tensor(2.0), n, q0))


def test_patch_offsets_are_dilated_and_centred():
    off = patch_offsets(MVSConfig(patch=3, dilation=2))
    assert sorted(map(tuple, off.tolist())) == sorted(
        (du, dv) for du in (-2, 0, 2) for dv in (-2, 0, 2)
    )


@pytest.mark.parametrize("sigma_color", [0.0, 0.2])
def test_cost_is_lowest_at_the_exact_plane_and_matches_the_plain_twin(plane, sigma_color):
    cfg = MVSConfig(best_k=2, sigma_color=sigma_color)
    views = make_views(plane.images, plane.K, plane.c2w)
    ref, srcs = views[0], views[1:]
    uv = torch.tensor([[32, 32], [20, 40], [45, 25]])
    d = torch.tensor(plane.depth[0][uv[:, 1], uv[:, 0]])
    n = _cam_normal(plane, 0).expand(3, 3)
    exact = plane_cost(ref, srcs, uv, d, n, cfg)
    assert (exact < 0.05).all(), exact
    for off in (-0.15, 0.15):  # about 2 px of parallax in the side views
        assert (plane_cost(ref, srcs, uv, d + off, n, cfg) > exact + 0.1).all()
    for k in range(3):
        for dd in (0.0, 0.07):
            plain = plane_cost_plain(
                ref, srcs, int(uv[k, 0]), int(uv[k, 1]), float(d[k] + dd), n[k].double(), cfg
            )
            batched = plane_cost(ref, srcs, uv[k : k + 1], d[k : k + 1] + dd, n[k : k + 1], cfg)
            assert batched.item() == pytest.approx(plain, abs=1e-4)


def test_bilateral_weights_by_hand():
    cfg = MVSConfig(patch=3, dilation=1, sigma_color=0.1)  # sigma_spatial = the radius, 1 px
    off = patch_offsets(cfg)
    assert bilateral_weights(torch.zeros(1, 9), off, MVSConfig()) is None  # plain NCC
    # a uniform patch: the spatial term alone, exp(-r^2 / 2)
    w = bilateral_weights(torch.full((1, 9), 0.3), off, cfg)[0]
    r2 = (off**2).sum(-1).double()
    assert torch.allclose(w.double(), torch.exp(-r2 / 2) / torch.exp(-r2 / 2).sum(), atol=1e-6)
    # a sample 0.1 brighter than the centre loses a further factor exp(-1/2)
    vals = torch.full((1, 9), 0.3)
    vals[0, 0] = 0.4  # a corner, r^2 = 2
    w = bilateral_weights(vals, off, cfg)[0]
    assert (w[0] / w[2]).item() == pytest.approx(math.exp(-0.5), rel=1e-5)


def test_bilateral_ncc_ignores_texture_across_an_edge():
    """A flat (sky) centre beside a checker half: plain NCC sees the checker and matches it,
    the bilateral weights leave the flat half alone, whose variance is below min_texture."""
    cfg = MVSConfig(patch=5, dilation=1, sigma_color=0.1)
    off = patch_offsets(cfg)
    a = torch.where(off[:, 0] > 0, ((off[:, 1] % 2) == 0).float(), torch.tensor(0.5))[None]
    b = a.clone()  # the same patch in the source: a perfect match for plain NCC
    ok = torch.ones(1, dtype=torch.bool)
    assert _ncc_cost(a, b, ok, cfg.min_texture).item() == pytest.approx(0.0, abs=1e-6)
    w = bilateral_weights(a, off, cfg)
    assert _ncc_cost(a, b, ok, cfg.min_texture, w, cfg.min_weighted_var).item() == 1.0  # flat here
    # a textured centre keeps its texture: the weights pick the checker's own samples
    a2 = ((off[:, 0] + off[:, 1]) % 2 == 0).float()[None] * 0.3 + 0.2 * (off[:, 0] >= 0)[None]
    w2 = bilateral_weights(a2, off, cfg)
    assert _ncc_cost(a2, a2, ok, cfg.min_texture, w2, cfg.min_weighted_var).item() == pytest.approx(
        0.0, abs=1e-6
    )


def test_flat_patches_and_nan_hypotheses():
    ds = _plane_dataset()
    ds.images[:] = 0.5  # no texture at all
    views = make_views(ds.images, ds.K, ds.c2w)
    uv = torch.tensor([[32, 32], [10, 10]])
    d = torch.tensor([3.0, float("nan")])
    c = plane_cost(views[0], views[1:], uv, d, _cam_normal(ds, 0).expand(2, 3), MVSConfig())
    assert c[0].item() == pytest.approx(1.0)  # NCC undefined: neutral cost
    assert math.isinf(c[1].item())


def test_select_sources_by_angle():
    centres = np.array([[3.0, 0, 0], [0, 3.0, 0], [3.0, 0.2, 0], [3.0, 1.5, 0], [-3.0, 0, 0]])
    cfg = MVSConfig(sources=2, min_angle_deg=1.0, max_angle_deg=60.0)
    # view 2 is 3.8 deg away, view 3 26.6 deg, view 1 90 deg (too far), view 4 180 deg
    assert select_sources(centres, 0, [0, 1, 2, 3, 4], np.zeros(3), cfg) == [2, 3]
    cfg = MVSConfig(sources=2, min_angle_deg=5.0, max_angle_deg=60.0)
    assert select_sources(centres, 0, [0, 1, 2, 3, 4], np.zeros(3), cfg) == [3]


def test_propagation_from_one_seed_recovers_the_plane(plane):
    cfg = MVSConfig(best_k=2, seed_max_cost=0.2)
    views = make_views(plane.images, plane.K, plane.c2w)
    seed = torch.tensor([[0.05, -0.03, 0.0]])  # one SfM point on the plane
    acc = 0.02
    vd = propagate_view(views[0], views[1:], seed, acc, cfg)
    assert vd.seeds == 1 and vd.rounds > 3
    inner = np.zeros_like(vd.mask)
    inner[6:-6, 6:-6] = True  # the border's patches leave the source images
    assert vd.mask[inner].mean() > 0.9
    err = np.abs(vd.depth - plane.depth[0])[vd.mask]
    assert np.median(err) < 0.25 * acc and err.max() < 3 * acc
    # the normals are the plane's (world +z) up to the perturbation noise
    assert np.median(vd.normal[vd.mask][:, 2]) > 0.98


def test_the_uniqueness_test_stops_growth_where_depth_is_ambiguous(plane):
    """Stripes along the baseline (world x, as the cameras are displaced along x only) look
    the same at every depth: growth accepts arbitrary planes, unless the uniqueness test is on.
    On the textured plane, the test keeps the coverage."""
    eyes = [[0.0, 0.0, 3.0], [0.6, 0.0, 3.0], [-0.6, 0.0, 3.0], [1.2, 0.0, 3.0], [-1.2, 0.0, 3.0]]
    stripes = _plane_dataset(texture=lambda x, y: 0.5 + 0.3 * torch.sin(23.0 * y), eyes=eyes)
    seed, acc = torch.tensor([[0.05, -0.03, 0.0]]), 0.02
    cover = {}
    for name, ds in (("stripes", stripes), ("textured", plane)):
        views = make_views(ds.images, ds.K, ds.c2w)
        for rng in (0.0, 4.0):
            cfg = MVSConfig(best_k=2, seed_max_cost=0.2, distinct_range=rng)
            vd = propagate_view(views[0], views[1:], seed, acc, cfg)
            cover[name, rng] = vd.mask.mean()
    assert cover["stripes", 0.0] > 0.5 and cover["stripes", 4.0] < 0.05
    assert cover["textured", 4.0] > 0.8


def test_a_seed_off_the_surface_is_rejected(plane):
    views = make_views(plane.images, plane.K, plane.c2w)
    vd = propagate_view(views[0], views[1:], torch.tensor([[0.05, -0.03, 0.4]]), 0.02, MVSConfig())
    assert vd.seeds == 0 and not vd.mask.any()


def test_mvs_prior_stats_and_consistency(plane):
    seeds = np.array([[0.05, -0.03, 0.0], [-0.2, 0.1, 0.0]])
    prior = mvs_prior(plane, seeds, MVSConfig(best_k=2), views=[0, 1, 2])
    assert prior.info["seeds"] == [2, 2, 2]
    stats = prior_stats(prior, plane, taus=(0.01,))
    assert stats["coverage"] > 0.7 and stats["within_0.01"] > 0.8
    # every pixel agrees with another view where one sees it: the filter keeps most
    before = prior.mask.sum(axis=(1, 2))
    consistency_filter(prior, plane, min_views=1)
    kept = prior.mask.sum(axis=(1, 2))
    assert (kept > 0.8 * before).all(), (kept, before)  # view 0's border: seen by no other
    # view 2's depth pushed 0.1 deeper: its pixels lose every partner, the others keep one
    prior.depth[2] += 0.1
    consistency_filter(prior, plane, min_views=1)
    after = prior.mask.sum(axis=(1, 2))
    assert after[2] == 0 and np.isnan(prior.depth[2]).all()
    assert (after[:2] > 0.9 * kept[:2]).all(), (after, kept)
    assert prior.info["dropped_inconsistent"] >= kept[2]


def test_ray_depth_is_z_depth_over_the_cosine(plane):
    prior = MVSPrior(
        views=[1],
        depth=plane.depth[1:2].copy(),
        normal=np.zeros((1, SIZE, SIZE, 3), np.float32),
        cost=np.zeros((1, SIZE, SIZE), np.float32),
        mask=np.ones((1, SIZE, SIZE), bool),
        accuracy=0.01,
    )
    o, d = pixel_rays(torch.tensor(plane.K[1]), torch.tensor(plane.c2w[1]), SIZE, SIZE)
    t = (-o[:, 2] / d[:, 2]).reshape(SIZE, SIZE).numpy()
    assert np.allclose(prior.ray_depth(plane)[0], t, rtol=1e-5)


def test_triangulated_points_lie_on_the_plane(plane):
    sparse = triangulate(plane, upsample=2)
    assert len(sparse) >= 20
    good = sparse.filtered(min_track=3, max_error_px=1.0)
    assert len(good) >= 10
    assert np.median(np.abs(good.xyz[:, 2])) < 0.02
    again = triangulate(plane, upsample=2)  # seeded and single-threaded: the same points
    assert np.array_equal(again.xyz, sparse.xyz)
    with pytest.raises(ValueError, match="two views"):
        triangulate(plane, views=[0])


def test_a_runs_mvs_settings_and_the_cache_key():
    from recon.config import make_config
    from recon.prior import mvs_config
    from recon.prior.cache import prior_key
    from schema import neutral_values

    over = {"prior.mvs_patch": 7, "prior.mvs_dilation": 1, "prior.mvs_sigma_color": 0.2}
    over["prior.mvs_distinct_range"] = 4.0
    over["prior.mvs_method"] = "full"
    m = mvs_config(make_config(over).prior)
    assert (m.patch, m.dilation, m.sigma_color, m.distinct_range) == (7, 1, 0.2, 4.0)
    assert m.method == "full"
    assert mvs_config(make_config().prior) == MVSConfig()  # the two sets of defaults agree
    # fields added after priors were cached default to their neutral value, which the key
    # leaves out (so those priors stay valid); any other value is a different prior
    ds = _plane_dataset(3)
    base = prior_key(ds, MVSConfig(), [0, 1])
    neutral_fields = neutral_values(MVSConfig)
    assert len(neutral_fields) == 10 and "patch" not in neutral_fields
    for field, neutral in neutral_fields.items():
        assert getattr(MVSConfig(), field) == neutral
        other = MVSConfig(**{field: "full" if isinstance(neutral, str) else neutral * 2 + 1})
        assert prior_key(ds, other, [0, 1]) != base
    assert prior_key(ds, MVSConfig(patch=7), [0, 1]) != base
    assert prior_key(ds, MVSConfig(), [0, 2]) != base


# --- the heavy PatchMatch baseline (recon/prior/fullpm.py) ---


def test_checkerboard_regions_lie_on_the_other_colour():
    from recon.prior.fullpm import checkerboard_regions

    reg = checkerboard_regions(11)
    assert reg.shape == (8, 11, 2)
    assert ((reg.abs().sum(-1) % 2) == 1).all()  # red pixels sample black ones, and back
    # the V-shapes open up, right, down, left within 4 px; the strips reach 3..23 px on an axis
    for r, (du, dv) in enumerate([(0, -1), (1, 0), (0, 1), (-1, 0)]):
        along = reg[r, :, 0] * du + reg[r, :, 1] * dv
        assert (along >= 1).all() and reg[r].abs().max() <= 4
        strip = reg[4 + r]
        assert (strip[:, 0] * dv - strip[:, 1] * du == 0).all()  # on the axis
        assert sorted((strip[:, 0] * du + strip[:, 1] * dv).tolist()) == list(range(3, 24, 2))


def test_depth_range_of_the_bbox_by_hand(plane):
    from recon.prior.fullpm import depth_range

    views = make_views(plane.images, plane.K, plane.c2w)
    # the zenith camera at z = 3 looks down: the box's faces z = +-0.2 at depths 2.8 and 3.2
    near, far = depth_range(views[0], plane.bbox)
    assert near == pytest.approx(2.8) and far == pytest.approx(3.2)
    with pytest.raises(ValueError, match="behind the camera"):
        depth_range(views[0], np.array([[-1.0, -1.0, 3.5], [1.0, 1.0, 4.0]]))


def test_full_patchmatch_recovers_the_plane_from_a_random_start(plane):
    """No SfM point: every pixel starts from a random plane, and the sweeps find z = 0."""
    from recon.prior.fullpm import full_patchmatch_view

    views = make_views(plane.images, plane.K, plane.c2w)
    inner = np.zeros((SIZE, SIZE), bool)
    inner[6:-6, 6:-6] = True
    acc = 0.02
    vd = full_patchmatch_view(views[0], views[1:], plane.bbox, MVSConfig(best_k=2, sweeps=4))
    assert vd.seeds == 0 and vd.rounds == 4
    assert vd.mask[inner].mean() > 0.95
    err = np.abs(vd.depth - plane.depth[0])[vd.mask & inner]
    assert np.median(err) < 0.25 * acc and (err < acc).mean() > 0.95
    assert np.median(vd.normal[vd.mask][:, 2]) > 0.98
    # without a sweep the random start is what it is: far from the plane
    vd0 = full_patchmatch_view(views[0], views[1:], plane.bbox, MVSConfig(best_k=2, sweeps=0))
    err0 = np.abs(vd0.depth - plane.depth[0])[vd0.mask & inner]
    assert err0.size == 0 or (err0 < acc).mean() < 0.5


def test_a_sweep_never_raises_a_pixels_cost(plane):
    """Sweep 2 starts from sweep 1's state with the same random stream, and a plane is only
    ever replaced by a cheaper one: pixel by pixel, the cost after two sweeps is no higher."""
    from recon.prior.fullpm import full_patchmatch_view

    views = make_views(plane.images, plane.K, plane.c2w)
    one = full_patchmatch_view(views[0], views[1:], plane.bbox, MVSConfig(best_k=2, sweeps=1))
    two = full_patchmatch_view(views[0], views[1:], plane.bbox, MVSConfig(best_k=2, sweeps=2))
    assert (two.mask | ~one.mask).all()
    assert (two.cost[one.mask] <= one.cost[one.mask] + 1e-6).all()
    assert two.cost[one.mask].mean() < one.cost[one.mask].mean()


def test_mvs_prior_dispatches_on_the_method(plane):
    cfg = MVSConfig(best_k=2, method="full", sweeps=3)
    prior = mvs_prior(plane, np.zeros((0, 3)), cfg, views=[0, 1])
    assert prior.info["seeds"] == [0, 0] and prior.info["rounds"] == [3, 3]
    stats = prior_stats(prior, plane, taus=(0.01,))
    assert stats["coverage"] > 0.8 and stats["within_0.01"] > 0.8
    with pytest.raises(ValueError, match="'light' or 'full'"):
        mvs_prior(plane, np.zeros((0, 3)), MVSConfig(method="heavy"), views=[0])


def test_prior_points_are_the_confident_pixels_on_the_plane(plane):
    from recon.prior.mvs import prior_points

    prior = MVSPrior(
        views=[0, 2],
        depth=plane.depth[[0, 2]].copy(),
        normal=np.zeros((2, SIZE, SIZE, 3), np.float32),
        cost=np.zeros((2, SIZE, SIZE), np.float32),
        mask=np.zeros((2, SIZE, SIZE), bool),
        accuracy=0.01,
    )
    prior.mask[0, 10:20, 5:8] = True
    prior.mask[1, 30, 30] = True
    pts = prior_points(prior, plane)
    assert pts.shape == (31, 3)
    assert np.abs(pts[:, 2]).max() < 1e-4  # the exact depth unprojects onto z = 0


def test_max_tries_caps_how_often_a_candidate_is_evaluated(plane, monkeypatch):
    """A candidate that fails is tried again when the frontier passes it with new planes; with
    max_tries = 1 the growth evaluates far fewer hypotheses and stalls on the plane."""
    import recon.prior.patchmatch as pm

    views = make_views(plane.images, plane.K, plane.c2w)
    seed = torch.tensor([[0.05, -0.03, 0.0]])
    real, count = pm.plane_cost, {"n": 0}

    def counted(ref, srcs, uv, *args, **kwargs):
        count["n"] += uv.shape[0]
        return real(ref, srcs, uv, *args, **kwargs)

    def counted_round(real_round):  # the compiled rounds count what they evaluate
        def wrapper(*args):
            out = real_round(*args)
            count["n"] += int(out[4].sum())
            return out

        return wrapper

    monkeypatch.setattr(pm, "plane_cost", counted)
    monkeypatch.setattr(pm, "grow_round", counted_round(pm.grow_round))
    monkeypatch.setattr(pm, "sweep_round", counted_round(pm.sweep_round))
    seen = {}
    for tries in (0, 1, 2):
        count["n"] = 0
        cfg = MVSConfig(best_k=2, seed_max_cost=0.2, max_tries=tries)
        vd = propagate_view(views[0], views[1:], seed, 0.02, cfg)
        seen[tries] = (count["n"], vd.mask.mean())
    assert seen[1][0] < 0.5 * seen[0][0] and seen[1][1] < 0.6
    assert seen[2][1] > 0.9 and seen[2][0] <= seen[0][0]


def _pin_dataset() -> Dataset:
    """Three 8x8 views of fixed bytes: a prior key depends on nothing random."""
    n = 3
    images = (np.arange(n * 8 * 8 * 3) % 251 / 250.0).astype(np.float32).reshape(n, 8, 8, 3)
    c2w = np.repeat(np.eye(4)[None], n, 0)
    c2w[:, 0, 3] = [0.0, 0.5, 1.0]
    return Dataset(
        name="pin", images=images, K=np.repeat(np.diag([10.0, 10.0, 1.0])[None], n, 0),
        c2w=c2w, train_ids=[0, 1, 2], test_ids=[], bbox=np.array([[-1.0, -1, -1], [1, 1, 1]]),
    )  # fmt: skip


@pytest.mark.parametrize(
    ("cfg", "key"),
    [
        (MVSConfig(), "e3b3eb23ee19cbe71849"),
        (MVSConfig(max_tries=0, sweeps=4, method="light"), "e3b3eb23ee19cbe71849"),  # neutral
        (MVSConfig(patch=7), "85ab88a5624b00dbfbcb"),
        (MVSConfig(sigma_color=0.1), "83dfb4f0d2447cc308af"),
        (MVSConfig(method="full"), "388397929b15b971f87e"),
        (MVSConfig(distinct_range=2.0, dilation=1), "50fea0748828ef3b98ce"),
    ],
)
def test_the_prior_cache_key_is_the_one_priors_were_cached_under(cfg, key, monkeypatch):
    # computed by the key code before the neutral values moved into MVSConfig's annotations,
    # and before the compiled cost (which joins the key where it runs)
    import kernels
    from recon.prior.cache import prior_key

    monkeypatch.setattr(kernels, "_loaded", {})
    monkeypatch.setattr(kernels, "_failed", {"reason": "off"})

    assert prior_key(_pin_dataset(), cfg, [0, 2]) == key
