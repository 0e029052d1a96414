"""MegaSurf's cascade of proposal networks (Sec. 3.3, after mip-NeRF 360): small hash-grid
density fields that say where along a ray the geometry network's samples go.

    levels = proposal_samples(props, origins, dirs, near, far, (64, 32), gen)
    t = levels[-1].next_t          # where the SDF network is evaluated (plus stratified ones)

Level k evaluates its density at the sections of its samples, turns it into NeRF weights
w_i = T_i (1 - exp(-sigma_i delta_i)) and draws the next level's samples from them (inverse CDF,
no gradient through the placement). Each level keeps its sections and weights for L_prop
(stage 1, pulled towards the prior depth) and the interlevel loss (stage 2, bounding the
geometry network's weights).
"""

from __future__ import annotations

from typing import NamedTuple

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from recon.encoding import HashGrid
from recon.placement import sample_pdf, stratified
from recon.rendering import weights_from_alphas

__all__ = ["ProposalNetwork", "ProposalLevel", "proposal_samples", "edges_of"]


class ProposalNetwork(nn.Module):
    """Density sigma(x) >= 0 of points in the MLP frame [-1, 1]^3: hash grid + a tiny MLP."""

    def __init__(self, levels: int, finest: int, log2_table: int, hidden: int) -> None:
        super().__init__()
        base = max(4, min(16, finest))
        self.encoding = HashGrid(levels, 2, log2_table, base, max(finest, base))
        self.mlp = nn.Sequential(
            nn.Linear(self.encoding.output_dim, hidden), nn.ReLU(), nn.Linear(hidden, 1)
        )
        # start nearly empty (sigma ~ 0.05 everywhere): the first weights are spread along rays
        nn.init.constant_(self.mlp[-1].bias, -3.0)

    def forward(self, x: Tensor) -> Tensor:
        h = self.encoding(((x + 1.0) * 0.5).clamp(0.0, 1.0))
        return F.softplus(self.mlp(h)[..., 0])


class ProposalLevel(NamedTuple):
    t: Tensor  # [R, S] sorted sample distances of this level
    edges: Tensor  # [R, S + 1] their section edges (the last one at far)
    mids: Tensor  # [R, S] section midpoints (where the density was evaluated)
    weights: Tensor  # [R, S] NeRF weights of the sections
    next_t: Tensor  # [R, n_next] samples drawn from the weights (no gradient)


def edges_of(t: Tensor, far: Tensor) -> Tensor:
    """Section edges [R, S + 1] of sorted samples t [R, S]: each sample starts a section, the
    last one ends at far (recon.placement.sections' convention)."""
    return torch.cat([t, torch.maximum(far[:, None], t[:, -1:])], dim=-1)


def proposal_samples(
    props: nn.ModuleList,
    origins: Tensor,
    dirs: Tensor,
    near: Tensor,
    far: Tensor,
    counts: tuple[int, ...],
    n_final: int,
    generator: torch.Generator | None,
    grad: bool = True,
) -> list[ProposalLevel]:
    """Run the cascade: level k has counts[k] samples (level 0 stratified over [near, far]) and
    draws counts[k + 1] (n_final after the last) from its weights. `grad` = False evaluates the
    densities without autograd (frozen proposal, evaluation)."""
    if len(counts) != len(props):
        raise ValueError(f"{len(props)} proposal networks but {len(counts)} sample counts")
    t = stratified(near, far, counts[0], generator)
    out = []
    for k, prop in enumerate(props):
        edges = edges_of(t, far)
        deltas = (edges[:, 1:] - edges[:, :-1]).clamp_min(1e-6)
        mids = t + 0.5 * deltas
        pts = origins[:, None] + dirs[:, None] * mids[..., None]
        with torch.set_grad_enabled(grad and torch.is_grad_enabled()):
            sigma = prop(pts.reshape(-1, 3)).reshape(mids.shape)
            weights, _ = weights_from_alphas(1.0 - torch.exp(-sigma * deltas))
        n_next = counts[k + 1] if k + 1 < len(counts) else n_final
        with torch.no_grad():
            nxt = torch.sort(sample_pdf(edges, weights.detach(), n_next, generator), dim=-1).values
        out.append(ProposalLevel(t, edges, mids, weights, nxt))
        t = nxt
    return out
