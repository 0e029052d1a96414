"""The surface model: fields, learnable sharpness and a sampling strategy; rendering of rays.

`SurfaceModel.render` asks its sampler (recon/samplers.py) for sections along the rays, evaluates
the SDF with its gradient and Laplacian at the section midpoints and at extra points
(recon/gradients.py), turns them into opacities and composites colours (recon/rendering.py). Rays
the sampler gives no sections (empty space) see only the background. All geometry is in the MLP
frame. Each part gets its own config section, never the whole run config.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from functools import partial
from typing import NamedTuple

import torch
from torch import Tensor, nn
from torch.profiler import record_function

from recon.config import (
    BackgroundConfig,
    ColorConfig,
    Config,
    EncodingConfig,
    GradConfig,
    RenderConfig,
    SDFConfig,
)
from recon.fields import Background, ColorNetwork, SDFNetwork
from recon.gradients import GradOut, sdf_grad_and_laplacian
from recon.proposal import ProposalLevel
from recon.rendering import composite, neus_alphas, volsdf_alphas, weights_from_alphas
from recon.samplers import Sampler, make_sampler
from recon.schedule import StepState

__all__ = ["SurfaceModel", "RenderOut", "count_params"]


class RenderOut(NamedTuple):
    rgb: Tensor  # [R, 3]
    opacity: Tensor  # [R] sum of the weights
    depth: Tensor  # [R] expected distance (MLP frame)
    grad: Tensor  # [P, 3] SDF gradients at the ray samples, then the extra points
    laplacian: Tensor | None  # [P]
    weights: Tensor  # [K, S] of the K rays that got samples
    mids: Tensor | None = None  # [K, S] sample distances (section midpoints)
    edges: Tensor | None = None  # [K, S + 1] section edges (gap-free samplers)
    sample_rgb: Tensor | None = None  # [K, S, 3] colours of the samples (None: not computed)
    proposal: list[ProposalLevel] | None = None  # the proposal cascade (sampling.mode=proposal)
    rays: Tensor | None = None  # [K] which of the R rays got samples (None: all, in order)
    valid: Tensor | None = None  # [R] bool: rays through occupied space, where not compacted

    def per_sample_rays(self, x: Tensor) -> Tensor:
        """A per-ray tensor [R, ...] restricted to the K rays that got samples."""
        return x if self.rays is None else x[self.rays]


def count_params(module: nn.Module) -> int:
    """Number of trainable parameter values."""
    return sum(p.numel() for p in module.parameters() if p.requires_grad)


class SurfaceModel(nn.Module):
    """SDF network, colour network, background, log(inv_s) and the sampling strategy."""

    def __init__(
        self,
        encoding: EncodingConfig,
        sdf: SDFConfig,
        color: ColorConfig,
        background: BackgroundConfig,
        render: RenderConfig,
        grad: GradConfig,
        sampler: Callable[[], Sampler],
    ) -> None:
        """`sampler` builds the sampling strategy; it is called last, so that the fields are
        initialised from the same random stream whatever the strategy."""
        super().__init__()
        self.grad_cfg, self.density, self.color_progressive = (
            grad,
            render.density,
            color.grid_progressive,
        )
        self.sdf_net = SDFNetwork(encoding, sdf)
        self.color_net = ColorNetwork(
            sdf.feature_dim, color, encoding.base_resolution, encoding.impl
        )
        self.background = Background(background)
        self.log_inv_s = nn.Parameter(torch.tensor(math.log(render.init_inv_s)))
        self.sampler = sampler()

    @classmethod
    def from_config(cls, cfg: Config) -> SurfaceModel:
        """The model of a run config: each part gets its own section."""
        return cls(
            cfg.encoding, cfg.sdf, cfg.color, cfg.background, cfg.render, cfg.grad,
            partial(make_sampler, cfg.sampling, cfg.prior),
        )  # fmt: skip

    def inv_s(self) -> Tensor:
        return torch.exp(self.log_inv_s).clamp(1e-3, 1e6)

    def sdf(self, x: Tensor, active_levels: int | None = None) -> Tensor:
        return self.sdf_net.sdf(x, active_levels)

    def color_grid_levels(self, active_levels: int) -> int | None:
        """Active appearance-grid levels (None: all) for `active_levels` SDF levels."""
        if not self.color_progressive:
            return None
        finest = self.sdf_net.encoding.resolutions[max(active_levels, 1) - 1]
        return self.color_net.grid_levels_upto(finest)

    def update_sampler(self, state: StepState, step: int, force: bool = False) -> None:
        """The sampler's per-step upkeep (cached SDF grid, occupancy) at `step`."""
        sdf = partial(self.sdf, active_levels=state.active_levels)
        self.sampler.update(sdf, state, step, self.inv_s().detach(), force)

    def render(
        self,
        origins: Tensor,  # [R, 3]
        dirs: Tensor,  # [R, 3]
        near: Tensor,  # [R]
        far: Tensor,  # [R]
        state: StepState,
        generator: torch.Generator | None = None,
        extra_points: Tensor | None = None,  # [E, 3] e.g. uniform points for the eikonal loss
        need_laplacian: bool = False,
        create_graph: bool = True,
        need_rgb: bool = True,
        train_proposal: bool = False,
    ) -> RenderOut:
        """Volume-render rays: C(r) = sum_i T_i alpha_i c_i + T_end * background.

        need_rgb = False skips the colour network and the background (MegaSurf's stage 1: rgb
        is zeros); train_proposal keeps the proposal densities in the autograd graph."""
        r = origins.shape[0]
        sdf_fn = partial(self.sdf, active_levels=state.active_levels)
        inv_s = self.inv_s().detach()  # a tensor: no host-device sync on CUDA
        with record_function("sampling"):
            s = self.sampler(origins, dirs, near, far, sdf_fn, inv_s, generator, train_proposal)
        o, d_ray = (origins, dirs) if s.rays is None else (origins[s.rays], dirs[s.rays])
        mids, deltas = s.mids, s.deltas
        k, n_s = mids.shape  # explicit sizes: a chunk may have no ray through occupied space
        pts = (o[:, None] + d_ray[:, None] * mids[..., None]).reshape(-1, 3)  # [K*S, 3]
        n_ray = pts.shape[0]
        if extra_points is not None:
            pts = torch.cat([pts, extra_points])
        with record_function("sdf_and_derivatives"):
            g = self._sdf_and_derivatives(pts, state, need_laplacian, create_graph)
        sdf = g.sdf[:n_ray].reshape(k, n_s)
        grad = g.grad[:n_ray].reshape(k, n_s, 3)
        d = d_ray[:, None].expand_as(grad)
        rgb = None
        if need_rgb:
            with record_function("color"):
                normals = grad / grad.norm(dim=-1, keepdim=True).clamp_min(1e-6)
                rgb = self.color_net(
                    pts[:n_ray].reshape(k, n_s, 3),
                    normals,
                    d,
                    g.feature[:n_ray].reshape(k, n_s, g.feature.shape[-1]),
                    self.color_grid_levels(state.active_levels),
                )
        if self.density == "neus":
            cos = (d * grad).sum(-1)
            alphas = neus_alphas(sdf, cos, deltas, self.inv_s(), state.cos_anneal)
        else:
            alphas = volsdf_alphas(sdf, deltas, self.inv_s())
        if s.valid is not None:  # uncompacted rays through empty space: no opacity at all
            alphas = alphas * s.valid[:, None].to(alphas.dtype)
        weights, trans_end = weights_from_alphas(alphas)
        opacity, depth = weights.sum(-1), (weights * mids).sum(-1)
        if rgb is None:
            color = origins.new_zeros(r, 3)
        else:
            bg = self.background(dirs)
            color = composite(weights, rgb, trans_end, bg if s.rays is None else bg[s.rays])
            if s.rays is not None:  # rays through empty space see the background only
                color = bg.index_copy(0, s.rays, color)
        if s.rays is not None:
            opacity = origins.new_zeros(r).index_copy(0, s.rays, opacity)
            depth = origins.new_zeros(r).index_copy(0, s.rays, depth)
        return RenderOut(
            color, opacity, depth, g.grad, g.laplacian, weights, mids, s.edges, rgb, s.proposal,
            s.rays, s.valid,
        )  # fmt: skip

    def _sdf_and_derivatives(
        self, pts: Tensor, state: StepState, need_laplacian: bool, create_graph: bool
    ) -> GradOut:
        """SDF, gradient, Laplacian and geometry feature at pts [P, 3] by the configured mode."""
        gc = self.grad_cfg
        if gc.mode == "analytic" and gc.analytic_impl == "forward":
            out, grad_, lap = self.sdf_net.jet(pts, state.active_levels, need_laplacian)
            return GradOut(out[:, 0], grad_, lap, out[:, 1:])
        # eps is in encoding units ([0, 1]^3); the MLP frame [-1, 1]^3 is twice as large
        eps = 2.0 * state.eps

        def fn(x: Tensor, groups: int = 1) -> Tensor:
            return self.sdf_net(x, state.active_levels, groups)

        return sdf_grad_and_laplacian(
            fn, pts, gc.mode, gc.taps, eps, need_laplacian, create_graph, grouped=True
        )
