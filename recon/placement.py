"""Pure functions for placing samples along rays, and the cached SDF grid they read.

Uniform samples cannot carry a sharp surface (with inv_s large the opacity changes within a
fraction of the sample spacing), so the sampling strategies of recon/samplers.py concentrate
samples near the current zero level set with these pieces:

- `ray_box`: the ray's interval inside the box; `stratified`: one sample per equal bin (jittered,
  or at its centre); `sample_pdf`: inverse-CDF sampling of a piecewise-constant pdf (NeRF's).
- `upsample_weights`: NeuS's up-sampling weights of the sections between sorted samples.
- `SDFGrid`: a dense grid of SDF values, refreshed every few steps and looked up trilinearly;
  `grid_samples` draws importance samples from the up-sampling weights of its lookups along the
  ray (no network evaluation for the placement; `GridSampler`).
- `neus_samples`: NeuS's hierarchical up-sampling with network evaluations, a no-grad coarse
  pass, then rounds at a fixed sharpness 64 * 2^i (NeuS, Sec. 3.4; `NeusSampler`).
- `sections`: the sections [t_i, t_{i+1}) of sorted samples, their midpoints and lengths.

All t values are distances along unit rays in the normalised MLP frame (box [-1, 1]^3).
"""

from __future__ import annotations

from collections.abc import Callable

import torch
import torch.nn.functional as F
from torch import Tensor, nn

__all__ = [
    "ray_box",
    "stratified",
    "sample_pdf",
    "upsample_weights",
    "SDFGrid",
    "grid_samples",
    "neus_samples",
    "sections",
]


def ray_box(
    origins: Tensor,  # [R, 3]
    dirs: Tensor,  # [R, 3] unit
    lo: float = -1.0,
    hi: float = 1.0,
) -> tuple[Tensor, Tensor, Tensor]:
    """Slab test: near [R], far [R] (near >= 0) and hit [R] of rays against the box [lo, hi]^3."""
    inv = 1.0 / torch.where(dirs.abs() < 1e-9, torch.full_like(dirs, 1e-9), dirs)
    t0, t1 = (lo - origins) * inv, (hi - origins) * inv  # [R, 3]
    near = torch.minimum(t0, t1).amax(dim=-1).clamp_min(0.0)
    far = torch.maximum(t0, t1).amin(dim=-1)
    hit = far > near
    return near, torch.where(hit, far, near), hit


def stratified(
    near: Tensor, far: Tensor, n: int, generator: torch.Generator | None = None
) -> Tensor:
    """n samples per ray, one in each of n equal bins of [near, far] (bin centres when
    generator is None, jittered uniformly inside the bin otherwise). [R] -> [R, n]"""
    u = torch.arange(n, dtype=near.dtype, device=near.device)
    if generator is None:
        u = (u + 0.5).expand(near.shape[0], n)
    else:
        u = u + torch.rand(near.shape[0], n, generator=generator, device=near.device)
    return near[:, None] + (far - near)[:, None] * (u / n)


def sample_pdf(
    bins: Tensor,  # [R, B + 1] sorted bin edges
    weights: Tensor,  # [R, B] non-negative
    n: int,
    generator: torch.Generator | None = None,
    floor: float = 1e-5,
) -> Tensor:
    """Inverse-CDF sampling of a piecewise-constant pdf (NeRF's sample_pdf). Returns [R, n].

    Deterministic (evenly spaced quantiles) when generator is None, stratified-random otherwise.
    `floor` is added to every weight, so that a ray whose weights are all zero gets uniform
    samples over its bins; with floor 0 every ray needs some positive weight, and bins of zero
    weight get no samples.
    """
    r, b = weights.shape
    w = weights + floor
    cdf = torch.cumsum(w / w.sum(dim=-1, keepdim=True), dim=-1)
    cdf = torch.cat([torch.zeros_like(cdf[:, :1]), cdf], dim=-1)  # [R, B + 1]
    if generator is None:
        u = ((torch.arange(n, dtype=bins.dtype, device=bins.device) + 0.5) / n).expand(r, n)
    else:
        u = (
            torch.arange(n, dtype=bins.dtype, device=bins.device)
            + torch.rand(r, n, generator=generator, device=bins.device)
        ) / n
    u = u.contiguous()
    idx = torch.searchsorted(cdf, u, right=True).clamp(1, b)  # [R, n]
    c0, c1 = cdf.gather(1, idx - 1), cdf.gather(1, idx)
    t0, t1 = bins.gather(1, idx - 1), bins.gather(1, idx)
    frac = ((u - c0) / (c1 - c0).clamp_min(1e-12)).clamp(0.0, 1.0)
    return t0 + frac * (t1 - t0)


def upsample_weights(t: Tensor, sdf: Tensor, inv_s: float, inside: Tensor | None = None) -> Tensor:
    """NeuS's up-sampling weights of the B = S - 1 sections between S sorted samples.

    Per section: f_mid = (f_i + f_{i+1}) / 2, cos = (f_{i+1} - f_i) / (t_{i+1} - t_i), taken as
    min(cos, previous cos) and clipped to [-1e3, 0] (only front-facing crossings count);
    alpha = (Phi_s(f_mid - cos d / 2) - Phi_s(f_mid + cos d / 2)) / Phi_s(f_mid - cos d / 2),
    w = T alpha. t, sdf: [R, S]; inside: [R, S] bool (samples outside the box get no weight).
    Returns [R, S - 1].
    """
    prev_f, next_f = sdf[:, :-1], sdf[:, 1:]
    dist = (t[:, 1:] - t[:, :-1]).clamp_min(1e-6)
    mid = 0.5 * (prev_f + next_f)
    cos = (next_f - prev_f) / (dist + 1e-5)
    prev_cos = torch.cat([torch.zeros_like(cos[:, :1]), cos[:, :-1]], dim=-1)
    cos = torch.minimum(cos, prev_cos).clamp(-1e3, 0.0)
    if inside is not None:
        cos = cos * (inside[:, :-1] & inside[:, 1:])
    prev_cdf = torch.sigmoid((mid - cos * dist * 0.5) * inv_s)
    next_cdf = torch.sigmoid((mid + cos * dist * 0.5) * inv_s)
    alpha = (prev_cdf - next_cdf + 1e-5) / (prev_cdf + 1e-5)
    ones = torch.ones_like(alpha[:, :1])
    trans = torch.cumprod(torch.cat([ones, 1.0 - alpha + 1e-7], dim=-1), dim=-1)[:, :-1]
    return alpha * trans


class SDFGrid(nn.Module):
    """A cached dense grid of SDF values over [-1, 1]^3, looked up by trilinear interpolation.

    The values are a buffer: they move with `.to()` and are saved in a model's state_dict."""

    def __init__(self, resolution: int, device: torch.device | str = "cpu") -> None:
        super().__init__()
        self.resolution = resolution
        self.register_buffer(
            "values", torch.ones(resolution, resolution, resolution, device=device)
        )

    def points(self) -> Tensor:
        """The grid vertices, z-major like `values` (values[k, j, i] is at (x_i, y_j, z_k))."""
        lin = torch.linspace(-1.0, 1.0, self.resolution, device=self.values.device)
        z, y, x = torch.meshgrid(lin, lin, lin, indexing="ij")
        return torch.stack([x, y, z], dim=-1).reshape(-1, 3)  # [res^3, 3]

    @torch.no_grad()
    def refresh(self, sdf_fn: Callable[[Tensor], Tensor], chunk: int = 65536) -> None:
        pts = self.points()
        vals = torch.cat([sdf_fn(p) for p in pts.split(chunk)])
        self.values = vals.reshape(self.values.shape).float()

    def query(self, x: Tensor) -> Tensor:
        """Trilinear SDF at points x [N, 3] (clamped to the box). Returns [N]."""
        g = x.clamp(-1.0, 1.0).reshape(1, -1, 1, 1, 3).to(self.values.dtype)
        v = F.grid_sample(self.values[None, None], g, mode="bilinear", align_corners=True)
        return v.reshape(-1).to(x.dtype)

    def has_surface(self) -> bool:
        """True when the cached SDF changes sign somewhere in the box."""
        return bool((self.values.min() < 0) & (self.values.max() > 0))


def _merge(t_a: Tensor, t_b: Tensor) -> Tensor:
    return torch.sort(torch.cat([t_a, t_b], dim=-1), dim=-1).values


def grid_samples(
    grid: SDFGrid,
    origins: Tensor,  # [R, 3]
    dirs: Tensor,  # [R, 3]
    near: Tensor,  # [R]
    far: Tensor,  # [R]
    n_uniform: int,
    n_importance: int,
    march_steps: int,
    inv_s: float,
    generator: torch.Generator | None = None,
) -> Tensor:
    """Sorted sample distances [R, n_uniform + n_importance]: the importance samples follow NeuS's
    up-sampling weights of the cached grid SDF along the ray at `march_steps` points."""
    t_march = stratified(near, far, march_steps)  # [R, M], bin centres
    pts = origins[:, None] + dirs[:, None] * t_march[..., None]
    sdf = grid.query(pts.reshape(-1, 3)).reshape(t_march.shape)
    w = upsample_weights(t_march, sdf, inv_s)  # [R, M - 1]
    t_imp = sample_pdf(t_march, w, n_importance, generator)
    if n_uniform == 0:
        return torch.sort(t_imp, dim=-1).values
    return _merge(stratified(near, far, n_uniform, generator), t_imp)


@torch.no_grad()
def neus_samples(
    sdf_fn: Callable[[Tensor], Tensor],
    origins: Tensor,  # [R, 3]
    dirs: Tensor,  # [R, 3]
    near: Tensor,  # [R]
    far: Tensor,  # [R]
    n_coarse: int,
    n_importance: int,
    rounds: int,
    generator: torch.Generator | None = None,
) -> Tensor:
    """NeuS hierarchical sampling: n_coarse uniform samples, then `rounds` rounds that each add
    n_importance / rounds samples from the up-sampling weights at inv_s = 64 * 2^i, evaluating the
    network at the new samples. Returns sorted distances [R, n_coarse + per_round * rounds]."""
    t = stratified(near, far, n_coarse, generator)
    sdf = sdf_fn((origins[:, None] + dirs[:, None] * t[..., None]).reshape(-1, 3)).reshape(t.shape)
    per_round = n_importance // max(rounds, 1)
    for i in range(rounds):
        w = upsample_weights(t, sdf, 64.0 * 2**i)
        t_new = sample_pdf(t, w, per_round, None if generator is None else generator)
        pts = (origins[:, None] + dirs[:, None] * t_new[..., None]).reshape(-1, 3)
        sdf_new = sdf_fn(pts).reshape(t_new.shape)
        t, order = torch.sort(torch.cat([t, t_new], dim=-1), dim=-1)
        sdf = torch.cat([sdf, sdf_new], dim=-1).gather(1, order)
    return t


def sections(t: Tensor, far: Tensor) -> tuple[Tensor, Tensor]:
    """Sections [t_i, t_{i+1}) of sorted samples, the last one ending at far.

    Returns the section midpoints [R, S] (where the network is evaluated) and lengths [R, S].
    """
    ends = torch.cat([t[:, 1:], torch.maximum(far[:, None], t[:, -1:])], dim=-1)
    deltas = (ends - t).clamp_min(1e-6)
    return t + 0.5 * deltas, deltas
