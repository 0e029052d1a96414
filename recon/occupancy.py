"""Empty-space skipping: a bit grid of the cells that may hold surface, and samples only there.

In the spirit of instant-nsr-pl's and nerfacc's occupancy grids, written for this project's
cached SDF grid (docs/recon.md, "Sampling"):

- A cell of the cached SDF grid (G vertices per axis, G - 1 cells) is occupied when the surface
  can pass through it or the rendering weights can be non-negligible in it: a sign change among
  its 8 corner values, or min |f(corner)| < max(cell diagonal, k / s). The diagonal term keeps
  every cell the surface crosses (an SDF changes by at most the distance between two points, so a
  corner of such a cell is within one diagonal of the zero set); k / s is the width of NeuS's
  weight bump at sharpness s (sigmoid'(k) is ~e^-k of its peak), wide at the start of training.
- The bits are dilated by `dilation` cells, so a part thinner than a cell (a thin rod) keeps its
  neighbours even where the cached, trilinear SDF under-resolves it.
- Along a ray the occupied stretches are found on the `march_steps` bins that grid sampling looks
  up anyway; uniform samples are stratified over the occupied bins only, importance samples follow
  the up-sampling weights inside them, and every section ends where its stretch ends, so a gap of
  empty space is never rendered as one long section.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import Tensor

from recon.placement import SDFGrid, sample_pdf, stratified, upsample_weights

__all__ = ["occupancy_from_sdf_grid", "occupied_points", "occupied_sections", "occupied_span"]


def occupancy_from_sdf_grid(values: Tensor, width: Tensor | float, dilation: int = 1) -> Tensor:
    """Occupied cells [G-1, G-1, G-1] (bool, z-major like `values`) of SDF vertex values [G, G, G]
    over [-1, 1]^3: sign change among the 8 corners, or min |corner| < max(diagonal, width);
    then dilated by `dilation` cells."""
    g = values.shape[-1]
    diag = math.sqrt(3.0) * 2.0 / (g - 1)
    v = values[None, None].float()
    vmax = F.max_pool3d(v, 2, stride=1)
    vmin = -F.max_pool3d(-v, 2, stride=1)
    amin = -F.max_pool3d(-v.abs(), 2, stride=1)
    thr = torch.as_tensor(width, dtype=v.dtype, device=v.device).clamp_min(diag)
    occ = ((vmin < 0) & (vmax > 0)) | (amin < thr)
    if dilation > 0:
        k = 2 * dilation + 1
        occ = F.max_pool3d(occ.float(), k, stride=1, padding=dilation) > 0
    return occ[0, 0]


def occupied_points(occupied: Tensor, x: Tensor) -> Tensor:
    """Whether points x [N, 3] of [-1, 1]^3 lie in an occupied cell. Returns [N] bool (points
    outside the box: False)."""
    c = occupied.shape[-1]
    inside = (x.abs() <= 1.0).all(-1)
    idx = ((x + 1.0) * 0.5 * c).floor().long().clamp(0, c - 1)  # [N, 3] as (i, j, k) = (x, y, z)
    return occupied[idx[:, 2], idx[:, 1], idx[:, 0]] & inside


def occupied_sections(
    grid: SDFGrid,
    occupied: Tensor,  # [C, C, C] bool
    origins: Tensor,  # [R, 3]
    dirs: Tensor,  # [R, 3]
    near: Tensor,  # [R]
    far: Tensor,  # [R]
    n_uniform: int,
    n_importance: int,
    march_steps: int,
    inv_s: Tensor | float,
    generator: torch.Generator | None = None,
    compact: bool = True,
) -> tuple[Tensor, Tensor, Tensor | None, Tensor | None]:
    """Sections [K, S] (starts, ends) on the K rays that cross an occupied cell, those rays'
    indices [K] and None. S = n_uniform + n_importance; a section ends at the next sample or at
    the end of its occupied stretch, whichever comes first. With compact=False (no data-dependent
    shapes, so no host-device sync) every ray keeps its place: K = R, the indices are None and
    the last item is the [R] bool mask of the rays that cross an occupied cell (the others get
    samples spread over their whole interval, which the renderer must treat as empty)."""
    t_march = stratified(near, far, march_steps)  # [R, M], bin edges of M - 1 bins
    pts = origins[:, None] + dirs[:, None] * t_march[..., None]
    occ_pt = occupied_points(occupied, pts.reshape(-1, 3)).reshape(t_march.shape)
    occ_bin = occ_pt[:, :-1] | occ_pt[:, 1:]  # [R, M - 1]
    hit = occ_bin.any(-1)
    rays, valid = None, None
    if compact:
        rays = torch.nonzero(hit).reshape(-1)
        t_march, occ_bin, pts, far = t_march[rays], occ_bin[rays], pts[rays], far[rays]
    else:  # a ray through empty space gets uniform bins (no 0/0 in the pdf), marked not valid
        occ_bin, valid = occ_bin | ~hit[:, None], hit
    o_bin = occ_bin.to(t_march.dtype)
    sdf = grid.query(pts.reshape(-1, 3)).reshape(t_march.shape)
    w = upsample_weights(t_march, sdf, inv_s) * o_bin
    parts = [sample_pdf(t_march, (w + 1e-5) * o_bin, n_importance, generator, floor=0.0)]
    if n_uniform > 0:
        parts.append(sample_pdf(t_march, o_bin, n_uniform, generator, floor=0.0))
    starts = torch.sort(torch.cat(parts, dim=-1), dim=-1).values
    # the end of the occupied stretch of every bin: the left edge of the first empty bin at or
    # after it (far when there is none)
    m = occ_bin.shape[1]
    ar = torch.arange(m, device=t_march.device).expand_as(occ_bin)
    first_empty = torch.where(occ_bin, torch.full_like(ar, m + 1), ar)  # m + 1: far
    first_empty = torch.flip(torch.cummin(torch.flip(first_empty, [1]), dim=1).values, [1])
    stretch_end = torch.cat([t_march, far[:, None]], dim=1).gather(1, first_empty)  # [K, M-1]
    b = (torch.searchsorted(t_march.contiguous(), starts.contiguous(), right=True) - 1).clamp(
        0, m - 1
    )
    nxt = torch.cat([starts[:, 1:], far[:, None]], dim=1)
    ends = torch.minimum(nxt, stretch_end.gather(1, b))
    ends = torch.maximum(ends, starts + 1e-6)
    return starts, ends, rays, valid


def occupied_span(
    occupied: Tensor,  # [C, C, C] bool
    origins: Tensor,  # [R, 3]
    dirs: Tensor,  # [R, 3]
    near: Tensor,  # [R]
    far: Tensor,  # [R]
    march_steps: int,
    compact: bool = True,
) -> tuple[Tensor | None, Tensor, Tensor, Tensor | None]:
    """The rays [K] that cross an occupied cell, the interval [near', far'] [K] from the first to
    the last occupied march bin of each (for samplers that need one interval per ray), and None.
    With compact=False: None, the intervals of all R rays (a ray through empty space keeps its
    own) and the [R] bool mask of the rays that cross an occupied cell."""
    t = stratified(near, far, march_steps)  # bin centres
    half = 0.5 * (far - near) / march_steps
    pts = origins[:, None] + dirs[:, None] * t[..., None]
    occ = occupied_points(occupied, pts.reshape(-1, 3)).reshape(t.shape)
    hit = occ.any(-1)
    rays, valid = None, None
    if compact:
        rays = torch.nonzero(hit).reshape(-1)
        occ, t, half, near, far = occ[rays], t[rays], half[rays], near[rays], far[rays]
    else:
        valid = hit
    first = occ.float().argmax(-1)
    last = march_steps - 1 - torch.flip(occ, [1]).float().argmax(-1)
    lo = t.gather(1, first[:, None])[:, 0] - half
    hi = t.gather(1, last[:, None])[:, 0] + half
    if valid is not None:  # empty rays keep their interval
        lo, hi = torch.where(valid, lo, near), torch.where(valid, hi, far)
    return rays, torch.maximum(lo, near), torch.minimum(hi, far), valid
