"""The surface model: fields + learnable sharpness, and rendering of a batch of rays.

`SurfaceModel.render` places samples (recon/sampling.py), evaluates the SDF with its gradient and
Laplacian at the section midpoints and at extra points (recon/gradients.py), turns them into
opacities and composites colours (recon/rendering.py). All geometry is in the MLP frame.
"""

from __future__ import annotations

import math
from functools import partial
from typing import NamedTuple

import torch
from torch import Tensor, nn

from recon.config import Config
from recon.fields import Background, ColorNetwork, SDFNetwork
from recon.gradients import GradOut, sdf_grad_and_laplacian
from recon.proposal import ProposalLevel, ProposalNetwork, proposal_samples
from recon.rendering import composite, neus_alphas, volsdf_alphas, weights_from_alphas
from recon.sampling import SDFGrid, grid_samples, neus_samples, sections, stratified
from recon.schedule import StepState

__all__ = ["SurfaceModel", "RenderOut", "count_params"]


class RenderOut(NamedTuple):
    rgb: Tensor  # [R, 3]
    opacity: Tensor  # [R] sum of the weights
    depth: Tensor  # [R] expected distance (MLP frame)
    grad: Tensor  # [P, 3] SDF gradients at the ray samples, then the extra points
    laplacian: Tensor | None  # [P]
    weights: Tensor  # [R, S]
    mids: Tensor | None = None  # [R, S] sample distances (section midpoints)
    edges: Tensor | None = None  # [R, S + 1] section edges
    sample_rgb: Tensor | None = None  # [R, S, 3] colours of the samples (None: not computed)
    proposal: list[ProposalLevel] | None = None  # the proposal cascade (sampling.mode=proposal)


def count_params(module: nn.Module) -> int:
    """Number of trainable parameter values."""
    return sum(p.numel() for p in module.parameters() if p.requires_grad)


class SurfaceModel(nn.Module):
    """SDF network, colour network, background and log(inv_s) of one reconstruction."""

    def __init__(self, cfg: Config) -> None:
        super().__init__()
        self.cfg = cfg
        self.sdf_net = SDFNetwork(cfg.encoding, cfg.sdf)
        self.color_net = ColorNetwork(cfg.sdf.feature_dim, cfg.color, cfg.encoding.base_resolution)
        self.background = Background(cfg.background)
        self.log_inv_s = nn.Parameter(torch.tensor(math.log(cfg.render.init_inv_s)))
        pc = cfg.prior
        self.proposals = nn.ModuleList(
            [
                ProposalNetwork(
                    pc.proposal_levels,
                    pc.proposal_finest,
                    pc.proposal_log2_table,
                    pc.proposal_hidden,
                )
                for _ in pc.proposal_samples
            ]
            if cfg.sampling.mode == "proposal"
            else []
        )

    def inv_s(self) -> Tensor:
        return torch.exp(self.log_inv_s).clamp(1e-3, 1e6)

    def sdf(self, x: Tensor, active_levels: int | None = None) -> Tensor:
        return self.sdf_net.sdf(x, active_levels)

    def color_grid_levels(self, active_levels: int) -> int | None:
        """Active appearance-grid levels (None: all) for `active_levels` SDF levels."""
        if not self.cfg.color.grid_progressive:
            return None
        finest = self.sdf_net.encoding.resolutions[max(active_levels, 1) - 1]
        return self.color_net.grid_levels_upto(finest)

    def place_samples(
        self,
        origins: Tensor,  # [R, 3]
        dirs: Tensor,  # [R, 3]
        near: Tensor,  # [R]
        far: Tensor,  # [R]
        state: StepState,
        grid: SDFGrid | None,
        generator: torch.Generator | None,
    ) -> Tensor:
        """Sorted sample distances [R, S] from the configured sampler (no gradient)."""
        sc = self.cfg.sampling
        if sc.mode == "proposal":
            raise ValueError("sampling.mode=proposal places samples in render (proposal_levels)")
        with torch.no_grad():
            if sc.mode == "neus":
                fn = partial(self.sdf, active_levels=state.active_levels)
                n = (sc.coarse_samples, sc.importance_samples, sc.upsample_rounds)
                return neus_samples(fn, origins, dirs, near, far, *n, generator)
            if grid is None:
                raise ValueError("sampling.mode=grid needs an SDFGrid (see SDFGrid.refresh)")
            # the pdf is only as sharp as the network (inv_s) and the cached grid allow
            inv_s = min(float(self.inv_s()), sc.grid_max_inv_s)
            n = (sc.uniform_samples, sc.importance_samples, sc.march_steps)
            return grid_samples(grid, origins, dirs, near, far, *n, inv_s, generator)

    def render(
        self,
        origins: Tensor,  # [R, 3]
        dirs: Tensor,  # [R, 3]
        near: Tensor,  # [R]
        far: Tensor,  # [R]
        state: StepState,
        grid: SDFGrid | None = None,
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
        levels = None
        if self.cfg.sampling.mode == "proposal":
            sc = self.cfg.sampling
            counts = tuple(self.cfg.prior.proposal_samples)
            levels = proposal_samples(
                self.proposals,
                origins,
                dirs,
                near,
                far,
                counts,
                sc.importance_samples,
                generator,
                grad=train_proposal,
            )
            t = levels[-1].next_t
            if grid is not None and self.cfg.prior.grid_samples > 0:
                inv_s = min(float(self.inv_s().detach()), sc.grid_max_inv_s)
                with torch.no_grad():
                    t_g = grid_samples(
                        grid,
                        origins,
                        dirs,
                        near,
                        far,
                        0,
                        self.cfg.prior.grid_samples,
                        sc.march_steps,
                        inv_s,
                        generator,
                    )
                t = torch.cat([t, t_g], dim=-1)
            if sc.uniform_samples > 0:
                t_u = stratified(near, far, sc.uniform_samples, generator)
                t = torch.cat([t, t_u], dim=-1)
            t = torch.sort(t, dim=-1).values
        else:
            t = self.place_samples(origins, dirs, near, far, state, grid, generator)  # [R, S]
        mids, deltas = sections(t, far)
        pts = (origins[:, None] + dirs[:, None] * mids[..., None]).reshape(-1, 3)  # [R*S, 3]
        n_ray = pts.shape[0]
        if extra_points is not None:
            pts = torch.cat([pts, extra_points])
        gc = self.cfg.grad
        # eps is in encoding units ([0, 1]^3); the MLP frame [-1, 1]^3 is twice as large
        eps = 2.0 * state.eps

        def fn(x: Tensor) -> Tensor:
            return self.sdf_net(x, state.active_levels)

        if gc.mode == "analytic" and gc.analytic_impl == "forward":
            out, grad_, lap = self.sdf_net.jet(pts, state.active_levels, need_laplacian)
            g = GradOut(out[:, 0], grad_, lap, out[:, 1:])
        else:
            g = sdf_grad_and_laplacian(fn, pts, gc.mode, gc.taps, eps, need_laplacian, create_graph)
        sdf = g.sdf[:n_ray].reshape(r, -1)
        grad = g.grad[:n_ray].reshape(r, -1, 3)
        d = dirs[:, None].expand_as(grad)
        normals = grad / grad.norm(dim=-1, keepdim=True).clamp_min(1e-6)
        rgb = None
        if need_rgb:
            rgb = self.color_net(
                pts[:n_ray].reshape(r, -1, 3),
                normals,
                d,
                g.feature[:n_ray].reshape(r, grad.shape[1], -1),
                self.color_grid_levels(state.active_levels),
            )
        if self.cfg.render.density == "neus":
            cos = (d * grad).sum(-1)
            alphas = neus_alphas(sdf, cos, deltas, self.inv_s(), state.cos_anneal)
        else:
            alphas = volsdf_alphas(sdf, deltas, self.inv_s())
        weights, trans_end = weights_from_alphas(alphas)
        if rgb is None:
            color = origins.new_zeros(r, 3)
        else:
            color = composite(weights, rgb, trans_end, self.background(dirs))
        depth = (weights * mids).sum(-1)
        edges = torch.cat([t, (t[:, -1:] + deltas[:, -1:])], dim=-1)
        return RenderOut(
            color, weights.sum(-1), depth, g.grad, g.laplacian, weights, mids, edges, rgb, levels
        )
