"""The training objective: the core loss, plus loss terms that plug in (MegaSurf's prior).

Core (Neuralangelo): L = L_rgb + w_eik L_eik + w_curv(step) L_curv (+ w_mask L_mask with masks),
over one rendered batch (docs/recon.md, "Losses"). A plug-in (`LossTerm`) may switch core terms
off for a step, ask the renderer for what it needs, and add weighted terms of its own; the
training loop only sums what it is given, so it has no MegaSurf branch:

- `PriorTerms` (prior.enabled): stage 1 trains geometry on the MVS prior alone,
  L = w_prop L_prop + w_curv L_curv (+ w_eik L_eik), without colour; stage 2 is the core loss
  + w_nocc L_nocc, with the proposal networks following the geometry by the interlevel loss
  unless they are frozen (MegaSurf Eq. 7 and 8).
- The proposal sampler's interlevel loss (mip-NeRF 360), when sampling.mode=proposal.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import torch
from torch import Tensor

from recon.config import Config, PriorConfig
from recon.losses import (
    curvature_loss,
    eikonal_loss,
    interlevel_loss,
    mask_loss,
    nocc_loss,
    prop_loss,
    rgb_loss,
)
from recon.model import RenderOut
from recon.rays import RayBatch
from recon.schedule import StepState

__all__ = ["RenderNeeds", "StepLoss", "LossTerm", "PriorTerms", "Objective"]


@dataclass(frozen=True)
class RenderNeeds:
    """What the step's render must give: colours (off: MegaSurf's stage 1) and gradients to the
    proposal networks (off: frozen, or no proposal sampler)."""

    rgb: bool = True
    train_proposal: bool = False


@dataclass
class StepLoss:
    """One step's loss: the named terms (unweighted), their weighted sum, the per-ray errors for
    error-guided ray sampling, the photometric MSE for the training PSNR (None: no colour this
    step), and the share of drawn rays that reached occupied space (None: all do)."""

    terms: dict[str, Tensor]
    total: Tensor
    ray_err: Tensor  # [R]
    mse: Tensor | None = None
    hit: float | Tensor | None = None
    weights: dict[str, float] = field(default_factory=dict)


class LossTerm(Protocol):
    """A plug-in of the objective."""

    def needs(self, state: StepState, needs: RenderNeeds) -> RenderNeeds:
        """The render's needs at this step, given the core's."""

    def core_terms(self, state: StepState) -> frozenset[str]:
        """Which core terms are on at this step ("rgb", "eikonal", "curvature", "mask")."""

    def combine(
        self,
        core: dict[str, tuple[float, Tensor]],
        out: RenderOut,
        batch: RayBatch,
        state: StepState,
    ) -> dict[str, tuple[float, Tensor]]:
        """The step's weighted terms, name -> (weight, value), from the core's and its own, in
        the order they are summed."""  # fmt: skip

    def interlevel_weight(self, state: StepState) -> float:
        """The proposal networks' interlevel loss weight at this step (0: off)."""


CORE = frozenset({"rgb", "eikonal", "curvature", "mask"})


class PriorTerms:
    """MegaSurf's prior losses; `eps` is the buffer around the prior depth in the MLP frame."""

    def __init__(self, cfg: PriorConfig, eps: float) -> None:
        self.cfg, self.eps = cfg, eps

    def _frozen(self, state: StepState) -> bool:
        return self.cfg.freeze_proposal and state.stage == 2

    def needs(self, state: StepState, needs: RenderNeeds) -> RenderNeeds:
        return RenderNeeds(
            rgb=state.stage != 1, train_proposal=needs.train_proposal and not self._frozen(state)
        )

    def core_terms(self, state: StepState) -> frozenset[str]:
        if state.stage == 1:  # Eq. 7 has no eikonal term; stage1_eikonal adds it (docs/recon.md)
            return frozenset({"curvature", "eikonal"} if self.cfg.stage1_eikonal else {"curvature"})
        return CORE

    def combine(self, core, out, batch, state) -> dict[str, tuple[float, Tensor]]:
        prior_t = None if batch.prior_t is None else out.per_sample_rays(batch.prior_t)  # [K]
        has = None if prior_t is None else torch.isfinite(prior_t)
        if state.stage == 1:  # Eq. 7: L_prop over every proposal level and the geometry's weights
            prop = out.weights.new_zeros(())
            if has is not None and bool(has.any()):
                t_p = prior_t[has]
                levels = [(lv.mids, lv.weights) for lv in out.proposal or []]
                levels.append((out.mids, out.weights))
                prop = sum(prop_loss(m[has], w[has], t_p, self.eps) for m, w in levels)
            return {"prop": (self.cfg.prop_weight, prop), "curvature": core["curvature"],
                    "eikonal": core["eikonal"]}  # fmt: skip
        terms = dict(core)
        if has is not None and self.cfg.nocc_weight > 0:  # Eq. 8
            value = nocc_loss(
                out.mids[has], out.weights[has], out.sample_rgb[has], prior_t[has], self.eps
            )
            terms["nocc"] = (self.cfg.nocc_weight, value)
        return terms

    def interlevel_weight(self, state: StepState) -> float:
        if state.stage == 1 or self._frozen(state):
            return 0.0
        return self.cfg.interlevel_weight


class Objective:
    """The core loss with its plug-ins, for one run config."""

    def __init__(self, cfg: Config, prior_eps: float = 0.0) -> None:
        self.loss, self.grad_mode = cfg.loss, cfg.grad.mode
        self.proposal = cfg.sampling.mode == "proposal"
        self.plugins: list[LossTerm] = (
            [PriorTerms(cfg.prior, prior_eps)] if cfg.prior.enabled else []
        )

    def needs(self, state: StepState) -> RenderNeeds:
        needs = RenderNeeds(rgb=True, train_proposal=self.proposal)
        for p in self.plugins:
            needs = p.needs(state, needs)
        return needs

    def need_laplacian(self, state: StepState) -> bool:
        """Numerical gradients give the Laplacian with their taps; analytic ones only for
        curvature (forward-mode jets or a third backward)."""
        return self.grad_mode == "numerical" or state.curvature_weight > 0

    def _core(self, out: RenderOut, batch: RayBatch, state: StepState, on: frozenset[str]):
        lc, zero = self.loss, out.weights.new_zeros(())
        curv = curvature_loss(out.laplacian) if self.need_laplacian(state) else zero
        core: dict[str, tuple[float, Tensor]] = {}
        if "rgb" in on:
            core["rgb"] = (1.0, rgb_loss(out.rgb, batch.rgb, lc.rgb))
        core["eikonal"] = (lc.eikonal_weight, eikonal_loss(out.grad) if "eikonal" in on else zero)
        core["curvature"] = (state.curvature_weight, curv)
        if "mask" in on and lc.mask_weight > 0 and batch.mask is not None:
            core["mask"] = (lc.mask_weight, mask_loss(out.opacity, batch.mask))
        return core

    def __call__(self, out: RenderOut, batch: RayBatch, state: StepState) -> StepLoss:
        on = CORE
        for p in self.plugins:
            on = on & p.core_terms(state)
        weighted = self._core(out, batch, state, on)
        for p in self.plugins:
            weighted = p.combine(weighted, out, batch, state)
        w_inter = self.plugins[-1].interlevel_weight(state) if self.plugins else 1.0
        if out.proposal and w_inter > 0:  # the proposal sampler follows the geometry
            inter = sum(
                interlevel_loss(out.edges, out.weights, lv.edges, lv.weights) for lv in out.proposal
            )
            weighted["interlevel"] = (w_inter, inter)
        return StepLoss(
            {k: v for k, (_, v) in weighted.items()}, _weighted_sum(weighted),
            self._ray_err(out, batch, on), _mse(out, batch, on), _hit(out, batch),
            {k: w for k, (w, _) in weighted.items()},
        )  # fmt: skip

    def _ray_err(self, out: RenderOut, batch: RayBatch, on: frozenset[str]) -> Tensor:
        """[R] each ray's last error, for error-guided ray sampling (rays.py)."""
        if "rgb" not in on:
            return torch.zeros(len(batch), device=out.weights.device)
        err = (out.rgb - batch.rgb).abs().mean(-1).detach()
        if "mask" in on and self.loss.mask_weight > 0 and batch.mask is not None:
            err = err + (out.opacity.detach() - batch.mask.float()).abs()
        return err


def _mse(out: RenderOut, batch: RayBatch, on: frozenset[str]) -> Tensor | None:
    return (out.rgb.detach() - batch.rgb).square().mean() if "rgb" in on else None


def _hit(out: RenderOut, batch: RayBatch) -> float | Tensor | None:
    """The share of drawn rays that reached occupied space (a tensor where rays stay in place:
    no host-device sync)."""
    if out.rays is not None:
        return len(out.rays) / max(len(batch), 1)
    if out.valid is not None:
        return out.valid.float().mean()
    return None


def _weighted_sum(weighted: dict[str, tuple[float, Tensor]]) -> Tensor:
    """sum_k w_k L_k in the dict's order; a leading weight of 1 is not multiplied (the same
    float sum as the loop always made)."""
    (w0, v0), *rest = weighted.values()
    total = v0 if w0 == 1.0 else w0 * v0
    for w, v in rest:
        total = total + w * v
    return total
