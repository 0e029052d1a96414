"""SDF volume rendering: NeuS and VolSDF opacities, transmittance, compositing.

Pure functions over tensors with one vocabulary, as nerfacc's (docs/design.md, "Conventions"):
`sdf`, `cos`, `deltas`, `inv_s`, `alphas`, `weights`, `trans`. The renderer never sees a model.
Shapes: R rays, S samples.

docs/design.md, "Formulas": C(r) = sum_i T_i alpha_i c_i + T_end * background,
T_i = prod_{j<i} (1 - alpha_j), w_i = T_i alpha_i.
"""

from __future__ import annotations

import torch
from torch import Tensor

__all__ = [
    "neus_alphas",
    "volsdf_alphas",
    "laplace_cdf",
    "weights_from_alphas",
    "composite",
]


def neus_alphas(
    sdf: Tensor,  # [R, S] SDF at the sample (section midpoints)
    cos: Tensor,  # [R, S] dot(ray direction, SDF gradient)
    deltas: Tensor,  # [R, S] section lengths
    inv_s: Tensor | float,  # sharpness s
    cos_anneal: float = 1.0,
) -> Tensor:
    """NeuS opacity from section-end SDF estimates.

    iter_cos = -(relu(-cos/2 + 1/2) (1 - a) + relu(-cos) a)   (a = cos_anneal: from "always
    half-visible" at a = 0 to the true cos at a = 1, NeuS's anneal);
    f_prev = f - iter_cos delta / 2, f_next = f + iter_cos delta / 2;
    alpha = clip((Phi_s(f_prev) - Phi_s(f_next)) / Phi_s(f_prev), 0, 1), Phi_s(x) = sigmoid(s x).
    Example: f = 0 at a plane crossed head-on (cos = -1), delta = 2/s:
    alpha = (sigmoid(1) - sigmoid(-1)) / sigmoid(1) = 1 - e^-1 = 0.6321.
    """
    iter_cos = -(torch.relu(-cos * 0.5 + 0.5) * (1.0 - cos_anneal) + torch.relu(-cos) * cos_anneal)
    prev_cdf = torch.sigmoid((sdf - iter_cos * deltas * 0.5) * inv_s)
    next_cdf = torch.sigmoid((sdf + iter_cos * deltas * 0.5) * inv_s)
    # NeuS adds 1e-5 to numerator and denominator: no 0/0 where Phi_s(f_prev) underflows
    return ((prev_cdf - next_cdf + 1e-5) / (prev_cdf + 1e-5)).clamp(0.0, 1.0)


def laplace_cdf(x: Tensor, beta: Tensor | float) -> Tensor:
    """Psi_beta(x): CDF of a zero-mean Laplace distribution with scale beta.

    Psi(x) = exp(x / beta) / 2 for x <= 0, 1 - exp(-x / beta) / 2 for x > 0.
    """
    e = 0.5 * torch.exp(-x.abs() / beta)
    return torch.where(x <= 0, e, 1.0 - e)


def volsdf_alphas(
    sdf: Tensor,  # [R, S]
    deltas: Tensor,  # [R, S]
    inv_s: Tensor | float,  # 1 / beta
) -> Tensor:
    """VolSDF opacity: sigma = (1/beta) Psi_beta(-f), alpha = 1 - exp(-sigma delta), beta = 1/s.

    Example: on the surface (f = 0) sigma = s / 2, so with delta = 2/s alpha = 1 - e^-1 = 0.6321.
    """
    beta = 1.0 / inv_s
    sigma = laplace_cdf(-sdf, beta) / beta
    return 1.0 - torch.exp(-sigma * deltas)


def weights_from_alphas(alphas: Tensor) -> tuple[Tensor, Tensor]:
    """w_i = T_i alpha_i with T_i = prod_{j<i} (1 - alpha_j); also T_end = prod_j (1 - alpha_j).

    alphas [R, S] -> weights [R, S], trans_end [R]. Example: alphas (0.5, 0.5) give weights
    (0.5, 0.25) and T_end = 0.25.
    """
    ones = alphas.new_ones(alphas.shape[:-1] + (1,))
    trans = torch.cumprod(torch.cat([ones, 1.0 - alphas], dim=-1), dim=-1)  # [R, S + 1]
    return alphas * trans[..., :-1], trans[..., -1]


def composite(
    weights: Tensor,  # [R, S]
    values: Tensor,  # [R, S, C]
    trans_end: Tensor | None = None,  # [R]
    background: Tensor | None = None,  # [R, C] or [C]
) -> Tensor:
    """C(r) = sum_i w_i c_i (+ T_end * background). Returns [R, C]."""
    out = (weights[..., None] * values).sum(dim=-2)
    if background is not None:
        if trans_end is None:
            trans_end = 1.0 - weights.sum(dim=-1)
        out = out + trans_end[..., None] * background
    return out
