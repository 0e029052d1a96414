"""The heavy PatchMatch MVS that MegaSurf measures its lightweight module against (Sec. 3.2
"Preliminary of heavy PatchMatch MVS module", Sec. 4.2 Tables 1-2: ACMH).

Every pixel of a reference view starts from a random plane (z-depth uniform in inverse depth over
the bbox's depth range, a random normal facing the camera) and the whole image is swept
`MVSConfig.sweeps` times (MegaSurf counts four for ACMH). A sweep updates the red pixels of a
checkerboard, then the black ones; each pixel

1. propagates: ACMH's adaptive checkerboard sampling. Eight regions around the pixel (four
   V-shaped areas near it, four long strips along the axes), all of the other colour; from each
   region the neighbour with the lowest current cost proposes its plane, extrapolated to this
   pixel's ray. The cheapest of the pixel's own plane and the eight proposals is kept;
2. refines: the combinations of {current, perturbed, random} depth with {current, perturbed,
   random} normal (eight new ones), perturbations halved every sweep; the cheapest is kept.

The confident pixels are those whose final cost is below `MVSConfig.max_cost`, the threshold the
lightweight module accepts pixels at. ACMH's depth fusion is the geometric consistency filter
(`recon.prior.mvs.consistency_filter`), a separate, optional step.

Same photo-consistency cost as the lightweight module (`patchmatch.plane_cost`: 1 - NCC of a
plane-warped patch, the mean of the best k sources), so a comparison of the two isolates the
search: global sweeps from a random start against local growth from SfM points. Departures from
ACMH: no multi-hypothesis joint view selection (the best-k mean instead), and no per-pixel
source weighting carried between sweeps.
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F
from torch import Tensor

from recon.prior.patchmatch import (
    MVSConfig,
    View,
    ViewDepth,
    _facing,
    _rays,
    _tilted,
    plane_cost,
    plane_depth,
)

__all__ = ["checkerboard_regions", "depth_range", "full_patchmatch_view"]


def checkerboard_regions(strip: int) -> Tensor:
    """[8, S, 2] (du, dv) offsets of ACMH's eight sampling regions, S = max(7, strip): four
    V-shaped areas of 7 pixels opening away from the pixel (up, right, down, left), then four
    strips of `strip` pixels at 3, 5, 7, ... px along the axes. Every offset has an odd
    |du| + |dv|: it lies on the other colour of the checkerboard. Regions shorter than S repeat
    their last offset (a repeated candidate changes no minimum)."""
    v_up = [(0, -1), (-1, -2), (1, -2), (-2, -3), (2, -3), (-3, -4), (3, -4)]
    s_up = [(0, -(3 + 2 * i)) for i in range(strip)]
    n = max(len(v_up), strip)
    regions = []
    for base in (v_up, s_up):
        for quarter in range(4):  # rotate by 90 degrees: (du, dv) -> (-dv, du)
            pts = base
            for _ in range(quarter):
                pts = [(-dv, du) for du, dv in pts]
            regions.append(pts + [pts[-1]] * (n - len(pts)))
    out = torch.tensor(regions, dtype=torch.long)
    assert bool(((out.abs().sum(-1) % 2) == 1).all())
    return out


def depth_range(view: View, bbox: np.ndarray) -> tuple[float, float]:
    """The z-depths (near, far) over which the bbox [2, 3] lies in front of the camera: the
    corners' depths, near clamped to 1 % of far (a camera inside the box)."""
    lo, hi = np.asarray(bbox, dtype=np.float64)
    corners = np.array(
        [[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
    )
    R, t = view.R.double().cpu().numpy(), view.t.double().cpu().numpy()
    z = (corners - t) @ R[:, 2]  # camera z of each corner
    far = float(z.max())
    if far <= 0:
        raise ValueError("the bbox lies behind the camera: no depth range for PatchMatch")
    return max(float(z.min()), 0.01 * far), far


def _random_planes(q0: Tensor, near: float, far: float, gen: torch.Generator):
    """Depths uniform in inverse depth over [near, far] and random unit normals facing the
    camera, for the rays q0 [P, 3]."""
    p, dev = q0.shape[0], q0.device
    u = torch.rand(p, generator=gen, device=dev)
    depth = 1.0 / (1.0 / far + u * (1.0 / near - 1.0 / far))
    normal = _facing(torch.randn(p, 3, generator=gen, device=dev), q0)
    return depth, normal


def full_patchmatch_view(
    ref: View,
    srcs: list[View],
    bbox: np.ndarray,
    cfg: MVSConfig,
    seed: int = 0,
) -> ViewDepth:
    """Heavy PatchMatch on one reference view (module docstring). `bbox` [2, 3] world units
    bounds the random initial depths. ViewDepth.rounds is the number of sweeps; seeds is 0 (no
    SfM points are used)."""
    dev = ref.grey.device
    gen = torch.Generator(device=dev).manual_seed(seed)
    h, w = ref.hw
    near, far = depth_range(ref, bbox)
    vv, uu = torch.meshgrid(torch.arange(h, device=dev), torch.arange(w, device=dev), indexing="ij")
    uv_all = torch.stack([uu.reshape(-1), vv.reshape(-1)], dim=-1)  # [H*W, 2], row-major
    q_all = _rays(ref, uv_all)
    d0, n0 = _random_planes(q_all, near, far, gen)
    depth = d0.reshape(h, w)
    normal = n0.reshape(h, w, 3)
    cost = plane_cost(ref, srcs, uv_all, d0, n0, cfg).reshape(h, w)
    regions = checkerboard_regions(cfg.strip_samples).to(dev)
    colour = uv_all.sum(-1) % 2
    halves = [(uv_all[colour == c], q_all[colour == c]) for c in (0, 1)]  # red, then black
    for k in range(cfg.sweeps):
        for uv, q0 in halves:
            _propagate(ref, srcs, uv, q0, regions, depth, normal, cost, cfg)
            _refine(ref, srcs, uv, q0, depth, normal, cost, near, far, k, cfg, gen)
    mask = torch.isfinite(cost) & (cost < cfg.max_cost)
    nan = torch.tensor(float("nan"), device=dev)
    depth = torch.where(mask, depth, nan)
    normal = torch.where(mask[..., None], normal, nan)
    return ViewDepth(
        depth=depth.cpu().numpy(),
        normal=(normal @ ref.R.T).cpu().numpy(),
        cost=torch.where(mask, cost, nan).cpu().numpy(),
        mask=mask.cpu().numpy(),
        seeds=0,
        rounds=cfg.sweeps,
    )


def _keep_cheaper(uv, d_new, n_new, c_new, depth, normal, cost) -> None:
    """Write the hypotheses [P] that are cheaper than the pixels' current ones, in place."""
    better = c_new < cost[uv[:, 1], uv[:, 0]]
    u = uv[better]
    depth[u[:, 1], u[:, 0]] = d_new[better]
    normal[u[:, 1], u[:, 0]] = n_new[better]
    cost[u[:, 1], u[:, 0]] = c_new[better]


def _propagate(ref, srcs, uv, q0, regions, depth, normal, cost, cfg) -> None:
    """Adaptive checkerboard propagation for the pixels uv [P, 2] of one colour, in place."""
    h, w = ref.hw
    p, r = uv.shape[0], regions.shape[0]
    nb = uv[:, None, None, :] + regions[None]  # [P, R, S, 2]
    inside = (nb[..., 0] >= 0) & (nb[..., 0] < w) & (nb[..., 1] >= 0) & (nb[..., 1] < h)
    nu, nv = nb[..., 0].clamp(0, w - 1), nb[..., 1].clamp(0, h - 1)
    nb_cost = cost[nv, nu].masked_fill(~inside, torch.inf)
    best = nb_cost.argmin(dim=2)  # [P, R]: the cheapest neighbour of each region
    ok = torch.isfinite(nb_cost.gather(2, best[..., None])[..., 0])
    bu = nu.gather(2, best[..., None])[..., 0]
    bv = nv.gather(2, best[..., None])[..., 0]
    n_nb = normal[bv, bu]  # [P, R, 3]
    q_nb = _rays(ref, torch.stack([bu, bv], dim=-1))
    d_hyp = plane_depth(q0[:, None, :], depth[bv, bu], n_nb, q_nb)  # [P, R]
    ok &= torch.isfinite(d_hyp)
    pi, ri = ok.nonzero(as_tuple=True)
    c = torch.full((p, r), torch.inf, device=uv.device)
    c[pi, ri] = plane_cost(ref, srcs, uv[pi], d_hyp[pi, ri], n_nb[pi, ri], cfg)
    best_c, bi = c.min(dim=1)
    ar = torch.arange(p, device=uv.device)
    _keep_cheaper(uv, d_hyp[ar, bi], n_nb[ar, bi], best_c, depth, normal, cost)


def _refine(ref, srcs, uv, q0, depth, normal, cost, near, far, k, cfg, gen) -> None:
    """Random refinement of the pixels uv [P, 2], in place: {current, perturbed, random} depth
    x {current, perturbed, random} normal without (current, current); the perturbations are
    `cfg.perturb_depth` x (far - near) and `cfg.tilt_sigma`, halved every sweep k."""
    p, dev = uv.shape[0], uv.device
    d_cur, n_cur = depth[uv[:, 1], uv[:, 0]], normal[uv[:, 1], uv[:, 0]]
    scale = 0.5**k
    d_prt = d_cur + (torch.rand(p, generator=gen, device=dev) * 2 - 1) * (
        cfg.perturb_depth * (far - near) * scale
    )
    d_prt = d_prt.clamp(near, far)
    n_prt = _tilted(n_cur, q0, cfg.tilt_sigma * scale, gen)
    d_rnd, n_rnd = _random_planes(q0, near, far, gen)
    ds = (d_cur, d_prt, d_rnd)
    ns = (n_cur, n_prt, n_rnd)
    pairs = [(a, b) for a in range(3) for b in range(3) if (a, b) != (0, 0)]
    d_all = torch.stack([ds[a] for a, _ in pairs], dim=1)  # [P, 8]
    n_all = torch.stack([ns[b] for _, b in pairs], dim=1)  # [P, 8, 3]
    m = len(pairs)
    c = plane_cost(
        ref, srcs, uv.repeat_interleave(m, 0), d_all.reshape(-1), n_all.reshape(-1, 3), cfg
    ).reshape(p, m)
    best_c, bi = c.min(dim=1)
    ar = torch.arange(p, device=dev)
    _keep_cheaper(
        uv, d_all[ar, bi], F.normalize(n_all[ar, bi], dim=-1), best_c, depth, normal, cost
    )
