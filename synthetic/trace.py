"""Batched sphere tracing of a signed distance callable, with a plain reference twin.

Vocabulary: `origins`, `dirs` (unit), `t_near`, `t_far` ([R] ray intervals), `sdf` a callable
[P, 3] -> [P]. Sphere tracing advances t ← t + κ f(o + t d) (κ <= 1, safe because every scene SDF
is 1-Lipschitz, exact or a bound) until f < ε (a hit) or t > t_far (a miss). `sphere_trace` only
evaluates rays still marching; `sphere_trace_plain` evaluates every ray at every step and is the
reference it is tested and benchmarked against.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import NamedTuple

import torch

__all__ = ["Trace", "ray_box", "sphere_trace", "sphere_trace_plain", "refine_hits", "sdf_and_grad"]
__all__ += ["intra_op_threads"]

Sdf = Callable[[torch.Tensor], torch.Tensor]


@contextmanager
def intra_op_threads(n: int | None) -> Iterator[None]:
    """Run a block with `n` torch intra-op threads (None: leave the setting alone).

    The renderer defaults to 1: its tensors are small and many, and on a busy 2-core machine
    two threads made the default render ~10x slower (threads wait on each other every op).
    """
    old = torch.get_num_threads()
    if n is not None:
        torch.set_num_threads(n)
    try:
        yield
    finally:
        torch.set_num_threads(old)


class Trace(NamedTuple):
    t: torch.Tensor  # [R] distance along the ray (t_far on a miss)
    hit: torch.Tensor  # [R] bool
    steps: int  # SDF evaluations of the busiest ray (iterations of the loop)
    evals: int  # point evaluations of the SDF in total


def ray_box(
    origins: torch.Tensor, dirs: torch.Tensor, bbox: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """Slab test: t_near, t_far [R] of the ray segment inside bbox [2, 3]; t_near > t_far on a miss.

    t_near = max_axis min(t_lo, t_hi) clamped at 0, t_far = min_axis max(t_lo, t_hi), with
    t_lo = (lo - o) / d and t_hi = (hi - o) / d per axis.
    """
    inv = 1.0 / torch.where(dirs.abs() < 1e-12, torch.full_like(dirs, 1e-12), dirs)
    t_lo = (bbox[0] - origins) * inv  # [R, 3]
    t_hi = (bbox[1] - origins) * inv
    t_near = torch.minimum(t_lo, t_hi).max(dim=-1).values.clamp(min=0.0)
    t_far = torch.maximum(t_lo, t_hi).min(dim=-1).values
    return t_near, t_far


def sphere_trace(
    sdf: Sdf,
    origins: torch.Tensor,
    dirs: torch.Tensor,
    t_near: torch.Tensor,
    t_far: torch.Tensor,
    eps: float,
    max_steps: int = 256,
    step_scale: float = 0.95,
) -> Trace:
    """Sphere tracing that evaluates only the rays still marching (compacted each step).

    Rays with t_near >= t_far (missing the box) are never evaluated. A ray hits when
    f(o + t d) < eps; it misses when t exceeds t_far or after max_steps.
    """
    t = t_near.clone()
    hit = torch.zeros_like(t, dtype=torch.bool)
    idx = torch.nonzero(t_near < t_far).squeeze(-1)  # [A] ray indices of the working set
    o, d, ta, tf = origins[idx], dirs[idx], t[idx], t_far[idx]
    live = torch.ones_like(ta, dtype=torch.bool)  # marching rays within the working set
    steps = evals = 0
    while idx.numel() > 0 and steps < max_steps:
        f = sdf(o + ta[:, None] * d)  # [A]
        steps, evals = steps + 1, evals + idx.numel()
        done = live & (f < eps)
        ta = torch.where(live & ~done, ta + step_scale * f, ta)
        hit[idx[done]] = True
        live = live & ~done & (ta <= tf)
        n_live = int(live.sum())
        # Compact the working set only once a tenth of it has finished: the gathers cost as much
        # as evaluating a few finished rays again.
        if n_live < 0.9 * idx.numel():
            t[idx] = ta
            keep = torch.nonzero(live).squeeze(-1)
            idx, o, d, ta, tf = idx[keep], o[keep], d[keep], ta[keep], tf[keep]
            live = torch.ones_like(ta, dtype=torch.bool)
    t[idx] = ta
    miss = ~hit
    t[miss] = t_far[miss].clamp(min=0.0)
    return Trace(t, hit, steps, evals)


def sphere_trace_plain(
    sdf: Sdf,
    origins: torch.Tensor,
    dirs: torch.Tensor,
    t_near: torch.Tensor,
    t_far: torch.Tensor,
    eps: float,
    max_steps: int = 256,
    step_scale: float = 0.95,
) -> Trace:
    """Reference twin of `sphere_trace`: every ray is evaluated at every step (masked updates)."""
    t = t_near.clone()
    hit = torch.zeros_like(t, dtype=torch.bool)
    marching = t_near < t_far
    steps = evals = 0
    while bool(marching.any()) and steps < max_steps:
        f = sdf(origins + t[:, None] * dirs)
        steps, evals = steps + 1, evals + t.numel()
        done = marching & (f < eps)
        hit |= done
        marching = marching & ~done
        t = torch.where(marching, t + step_scale * f, t)
        marching = marching & (t <= t_far)
    miss = ~hit
    t[miss] = t_far[miss].clamp(min=0.0)
    return Trace(t, hit, steps, evals)


def sdf_and_grad(sdf: Sdf, points: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """f(p) [P] and its autograd gradient ∇f(p) [P, 3] (the unnormalised normal)."""
    with torch.enable_grad():
        p = points.detach().requires_grad_(True)
        f = sdf(p)
        (g,) = torch.autograd.grad(f.sum(), p) if p.shape[0] else (torch.zeros_like(p),)
    return f.detach(), g.detach()


def refine_hits(
    sdf: Sdf,
    origins: torch.Tensor,
    dirs: torch.Tensor,
    t: torch.Tensor,
    steps: int,
    max_move: float,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Safeguarded Newton steps along hit rays, then the gradient at the final point.

    Candidate t' = t - f / (∇f · d) where ∇f · d < -1e-3 and |t' - t| <= max_move; it is kept only
    if |f(t')| < |f(t)|, so grazing rays (small slope, poor linearisation) never get worse.
    Returns refined t [R] and ∇f [R, 3] at o + t d.
    """
    f, g = sdf_and_grad(sdf, origins + t[:, None] * dirs)
    for _ in range(steps):
        slope = (g * dirs).sum(dim=-1)
        ok = slope < -1e-3
        dt = (-f / torch.where(ok, slope, torch.full_like(slope, -1.0))).clamp(-max_move, max_move)
        cand = torch.where(ok, t + dt, t)
        f2, g2 = sdf_and_grad(sdf, origins + cand[:, None] * dirs)
        better = f2.abs() < f.abs()
        t, f, g = (
            torch.where(better, cand, t),
            torch.where(better, f2, f),
            torch.where(better[:, None], g2, g),
        )
    return t, g
