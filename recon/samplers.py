"""Sampling strategies: where along each ray the SDF network is evaluated.

One contract (docs/recon.md, "Sampling"): a strategy is an `nn.Module` whose `update` does its
per-step upkeep (refresh a cached grid, rebuild the occupancy bits) and whose `forward` takes rays
and the SDF and returns `Samples`: the sections [start, end) to evaluate, which rays got any, and
whatever the strategy's losses need (the proposal cascade). `SurfaceModel.render` never branches
on the strategy. Its state (cached grids, proposal networks) lives in the module, so it is part of
the model's `state_dict` and of every checkpoint.

- `GridSampler` ("grid"): NeuS up-sampling weights of a cached SDF grid, optionally restricted to
  the cells of an occupancy grid (empty-space skipping, `sampling.occupancy`).
- `NeusSampler` ("neus"): NeuS's hierarchical up-sampling with network evaluations.
- `ProposalSampler` ("proposal"): MegaSurf's cascade of proposal density networks.

The last two take one interval per ray: with `sampling.occupancy` it is the span of the ray's
occupied cells, and rays that cross none get no samples.

The pure functions they use are in recon/placement.py and recon/occupancy.py.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import torch
from torch import Tensor, nn

from recon.config import PriorConfig, SamplingConfig
from recon.occupancy import occupancy_from_sdf_grid, occupied_sections, occupied_span
from recon.placement import SDFGrid, grid_samples, neus_samples, sections, stratified
from recon.proposal import ProposalLevel, ProposalNetwork, proposal_samples
from recon.schedule import StepState

__all__ = ["Samples", "Sampler", "GridSampler", "NeusSampler", "ProposalSampler", "make_sampler"]

SDFFn = Callable[[Tensor], Tensor]


class Samples(NamedTuple):
    starts: Tensor  # [K, S] sorted section starts along the kept rays
    deltas: Tensor  # [K, S] section lengths (starts + deltas <= next start; a gap is empty)
    rays: Tensor | None  # [K] the input rays that got samples (None: every ray, in order)
    proposal: list[ProposalLevel] | None = None  # the proposal cascade (ProposalSampler)
    # [K] bool: rays that cross occupied space, where rays are not compacted (CUDA: no sync);
    # the others render as empty space (None: all rays are valid)
    valid: Tensor | None = None

    @property
    def mids(self) -> Tensor:
        """[K, S] section midpoints, where the network is evaluated."""
        return self.starts + 0.5 * self.deltas

    @property
    def edges(self) -> Tensor:
        """[K, S + 1] section edges; only meaningful for gap-free samples (interlevel loss)."""
        return torch.cat([self.starts, self.starts[:, -1:] + self.deltas[:, -1:]], dim=-1)


def _contiguous(t: Tensor, far: Tensor, rays: Tensor | None = None) -> Samples:
    """Sections between consecutive samples, the last one ending at far (no gaps)."""
    _, deltas = sections(t, far)
    return Samples(t, deltas, rays)


class Sampler(nn.Module):
    """The strategy contract; see the module docstring."""

    def update(self, sdf: SDFFn, state: StepState, step: int, inv_s: Tensor, force: bool) -> None:
        """Per-step upkeep before sampling (default: none)."""

    def forward(  # noqa: D102 - documented in the subclasses
        self,
        origins: Tensor,  # [R, 3]
        dirs: Tensor,  # [R, 3]
        near: Tensor,  # [R]
        far: Tensor,  # [R]
        sdf: SDFFn,
        inv_s: Tensor,  # [] the current sharpness (detached)
        generator: torch.Generator | None,
        train: bool,
    ) -> Samples:
        raise NotImplementedError


class GridSampler(Sampler):
    """Importance samples from NeuS's up-sampling weights of a cached SDF grid (no network
    evaluation for the placement), plus stratified ones; with `occupancy`, both only inside the
    occupied cells, and rays that cross no occupied cell get no samples at all."""

    def __init__(self, cfg: SamplingConfig) -> None:
        super().__init__()
        self.cfg = cfg
        self.grid = SDFGrid(cfg.grid_resolution)
        g = cfg.grid_resolution - 1
        # all cells occupied until the first update after occupancy_start (the surface grows
        # from the initial sphere to the visual hull in the first steps)
        self.register_buffer("occupied", torch.ones(g, g, g, dtype=torch.bool), persistent=True)

    def update(self, sdf: SDFFn, state: StepState, step: int, inv_s: Tensor, force: bool) -> None:
        c = self.cfg
        if not (force or step % c.grid_every == 0):
            return
        self.grid.refresh(sdf)
        if c.occupancy and step >= c.occupancy_start:
            self.occupied = occupancy_from_sdf_grid(
                self.grid.values,
                c.occupancy_sharpness / torch.as_tensor(inv_s).clamp_min(1e-6),
                c.occupancy_dilation,
            )

    def forward(self, origins, dirs, near, far, sdf, inv_s, generator, train) -> Samples:
        c = self.cfg
        # the pdf is only as sharp as the network (inv_s) and the cached grid allow
        s = torch.as_tensor(inv_s).clamp(max=c.grid_max_inv_s)
        n = (c.uniform_samples, c.importance_samples, c.march_steps)
        with torch.no_grad():
            if not c.occupancy:
                return _contiguous(
                    grid_samples(self.grid, origins, dirs, near, far, *n, s, generator), far
                )
            compact = origins.device.type == "cpu"  # on CUDA a compaction would sync
            starts, ends, rays, valid = occupied_sections(
                self.grid, self.occupied, origins, dirs, near, far, *n, s, generator, compact
            )
        return Samples(starts, ends - starts, rays, valid=valid)


class NeusSampler(Sampler):
    """NeuS's hierarchical up-sampling: a coarse uniform pass, then rounds at inv_s = 64 * 2^i,
    each evaluating the network at its new samples (no gradient)."""

    def __init__(self, cfg: SamplingConfig) -> None:
        super().__init__()
        self.cfg = cfg
        # the cached SDF grid the occupancy grid is built from
        self.grid = GridSampler(cfg) if cfg.occupancy else None

    def update(self, sdf: SDFFn, state: StepState, step: int, inv_s: Tensor, force: bool) -> None:
        if self.grid is not None:
            self.grid.update(sdf, state, step, inv_s, force)

    def forward(self, origins, dirs, near, far, sdf, inv_s, generator, train) -> Samples:
        c = self.cfg
        rays, valid, origins, dirs, near, far = _occupied_span(self.grid, origins, dirs, near, far)
        n = (c.coarse_samples, c.importance_samples, c.upsample_rounds)
        t = neus_samples(sdf, origins, dirs, near, far, *n, generator)
        return _contiguous(t, far, rays)._replace(valid=valid)


def _occupied_span(grid: GridSampler | None, origins, dirs, near, far) -> tuple:
    """Samplers with one interval per ray: the rays that cross occupied space, over the span of
    their occupied cells (all rays, as they are, without an occupancy grid)."""
    if grid is None:
        return None, None, origins, dirs, near, far
    compact = origins.device.type == "cpu"  # on CUDA a compaction would sync
    with torch.no_grad():
        rays, near, far, valid = occupied_span(
            grid.occupied, origins, dirs, near, far, grid.cfg.march_steps, compact
        )
    if rays is not None:
        origins, dirs = origins[rays], dirs[rays]
    return rays, valid, origins, dirs, near, far


class ProposalSampler(Sampler):
    """MegaSurf's proposal cascade (recon/proposal.py): the last level's samples, plus optional
    importance samples from a cached SDF grid and stratified ones, sorted."""

    def __init__(self, cfg: SamplingConfig, prior: PriorConfig) -> None:
        super().__init__()
        self.cfg, self.counts = cfg, tuple(prior.proposal_samples)
        self.grid_samples = prior.grid_samples
        p = prior
        self.networks = nn.ModuleList(
            ProposalNetwork(
                p.proposal_levels, p.proposal_finest, p.proposal_log2_table, p.proposal_hidden
            )
            for _ in p.proposal_samples
        )
        # the cached SDF grid: for grid samples, and for the occupancy grid it is built from
        self.grid = GridSampler(cfg) if p.grid_samples > 0 or cfg.occupancy else None

    def update(self, sdf: SDFFn, state: StepState, step: int, inv_s: Tensor, force: bool) -> None:
        if self.grid is not None:
            self.grid.update(sdf, state, step, inv_s, force)

    def forward(self, origins, dirs, near, far, sdf, inv_s, generator, train) -> Samples:
        c = self.cfg
        # the cascade runs on the rays that cross occupied space, over that span
        grid = self.grid if c.occupancy else None
        rays, valid, origins, dirs, near, far = _occupied_span(grid, origins, dirs, near, far)
        args = (origins, dirs, near, far, self.counts, c.importance_samples, generator)
        levels = proposal_samples(self.networks, *args, grad=train)
        t = levels[-1].next_t
        if self.grid_samples > 0:
            s = torch.as_tensor(inv_s).clamp(max=c.grid_max_inv_s)
            with torch.no_grad():
                n = (0, self.grid_samples, c.march_steps)
                t_g = grid_samples(self.grid.grid, origins, dirs, near, far, *n, s, generator)
            t = torch.cat([t, t_g], dim=-1)
        if c.uniform_samples > 0:
            t = torch.cat([t, stratified(near, far, c.uniform_samples, generator)], dim=-1)
        t = torch.sort(t, dim=-1).values
        return _contiguous(t, far, rays)._replace(proposal=levels, valid=valid)


def make_sampler(cfg: SamplingConfig, prior: PriorConfig) -> Sampler:
    """The strategy of `sampling.mode`."""
    if cfg.mode == "grid":
        return GridSampler(cfg)
    if cfg.mode == "neus":
        return NeusSampler(cfg)
    if cfg.mode == "proposal":
        return ProposalSampler(cfg, prior)
    raise ValueError(f"unknown sampling.mode {cfg.mode!r}")
