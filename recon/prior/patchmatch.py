"""MegaSurf's lightweight PatchMatch MVS (Sec. 3.2): depth grown out of SfM points, not swept
over every pixel from a random start.

Each pixel holds a plane hypothesis (z-depth at the pixel and a camera-frame normal). The cost of
a hypothesis is 1 - NCC between the reference patch and its plane-induced warp into each source
view, aggregated as the mean of the best k sources (occlusion). Then:

1. Seeds: the SfM points that project into the reference view, each tried with a fronto-parallel
   normal and random tilts; the best plane is kept when its cost is low.
2. Local propagation: every pixel within `window` px (MegaSurf's 11 x 11 area) of a pixel that
   became active in the previous round is a candidate. Its hypotheses are the planes of the
   active pixels around it (8 directions at 1, 3 and 5 px), extrapolated to its own ray, and
   random perturbations of the best. It becomes active when (a) its best cost is below
   `max_cost` and (b) the pixels `neighbour_px` away (MegaSurf's p_nbr, 4 of them), each choosing
   among the candidate's best hypotheses, land within `accuracy` of the candidate's plane
   (MegaSurf's planarity test). Rounds repeat until no pixel joins.
3. Output: a depth map and a mask of the high-confidence pixels (MegaSurf needs no depth
   fusion); pixels that never join are left out of the prior, for the NSR to decide.

Differences from the paper, on purpose: the propagation is done for all frontier pixels at once
(tensor code instead of MegaSurf's per-key-point sampling with its 5 x 5 exclusion mask), and a
photo-consistency threshold (condition a) is added; without it a plane grows into the sky of the
bundled scenes, where NCC is flat. The cost runs on the compiled kernel (kernels/patchmatch.cpp)
where it builds; `torch_plane_cost` is its batched torch twin and `plane_cost_plain` the
loop-over-sources reference of both, with parity tests.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Annotated

import numpy as np
import torch
import torch.nn.functional as F
from torch import Tensor

import kernels
from schema import Neutral

__all__ = [
    "MVSConfig",
    "View",
    "ViewDepth",
    "make_views",
    "select_sources",
    "patch_offsets",
    "plane_depth",
    "bilateral_weights",
    "compiled_covers",
    "plane_cost",
    "plane_cost_plain",
    "torch_plane_cost",
    "KERNEL_REVISION",
    "uses_kernel",
    "propagate_view",
    "compiled_grows",
    "grow_round",
    "sweep_round",
]

# The 8 directions at 1, 3 and 5 px from which a candidate takes its neighbours' planes.
_DIRS = [(1, 0), (-1, 0), (0, 1), (0, -1), (1, 1), (1, -1), (-1, 1), (-1, -1)]
_NBRS = [(1, 0), (-1, 0), (0, 1), (0, -1)]


@dataclass(frozen=True)
class MVSConfig:
    """Settings of the lightweight MVS (units: pixels, degrees, world units via `accuracy`).

    A field added after priors were cached is `Neutral` at the value that reproduces the prior
    from before it existed: the prior cache key leaves it out there (recon/prior/cache.py)."""

    sources: int = 6  # source views per reference view, nearest in viewing angle
    min_angle_deg: float = 5.0  # sources closer than this add no parallax
    max_angle_deg: float = 60.0  # sources farther than this see another side
    best_k: int = 3  # cost = mean of the best k source costs (a hidden source does not count)
    patch: int = 5  # samples per patch side
    dilation: int = 2  # pixels between patch samples (5 samples over 9 px)
    window: int = 5  # candidates lie within this Chebyshev radius of a new active pixel
    neighbour_px: int = 3  # distance of the planarity test's 4 neighbours
    accuracy: float = 0.01  # depth agreement, as a fraction of the bbox's largest side
    max_cost: float = 0.5  # accepted pixels: aggregated 1 - NCC below this
    seed_max_cost: float = 0.3  # accepted seeds: a stricter threshold (a seed starts a region)
    seed_tilts: int = 8  # random normals tried at each seed beside the fronto-parallel one
    refine: int = 4  # random perturbations of a candidate's best plane
    tilt_sigma: float = 0.3  # std of the normal perturbation (unit normal + sigma * N(0, I))
    min_texture: float = 2e-3  # patch variance (grey in [0, 1]) below this: NCC undefined
    # bilateral NCC (COLMAP's patch_match_stereo): sample q of a patch centred on c weighs
    # exp(-(I_q - I_c)^2 / 2 sigma_color^2 - |q - c|^2 / 2 sigma_spatial^2), I the reference
    # grey, sigma_spatial the patch radius in px; so a sky pixel beside a rod does not borrow
    # the rod's texture (the fattening of docs/findings.md, "Where the MVS prior errs"). 0 =
    # plain NCC
    sigma_color: Annotated[float, Neutral(0.0)] = 0.0
    # with bilateral weights, min_texture applies to the plain patch variance (is there texture
    # here at all?) and the weighted variance must exceed this floor (is it on this pixel's side
    # of an edge?): a sky pixel beside a rod has the first, not the second
    min_weighted_var: Annotated[float, Neutral(2e-4)] = 2e-4
    # depth-uniqueness test of growth (0 = off, as MegaSurf): a candidate joins only when its
    # plane moved by +-distinct_range x accuracy along its ray costs at least distinct_margin
    # more. A straight edge (a shadow on a constant-albedo floor) matches at any shift along
    # itself: where that is near the epipolar line the cost is flat in depth, and the plane
    # that wins is arbitrary (docs/findings.md, "textureless-planes breaks MegaSurf's premise")
    distinct_range: Annotated[float, Neutral(0.0)] = 0.0
    distinct_margin: Annotated[float, Neutral(0.05)] = 0.05
    refine_sweeps: int = 2  # after growing: sweeps over the active pixels (neighbours' planes,
    # depth perturbations within +-refine_range x accuracy, halved every sweep) that keep a
    # plane only if cheaper
    refine_range: Annotated[float, Neutral(0.5)] = 0.5
    max_rounds: int = 200
    # growth: a candidate that failed is tried again in every later round that activates a pixel
    # within its window (0 = no limit); MegaSurf evaluates a pixel about once (Sec. 3.2)
    max_tries: Annotated[int, Neutral(0)] = 0
    # the search: "light" = MegaSurf's growth from SfM points (this module); "full" = the heavy
    # PatchMatch baseline (recon/prior/fullpm.py: random start, checkerboard sweeps), which
    # uses the cost settings above and the four below
    method: Annotated[str, Neutral("light")] = "light"
    sweeps: Annotated[int, Neutral(4)] = (
        4  # full: sweeps over every pixel (MegaSurf counts four for ACMH)
    )
    strip_samples: Annotated[int, Neutral(11)] = (
        11  # full: pixels per long strip of the checkerboard sampling (3-23 px)
    )
    perturb_depth: Annotated[float, Neutral(0.05)] = (
        0.05  # full: depth perturbation x (far - near), halved every sweep
    )
    chunk: int = 16384  # hypotheses per cost evaluation (memory bound)


@dataclass(frozen=True)
class View:
    """One posed greyscale image, torch tensors on one device (camera frame: OpenCV)."""

    grey: Tensor  # [H, W]
    K: Tensor  # [3, 3]
    Kinv: Tensor  # [3, 3]
    R: Tensor  # [3, 3] camera-to-world rotation
    t: Tensor  # [3] camera centre in world units

    @property
    def hw(self) -> tuple[int, int]:
        return int(self.grey.shape[0]), int(self.grey.shape[1])


@dataclass(frozen=True)
class ViewDepth:
    """The prior of one reference view; pixels outside `mask` carry no information."""

    depth: np.ndarray  # [H, W] float32 z-depth in world units, nan outside the mask
    normal: np.ndarray  # [H, W, 3] float32 world-space unit normals, nan outside the mask
    cost: np.ndarray  # [H, W] float32 aggregated 1 - NCC, nan outside the mask
    mask: np.ndarray  # [H, W] bool: the high-confidence pixels
    seeds: int  # seeds accepted
    rounds: int  # propagation rounds until no pixel joined


def make_views(images: np.ndarray, K: np.ndarray, c2w: np.ndarray, device="cpu") -> list[View]:
    """Views from a Dataset's arrays (images [N, H, W, 3] in [0, 1])."""
    grey = np.asarray(images, dtype=np.float32) @ np.array([0.299, 0.587, 0.114], np.float32)
    out = []
    for i in range(grey.shape[0]):
        k = torch.tensor(K[i], dtype=torch.float32, device=device)
        out.append(
            View(
                grey=torch.from_numpy(grey[i]).to(device),
                K=k,
                Kinv=torch.linalg.inv(k),
                R=torch.tensor(c2w[i][:3, :3], dtype=torch.float32, device=device),
                t=torch.tensor(c2w[i][:3, 3], dtype=torch.float32, device=device),
            )
        )
    return out


def select_sources(
    centres: np.ndarray, ref: int, candidates: list[int], centre: np.ndarray, cfg: MVSConfig
) -> list[int]:
    """The `cfg.sources` candidates nearest to `ref` in viewing angle (seen from the scene
    centre), within [min_angle_deg, max_angle_deg]."""
    d = centres - centre
    d = d / np.linalg.norm(d, axis=1, keepdims=True)
    ang = np.degrees(np.arccos(np.clip(d[candidates] @ d[ref], -1.0, 1.0)))
    ok = [(a, c) for a, c in zip(ang, candidates) if c != ref and cfg.min_angle_deg <= a]
    ok = [(a, c) for a, c in ok if a <= cfg.max_angle_deg]
    return [c for _, c in sorted(ok)[: cfg.sources]]


def patch_offsets(cfg: MVSConfig, device="cpu") -> Tensor:
    """[Q, 2] integer (du, dv) offsets of the patch samples, centred on the pixel."""
    r = (cfg.patch // 2) * cfg.dilation
    s = torch.arange(-r, r + 1, cfg.dilation, device=device)
    dv, du = torch.meshgrid(s, s, indexing="ij")
    return torch.stack([du.reshape(-1), dv.reshape(-1)], dim=-1)


def _rays(view: View, uv: Tensor) -> Tensor:
    """Camera-frame rays with z = 1 through pixel centres uv [..., 2] (integer pixel indices)."""
    p = torch.cat([uv.to(view.K.dtype) + 0.5, torch.ones_like(uv[..., :1], dtype=view.K.dtype)], -1)
    return p @ view.Kinv.T


def plane_depth(q: Tensor, depth0: Tensor, normal: Tensor, q0: Tensor) -> Tensor:
    """z-depth where the rays q [..., 3] (z = 1) meet the plane through depth0 * q0 with the
    camera-frame normal `normal` (all broadcast): t = n.(d0 q0) / n.q. Non-positive or
    near-grazing intersections give nan."""
    num = (normal * q0).sum(-1) * depth0
    den = (normal * q).sum(-1)
    t = num / den
    bad = (den.abs() < 1e-6) | ~(t > 0)
    return torch.where(bad, torch.full_like(t, float("nan")), t)


def _ref_patches(view: View, uv: Tensor, offsets: Tensor) -> tuple[Tensor, Tensor]:
    """Reference grey values [P, Q] at uv [P, 2] + offsets, and the patch pixels [P, Q, 2]
    (clamped to the image)."""
    h, w = view.hw
    pix = uv[:, None, :] + offsets[None]
    pix = torch.stack([pix[..., 0].clamp(0, w - 1), pix[..., 1].clamp(0, h - 1)], dim=-1)
    return view.grey[pix[..., 1], pix[..., 0]], pix


def _warp_points(ref: View, uv: Tensor, depth: Tensor, normal: Tensor, offsets: Tensor):
    """World points [P, Q, 3] of the patch around uv [P, 2] on the planes (depth [P],
    normal [P, 3]); the reference patch values [P, Q]."""
    ref_vals, pix = _ref_patches(ref, uv, offsets)
    q = _rays(ref, pix)  # [P, Q, 3]
    q0 = _rays(ref, uv)  # [P, 3]
    t = plane_depth(q, depth[:, None], normal[:, None, :], q0[:, None, :])  # [P, Q]
    x_cam = t[..., None] * q
    return x_cam @ ref.R.T + ref.t, ref_vals


def _sample_source(src: View, x_world: Tensor) -> tuple[Tensor, Tensor]:
    """Grey values [P, Q] of src at the projections of x_world [P, Q, 3], and validity."""
    h, w = src.hw
    x = (x_world - src.t) @ src.R @ src.K.T  # row-vector form of K R^T (X - c)
    z = x[..., 2]
    uv = x[..., :2] / z[..., None].clamp_min(1e-6)  # continuous pixel coordinates
    inside = (z > 1e-6) & (uv[..., 0] >= 0) & (uv[..., 0] <= w) & (uv[..., 1] >= 0)
    inside &= uv[..., 1] <= h
    inside &= torch.isfinite(x_world).all(-1)
    g = torch.stack([uv[..., 0] / w * 2 - 1, uv[..., 1] / h * 2 - 1], dim=-1)
    g = torch.nan_to_num(g, nan=-2.0)
    vals = F.grid_sample(src.grey[None, None], g[None], align_corners=False, padding_mode="zeros")
    return vals[0, 0], inside.all(-1)


def bilateral_weights(ref_vals: Tensor, offsets: Tensor, cfg: MVSConfig) -> Tensor | None:
    """[P, Q] weights of the patch samples (see MVSConfig.sigma_color), normalised to sum 1;
    None for plain NCC. ref_vals [P, Q] grey values, offsets [Q, 2] as `patch_offsets`."""
    if cfg.sigma_color <= 0:
        return None
    centre = ref_vals[:, offsets.shape[0] // 2, None]  # the (0, 0) offset is the middle one
    sigma_s = max(1.0, (cfg.patch // 2) * cfg.dilation)
    r2 = (offsets.to(ref_vals.dtype) ** 2).sum(-1)
    logw = -((ref_vals - centre) ** 2) / (2 * cfg.sigma_color**2) - r2 / (2 * sigma_s**2)
    w = torch.exp(logw)
    return w / w.sum(-1, keepdim=True)


def _ncc_cost(
    a: Tensor,
    b: Tensor,
    valid: Tensor,
    min_texture: float,
    w: Tensor | None = None,
    min_weighted_var: float = 0.0,
) -> Tensor:
    """1 - NCC of patches a, b [P, Q] (weighted by w [P, Q] summing to 1, when given); 2 where
    invalid; 1 where either patch is flat (variance <= min_texture, and with weights also the
    weighted variance <= min_weighted_var)."""

    def mean(x: Tensor) -> Tensor:
        return x.mean(-1) if w is None else (w * x).sum(-1)

    da = a - mean(a)[..., None]
    db = b - mean(b)[..., None]
    va, vb = mean(da * da), mean(db * db)
    ncc = mean(da * db) / (va * vb).sqrt().clamp_min(1e-12)
    if w is None:
        textured = (va > min_texture) & (vb > min_texture)
    else:
        textured = (a.var(-1, unbiased=False) > min_texture) & (
            b.var(-1, unbiased=False) > min_texture
        )
        textured &= (va > min_weighted_var) & (vb > min_weighted_var)
    cost = torch.where(textured, 1.0 - ncc.clamp(-1.0, 1.0), torch.ones_like(ncc))
    return torch.where(valid, cost, torch.full_like(cost, 2.0))


def _aggregate(costs: Tensor, best_k: int) -> Tensor:
    """[S, P] source costs -> [P]: the mean of the best k."""
    k = min(best_k, costs.shape[0])
    return costs.sort(dim=0).values[:k].mean(0)


def compiled_covers(ref: View, srcs: list[View], cfg: MVSConfig) -> bool:
    """Whether `plane_cost` runs on the compiled kernel (kernels/patchmatch.cpp) for these views:
    float32 CPU views, 1 to 32 sources of one image size, patches of at most 11 x 11."""
    views = [ref, *srcs]
    if not srcs or len(srcs) > 32 or cfg.patch > 11:
        return False
    if any(v.grey.device.type != "cpu" or v.grey.dtype != torch.float32 for v in views):
        return False
    if len({s.hw for s in srcs}) != 1:
        return False
    return kernels.load("patchmatch") is not None


# The compiled cost's revision in the prior's cache key: raised whenever a change to
# kernels/patchmatch.cpp moves any cost by a float rounding (priors grown on it differ then)
KERNEL_REVISION = 4


def uses_kernel() -> bool:
    """Whether CPU priors are built on the compiled cost (the prior's cache key says so)."""
    return kernels.load("patchmatch") is not None


def _camera(v: View) -> Tensor:
    """[4, 3, 3]: K, Kinv, R and the centre (first row), the kernel's camera layout."""
    t = torch.zeros(3, 3, dtype=torch.float32)
    t[0] = v.t
    return torch.stack([v.K, v.Kinv, v.R, t]).to(torch.float32)


@lru_cache(maxsize=4)
def _packed(ref: View, srcs: tuple[View, ...]) -> tuple[Tensor, Tensor, Tensor]:
    """The kernel's inputs of one reference view and its sources, built once per pair (the
    cache holds the views, so their ids are not reused while they are keys): the sources are
    zero-padded by one pixel, so the kernel's bilinear taps need no bounds tests."""
    return (
        _camera(ref),
        F.pad(torch.stack([s.grey for s in srcs]), (1, 1, 1, 1)).contiguous(),
        torch.stack([_camera(s) for s in srcs]),
    )


def _cost_settings(cfg: MVSConfig) -> tuple:
    """The cost's settings in the order every kernel entry point takes them."""
    return (cfg.patch, cfg.dilation, cfg.best_k, cfg.min_texture, cfg.sigma_color,
            cfg.min_weighted_var)  # fmt: skip


def _refine_draws(p: int, r: int, gen: torch.Generator, device) -> tuple[Tensor, Tensor]:
    """The twins' random draws of p pixels' r perturbations, in their order: the depths'
    uniforms [p, r], then the normals' noise [p, r, 3] (no draw at all for r = 0)."""
    if not r:
        return torch.zeros(p, 0), torch.zeros(p, 0, 3)
    rnd = torch.rand(p, r, generator=gen, device=device)
    return rnd, torch.randn((p, r, 3), generator=gen, device=device)


def plane_cost(
    ref: View, srcs: list[View], uv: Tensor, depth: Tensor, normal: Tensor, cfg: MVSConfig
) -> Tensor:
    """Aggregated cost [P] of the plane hypotheses (depth [P] at pixel uv [P, 2], camera-frame
    normal [P, 3]) of the reference view. nan hypotheses cost inf.

    On the compiled kernel where it covers the views (`compiled_covers`), else in batched torch
    (`torch_plane_cost`, its twin)."""
    if uv.shape[0] and compiled_covers(ref, srcs, cfg):
        ref_cam, src_grey, src_cam = _packed(ref, tuple(srcs))
        return kernels.load("patchmatch").plane_cost(
            ref.grey, ref_cam, src_grey, src_cam, uv, depth.float(), normal.float(),
            *_cost_settings(cfg),
        )  # fmt: skip
    return torch_plane_cost(ref, srcs, uv, depth, normal, cfg)


def torch_plane_cost(
    ref: View, srcs: list[View], uv: Tensor, depth: Tensor, normal: Tensor, cfg: MVSConfig
) -> Tensor:
    """`plane_cost` in batched torch: the compiled kernel's twin."""
    offsets = patch_offsets(cfg, uv.device)
    out = []
    for sl in range(0, uv.shape[0], cfg.chunk):
        u, d, n = uv[sl : sl + cfg.chunk], depth[sl : sl + cfg.chunk], normal[sl : sl + cfg.chunk]
        xw, ref_vals = _warp_points(ref, u, d, n, offsets)
        w = bilateral_weights(ref_vals, offsets, cfg)
        costs = []
        for s in srcs:
            vals, ok = _sample_source(s, xw)
            costs.append(_ncc_cost(ref_vals, vals, ok, cfg.min_texture, w, cfg.min_weighted_var))
        c = _aggregate(torch.stack(costs), cfg.best_k)
        out.append(torch.where(torch.isfinite(d) & torch.isfinite(n).all(-1), c, torch.inf))
    return torch.cat(out) if out else torch.zeros(0, device=uv.device)


def plane_cost_plain(
    ref: View, srcs: list[View], u: int, v: int, depth: float, normal, cfg: MVSConfig
) -> float:
    """The reference twin of `plane_cost` for one hypothesis: explicit loops over the patch
    samples and the sources, bilinear sampling by hand."""
    h, w = ref.hw
    nrm = torch.as_tensor(normal, dtype=torch.float64)
    kinv = ref.Kinv.double()
    q0 = kinv @ torch.tensor([u + 0.5, v + 0.5, 1.0], dtype=torch.float64)
    x0 = depth * q0
    r = (cfg.patch // 2) * cfg.dilation
    steps = range(-r, r + 1, cfg.dilation)
    ref_vals, points, r2 = [], [], []
    for dv in steps:
        for du in steps:
            pu, pv = min(max(u + du, 0), w - 1), min(max(v + dv, 0), h - 1)
            ref_vals.append(float(ref.grey[pv, pu]))
            r2.append(du * du + dv * dv)
            q = kinv @ torch.tensor([pu + 0.5, pv + 0.5, 1.0], dtype=torch.float64)
            t = float(nrm @ x0) / float(nrm @ q)
            points.append(ref.R.double() @ (t * q) + ref.t.double())
    costs = []
    for s in srcs:
        vals, ok = [], True
        for p in points:
            x = s.K.double() @ (s.R.double().T @ (p - s.t.double()))
            if x[2] <= 1e-6:
                ok = False
                break
            cu, cv = float(x[0] / x[2]), float(x[1] / x[2])
            ok &= 0 <= cu <= s.hw[1] and 0 <= cv <= s.hw[0]
            vals.append(_bilinear(s.grey, cu - 0.5, cv - 0.5))
        if not ok:
            costs.append(2.0)
            continue
        a, b = np.array(ref_vals), np.array(vals)
        wts = np.ones_like(a)
        if cfg.sigma_color > 0:  # bilateral weights from the reference patch
            centre, sigma_s = ref_vals[len(a) // 2], max(1.0, r)
            for q in range(len(a)):
                wts[q] = math.exp(
                    -((a[q] - centre) ** 2) / (2 * cfg.sigma_color**2) - r2[q] / (2 * sigma_s**2)
                )
        wts /= wts.sum()
        da, db = a - (wts * a).sum(), b - (wts * b).sum()
        va, vb = (wts * da**2).sum(), (wts * db**2).sum()
        flat = va <= cfg.min_texture or vb <= cfg.min_texture
        if cfg.sigma_color > 0:
            flat = a.var() <= cfg.min_texture or b.var() <= cfg.min_texture
            flat |= va <= cfg.min_weighted_var or vb <= cfg.min_weighted_var
        if flat:
            costs.append(1.0)
            continue
        ncc = (wts * da * db).sum() / math.sqrt(va * vb)
        costs.append(1.0 - float(np.clip(ncc, -1.0, 1.0)))
    costs.sort()
    k = min(cfg.best_k, len(costs))
    return float(np.mean(costs[:k]))


def _bilinear(img: Tensor, x: float, y: float) -> float:
    """img at continuous pixel-index coordinates (x, y), zero outside (grid_sample's padding)."""
    h, w = img.shape
    x0, y0 = math.floor(x), math.floor(y)
    total = 0.0
    for yy, wy in ((y0, 1 - (y - y0)), (y0 + 1, y - y0)):
        for xx, wx in ((x0, 1 - (x - x0)), (x0 + 1, x - x0)):
            if 0 <= xx < w and 0 <= yy < h:
                total += wx * wy * float(img[yy, xx])
    return total


def _facing(normal: Tensor, q0: Tensor) -> Tensor:
    """Unit normals turned to face the camera (n . q0 < 0)."""
    n = F.normalize(normal, dim=-1)
    return torch.where(((n * q0).sum(-1, keepdim=True) > 0), -n, n)


def _tilted(normal: Tensor, q0: Tensor, sigma: float, gen: torch.Generator) -> Tensor:
    noise = torch.randn(normal.shape, generator=gen, device=normal.device) * sigma
    return _facing(normal + noise, q0)


def _seed(
    ref: View, srcs: list[View], points: Tensor, cfg: MVSConfig, gen: torch.Generator
) -> tuple[Tensor, Tensor, Tensor, Tensor]:
    """Pixels [P, 2], depths [P], normals [P, 3], costs [P] of the accepted seeds."""
    h, w = ref.hw
    x_cam = (points - ref.t) @ ref.R  # R^T (X - c) in row-vector form
    z = x_cam[:, 2]
    uvc = (x_cam @ ref.K.T)[:, :2] / z[:, None].clamp_min(1e-6)
    uv = uvc.floor().long()
    ok = (z > 1e-6) & (uv[:, 0] >= 0) & (uv[:, 0] < w) & (uv[:, 1] >= 0) & (uv[:, 1] < h)
    uv, z = uv[ok], z[ok]
    if uv.shape[0] == 0:
        empty = torch.zeros(0, device=points.device)
        return uv, empty, empty.reshape(0, 3), empty
    q0 = _rays(ref, uv)
    fronto = -F.normalize(q0, dim=-1)
    cands = [fronto] + [_tilted(fronto, q0, 0.5, gen) for _ in range(cfg.seed_tilts)]
    normals = torch.stack(cands, dim=1)  # [P, T, 3]
    t = normals.shape[1]
    cost = plane_cost(
        ref,
        srcs,
        uv.repeat_interleave(t, 0),
        z.repeat_interleave(t, 0),
        normals.reshape(-1, 3),
        cfg,
    ).reshape(-1, t)
    best, idx = cost.min(dim=1)
    normal = normals[torch.arange(len(idx)), idx]
    keep = best < cfg.seed_max_cost
    uv, z, normal, best = uv[keep], z[keep], normal[keep], best[keep]
    # one seed per pixel: the cheapest
    order = torch.argsort(best)
    key = (uv[:, 1] * w + uv[:, 0])[order]
    uniq, inv = torch.unique(key, return_inverse=True)
    pos = torch.arange(len(key), device=key.device)
    first = torch.full((len(uniq),), len(key), device=key.device).scatter_reduce(
        0, inv, pos, reduce="amin"
    )
    sel = order[first]
    return uv[sel], z[sel], normal[sel], best[sel]


def _dilate(mask: Tensor, r: int) -> Tensor:
    """[H, W] bool: the pixels within Chebyshev distance r of a True one. A square max filter is
    separable: a row pass then a column pass, 2 (2r + 1) reads a pixel instead of (2r + 1)^2."""
    x = mask[None, None].float()
    x = F.max_pool2d(x, (1, 2 * r + 1), 1, (0, r))
    x = F.max_pool2d(x, (2 * r + 1, 1), 1, (r, 0))
    return x[0, 0] > 0


def _propagation_offsets(cfg: MVSConfig, device) -> Tensor:
    dists = sorted({1, max(1, cfg.window // 2 + 1), cfg.window})
    return torch.tensor([(du * d, dv * d) for d in dists for du, dv in _DIRS], device=device)


def propagate_view(
    ref: View,
    srcs: list[View],
    points: Tensor,
    accuracy: float,
    cfg: MVSConfig,
    seed: int = 0,
) -> ViewDepth:
    """The prior of one reference view: seeds from `points` [P, 3] (world), then local
    propagation rounds (module docstring). `accuracy` in world units."""
    dev = ref.grey.device
    gen = torch.Generator(device=dev).manual_seed(seed)
    h, w = ref.hw
    depth = torch.full((h, w), float("nan"), device=dev)
    normal = torch.full((h, w, 3), float("nan"), device=dev)
    cost = torch.full((h, w), float("nan"), device=dev)
    active = torch.zeros(h, w, dtype=torch.bool, device=dev)
    tries = torch.zeros(h, w, dtype=torch.int32, device=dev)
    suv, sd, sn, sc = _seed(ref, srcs, points, cfg, gen)
    depth[suv[:, 1], suv[:, 0]], normal[suv[:, 1], suv[:, 0]] = sd, sn
    cost[suv[:, 1], suv[:, 0]] = sc
    active[suv[:, 1], suv[:, 0]] = True
    new = active.clone()
    offsets = _propagation_offsets(cfg, dev)
    compiled = compiled_grows(ref, srcs, cfg)
    grow, sweep = (_grow_compiled, _sweep_compiled) if compiled else (_grow, _sweep)
    rounds = 0
    for rounds in range(1, cfg.max_rounds + 1):
        near = _dilate(new, cfg.window)
        cand = near & ~active
        if cfg.max_tries > 0:
            cand &= tries < cfg.max_tries
        if not cand.any():
            rounds -= 1
            break
        vu = cand.nonzero()
        uv = torch.stack([vu[:, 1], vu[:, 0]], dim=-1)  # [P, 2]
        joined = grow(ref, srcs, uv, active, depth, normal, offsets, accuracy, cfg, gen)
        tries[cand] += 1
        ok, d_new, n_new, c_new = joined
        if not ok.any():
            break
        u_ok = uv[ok]
        depth[u_ok[:, 1], u_ok[:, 0]] = d_new[ok]
        normal[u_ok[:, 1], u_ok[:, 0]] = n_new[ok]
        cost[u_ok[:, 1], u_ok[:, 0]] = c_new[ok]
        new = torch.zeros_like(active)
        new[u_ok[:, 1], u_ok[:, 0]] = True
        active |= new
    for k in range(cfg.refine_sweeps):
        sweep(ref, srcs, active, depth, normal, cost, cfg.refine_range * accuracy / 2**k, cfg, gen)
    n_world = normal @ ref.R.T
    return ViewDepth(
        depth=depth.cpu().numpy(),
        normal=n_world.cpu().numpy(),
        cost=cost.cpu().numpy(),
        mask=active.cpu().numpy(),
        seeds=int(suv.shape[0]),
        rounds=rounds,
    )


def _sweep_compiled(ref, srcs, active, depth, normal, cost, step, cfg, gen) -> None:
    """`_sweep` on the compiled kernel (kernels/patchmatch.cpp's sweep_round), one pixel per
    thread: the same draws in the same order, the same rule, in place."""
    vu = active.nonzero()
    if vu.shape[0] == 0:
        return
    uv = torch.stack([vu[:, 1], vu[:, 0]], dim=-1)
    rnd, rndn = _refine_draws(uv.shape[0], cfg.refine, gen, uv.device)
    ref_cam, src_grey, src_cam = _packed(ref, tuple(srcs))
    better, d, n, c, _ = sweep_round(
        ref.grey, ref_cam, src_grey, src_cam, uv, active, depth, normal, cost, rnd, rndn,
        step, cfg.tilt_sigma / 2, *_cost_settings(cfg),
    )  # fmt: skip
    sel = vu[better]
    depth[sel[:, 0], sel[:, 1]] = d[better]
    normal[sel[:, 0], sel[:, 1]] = n[better]
    cost[sel[:, 0], sel[:, 1]] = c[better]


def _sweep(ref, srcs, active, depth, normal, cost, step, cfg, gen) -> None:
    """One refinement sweep over the active pixels, in place: each tries the planes of its 8
    active neighbours (1 px) and `cfg.refine` perturbations of its own (depth within +-step,
    tilts of half the growth's sigma) and keeps the cheapest; its cost never rises. The twin of
    `_sweep_compiled`."""
    h, w = ref.hw
    vu = active.nonzero()
    if vu.shape[0] == 0:
        return
    uv = torch.stack([vu[:, 1], vu[:, 0]], dim=-1)
    p = uv.shape[0]
    q0 = _rays(ref, uv)
    offs = torch.tensor(_DIRS, device=uv.device)
    npix = uv[:, None, :] + offs[None]
    ok = (npix[..., 0] >= 0) & (npix[..., 0] < w) & (npix[..., 1] >= 0) & (npix[..., 1] < h)
    nu, nv = npix[..., 0].clamp(0, w - 1), npix[..., 1].clamp(0, h - 1)
    ok &= active[nv, nu]
    n_nb = normal[nv, nu]
    d_nb = plane_depth(q0[:, None, :], depth[nv, nu], n_nb, _rays(ref, npix))
    r = cfg.refine
    d_own, n_own = depth[vu[:, 0], vu[:, 1]], normal[vu[:, 0], vu[:, 1]]
    d_pert = d_own[:, None] + (torch.rand(p, r, generator=gen, device=uv.device) * 2 - 1) * step
    n_pert = _tilted(n_own[:, None, :].expand(p, r, 3), q0[:, None, :], cfg.tilt_sigma / 2, gen)
    d_all = torch.cat([d_nb, d_pert], dim=1)  # [P, 8 + r]
    n_all = torch.cat([n_nb, n_pert], dim=1)
    ok_all = torch.cat([ok, torch.ones(p, r, dtype=torch.bool, device=uv.device)], dim=1)
    ok_all &= torch.isfinite(d_all)
    pi, hi = ok_all.nonzero(as_tuple=True)
    c = torch.full(ok_all.shape, torch.inf, device=uv.device)
    c[pi, hi] = plane_cost(ref, srcs, uv[pi], d_all[pi, hi], n_all[pi, hi], cfg)
    best_c, bi = c.min(dim=1)
    ar = torch.arange(p, device=uv.device)
    better = best_c < cost[vu[:, 0], vu[:, 1]]
    sel = vu[better]
    depth[sel[:, 0], sel[:, 1]] = d_all[ar, bi][better]
    normal[sel[:, 0], sel[:, 1]] = n_all[ar, bi][better]
    cost[sel[:, 0], sel[:, 1]] = best_c[better]


def compiled_grows(ref: View, srcs: list[View], cfg: MVSConfig) -> bool:
    """Whether the growth rounds run on the compiled kernel (kernels/patchmatch.cpp's
    grow_round, `_grow_compiled`): where the compiled cost covers the views and the round's
    offsets and draws fit its bounds."""
    return compiled_covers(ref, srcs, cfg) and cfg.refine <= 64 and cfg.patch <= 11


def _grow_compiled(ref, srcs, uv, active, depth, normal, offsets, accuracy, cfg, gen):
    """`_grow` on the compiled kernel, one candidate per thread from its proposals to its
    planarity test: the same random draws in the same order, the same rules, the same returns.
    The kernel tests planarity only where the cost threshold passed (the twin tests every
    candidate, then ands the two), so most of the twin's planarity costs are never spent."""
    rnd, rndn = _refine_draws(uv.shape[0], cfg.refine, gen, uv.device)
    ref_cam, src_grey, src_cam = _packed(ref, tuple(srcs))
    ok, d, n, c, _ = grow_round(
        ref.grey, ref_cam, src_grey, src_cam, uv, active, depth, normal, offsets, rnd, rndn,
        accuracy, cfg.tilt_sigma, cfg.max_cost, cfg.neighbour_px, cfg.distinct_range,
        cfg.distinct_margin, *_cost_settings(cfg),
    )  # fmt: skip
    return ok, d, n, c


def grow_round(*args) -> list[Tensor]:
    """The kernel's growth round: (accepted, depth, normal, cost, hypotheses evaluated) per
    candidate; a function of its own so that a measurement can count the hypotheses."""
    return kernels.load("patchmatch").grow_round(*args)


def sweep_round(*args) -> list[Tensor]:
    """The kernel's refinement sweep: (changed, depth, normal, cost, hypotheses evaluated) per
    active pixel; a function of its own, as `grow_round`."""
    return kernels.load("patchmatch").sweep_round(*args)


def _grow(ref, srcs, uv, active, depth, normal, offsets, accuracy, cfg, gen):
    """One propagation round for the candidate pixels uv [P, 2]: returns (accepted [P],
    depth [P], camera normal [P, 3], cost [P]). The twin of `_grow_compiled`."""
    h, w = ref.hw
    p, o = uv.shape[0], offsets.shape[0]
    src_pix = uv[:, None, :] + offsets[None]  # [P, O, 2]
    inside = (src_pix[..., 0] >= 0) & (src_pix[..., 0] < w)
    inside &= (src_pix[..., 1] >= 0) & (src_pix[..., 1] < h)
    su = src_pix[..., 0].clamp(0, w - 1)
    sv = src_pix[..., 1].clamp(0, h - 1)
    valid = inside & active[sv, su]  # [P, O]
    q0 = _rays(ref, uv)  # [P, 3]
    # The proposer's plane, extrapolated to the candidate's ray.
    n_prop = normal[sv, su]  # [P, O, 3]
    q_prop = _rays(ref, src_pix)
    d_hyp = plane_depth(q0[:, None, :], depth[sv, su], n_prop, q_prop)  # [P, O]
    pi, oi = valid.nonzero(as_tuple=True)
    c = torch.full((p, o), torch.inf, device=uv.device)
    c[pi, oi] = plane_cost(ref, srcs, uv[pi], d_hyp[pi, oi], n_prop[pi, oi], cfg)
    best_c, best_i = c.min(dim=1)
    ar = torch.arange(p, device=uv.device)
    best_d, best_n = d_hyp[ar, best_i], n_prop[ar, best_i]
    # Random refinement of the winner: depth within +-accuracy, tilted normals.
    if cfg.refine > 0:
        r = cfg.refine
        dd = (
            best_d[:, None] + (torch.rand(p, r, generator=gen, device=uv.device) * 2 - 1) * accuracy
        )
        nn_ = _tilted(best_n[:, None, :].expand(p, r, 3), q0[:, None, :], cfg.tilt_sigma, gen)
        rc = plane_cost(
            ref, srcs, uv.repeat_interleave(r, 0), dd.reshape(-1), nn_.reshape(-1, 3), cfg
        ).reshape(p, r)
        rc_best, ri = rc.min(dim=1)
        better = rc_best < best_c
        best_c = torch.where(better, rc_best, best_c)
        best_d = torch.where(better, dd[ar, ri], best_d)
        best_n = torch.where(better[:, None], nn_[ar, ri], best_n)
    ok = torch.isfinite(best_c) & (best_c < cfg.max_cost)
    ok &= _planar(ref, srcs, uv, c, d_hyp, n_prop, best_d, best_n, q0, accuracy, cfg)
    if cfg.distinct_range > 0:
        ok &= _distinct(ref, srcs, uv, best_d, best_n, best_c, ok, accuracy, cfg)
    return ok, best_d, best_n, best_c


def _distinct(ref, srcs, uv, best_d, best_n, best_c, ok, accuracy, cfg) -> Tensor:
    """The depth-uniqueness test (MVSConfig.distinct_range) of the candidates where `ok`: the
    same plane moved along the ray by +-step must cost `distinct_margin` more. [P] bool."""
    out = torch.zeros_like(ok)
    idx = ok.nonzero(as_tuple=True)[0]
    if idx.numel() == 0:
        return out
    step = cfg.distinct_range * accuracy
    d = best_d[idx]
    d2 = torch.cat([d - step, d + step])
    n2, uv2 = best_n[idx].repeat(2, 1), uv[idx].repeat(2, 1)
    c2 = plane_cost(ref, srcs, uv2, d2, n2, cfg).reshape(2, -1)
    out[idx] = c2.min(dim=0).values - best_c[idx] >= cfg.distinct_margin
    return out


def _planar(ref, srcs, uv, c, d_hyp, n_prop, best_d, best_n, q0, accuracy, cfg) -> Tensor:
    """MegaSurf's second condition: the 4 pixels `neighbour_px` away, each choosing its best
    among the candidate's winner and its 3 best propagated planes, land within `accuracy` (mean
    absolute depth difference) of the candidate's plane. [P] bool."""
    h, w = ref.hw
    p = uv.shape[0]
    top = min(3, c.shape[1])
    idx = c.topk(top, dim=1, largest=False).indices  # [P, 3]
    ar = torch.arange(p, device=uv.device)[:, None]
    planes_n = torch.cat([best_n[:, None], n_prop[ar, idx]], dim=1)  # [P, H, 3]
    planes_d = torch.cat([best_d[:, None], d_hyp[ar, idx]], dim=1)  # [P, H] at the candidate
    planes_ok = torch.cat(
        [torch.ones_like(best_d[:, None], dtype=torch.bool), torch.isfinite(c[ar, idx])], dim=1
    )
    nbr = torch.tensor(_NBRS, device=uv.device) * cfg.neighbour_px
    npix = uv[:, None, :] + nbr[None]  # [P, 4, 2]
    n_in = (npix[..., 0] >= 0) & (npix[..., 0] < w) & (npix[..., 1] >= 0) & (npix[..., 1] < h)
    qn = _rays(ref, npix)  # [P, 4, 3]
    nh = planes_n.shape[1]
    # depth of every plane on every neighbour's ray: [P, 4, H]
    dn = plane_depth(qn[:, :, None, :], planes_d[:, None, :], planes_n[:, None], q0[:, None, None])
    use = n_in[:, :, None] & planes_ok[:, None, :] & torch.isfinite(dn)
    pi, ni, hi = use.nonzero(as_tuple=True)
    cn = torch.full((p, 4, nh), torch.inf, device=uv.device)
    cn[pi, ni, hi] = plane_cost(ref, srcs, npix[pi, ni], dn[pi, ni, hi], planes_n[pi, hi], cfg)
    choice = cn.argmin(dim=2)  # [P, 4]
    d_choice = dn.gather(2, choice[..., None])[..., 0]
    diff = (d_choice - dn[..., 0]).abs()  # against the candidate's own plane (index 0)
    counted = n_in & torch.isfinite(cn.min(dim=2).values)
    mean_diff = torch.where(counted, diff, torch.zeros_like(diff)).sum(1) / counted.sum(
        1
    ).clamp_min(1)
    return (counted.sum(1) > 0) & (mean_diff < accuracy)
