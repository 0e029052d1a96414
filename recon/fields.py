"""The neural fields: hash-grid SDF MLP, colour MLP (IDR mode), background, and the world frame.

Frames: the dataset's bbox (padded, made cubic) maps to the MLP frame [-1, 1]^3, where the SDF
lives and the sphere initialisation is defined; the hash encoding sees (x + 1) / 2 in [0, 1]^3.
Distances in the MLP frame are world distances / `Frame.scale`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from torch import Tensor, nn

from recon.activations import Softplus
from recon.config import BackgroundConfig, ColorConfig, EncodingConfig, SDFConfig
from recon.encoding import HashGrid
from recon.fused_mlp import RELU, SOFTPLUS, fused_mlp, usable

__all__ = ["Frame", "SDFNetwork", "ColorNetwork", "Background", "geometric_init"]


@dataclass(frozen=True)
class Frame:
    """World <-> MLP frame: x_mlp = (x_world - center) / scale.

    `sphere` (MLP frame: centre x, y, z and radius), when set, is the region of interest inside
    the box (IDR/NeuS's unit sphere): the extracted mesh keeps only what lies inside it.
    """

    center: tuple[float, float, float]
    scale: float
    sphere: tuple[float, float, float, float] | None = None

    @classmethod
    def from_bbox(cls, bbox: np.ndarray, padding: float = 0.0) -> Frame:
        """The cube around `bbox` [2, 3], its half-edge enlarged by the relative `padding`."""
        bbox = np.asarray(bbox, dtype=np.float64)
        if bbox.shape != (2, 3) or not np.all(bbox[1] > bbox[0]):
            raise ValueError(f"bbox must be [2, 3] with max > min per axis, got {bbox.tolist()}")
        center = 0.5 * (bbox[0] + bbox[1])
        half = 0.5 * float(np.max(bbox[1] - bbox[0])) * (1.0 + padding)
        return cls(tuple(float(c) for c in center), half)

    @classmethod
    def for_dataset(cls, dataset: Any, padding: float = 0.0) -> Frame:
        """`from_bbox(dataset.bbox, padding)`; with a `dataset.sphere` [x, y, z, r] (world) the
        box is grown to hold the sphere's cube too, and the sphere is kept (MLP frame)."""
        if getattr(dataset, "sphere", None) is None:
            return cls.from_bbox(dataset.bbox, padding)
        c, r = np.asarray(dataset.sphere[:3], np.float64), float(dataset.sphere[3])
        box = np.asarray(dataset.bbox, dtype=np.float64)
        box = np.stack([np.minimum(box[0], c - r), np.maximum(box[1], c + r)])
        frame = cls.from_bbox(box, padding)
        centre = (c - np.asarray(frame.center)) / frame.scale
        return cls(frame.center, frame.scale, (*(float(x) for x in centre), r / frame.scale))

    def to_mlp(self, x: Tensor) -> Tensor:
        return (x - x.new_tensor(self.center)) / self.scale

    def to_world(self, x: Tensor) -> Tensor:
        return x * self.scale + x.new_tensor(self.center)


def geometric_init(layers: list[nn.Linear], radius: float, n_pos: int = 3) -> None:
    """SAL / IDR geometric initialisation: the MLP starts as f(x) ~ |x| - radius.

    Hidden layers: W ~ N(0, sqrt(2) / sqrt(out)), b = 0; the first layer's columns beyond the
    first n_pos (the hash features) start at 0, so the initial SDF ignores them (Neuralangelo);
    last layer: W ~ N(sqrt(pi) / sqrt(in), 1e-4), b = -radius.
    """
    for i, lin in enumerate(layers):
        if i == len(layers) - 1:
            nn.init.normal_(
                lin.weight, mean=math.sqrt(math.pi) / math.sqrt(lin.in_features), std=1e-4
            )
            nn.init.constant_(lin.bias, -radius)
            continue
        nn.init.normal_(lin.weight, 0.0, math.sqrt(2.0) / math.sqrt(lin.out_features))
        nn.init.zeros_(lin.bias)
        if i == 0:
            with torch.no_grad():
                lin.weight[:, n_pos:] = 0.0


class SDFNetwork(nn.Module):
    """f(x) and a geometry feature: MLP([x, gamma((x + 1) / 2)]) with softplus activations.

    forward(x [N, 3] MLP frame, active_levels) -> [N, 1 + feature_dim] (column 0 is the SDF).
    """

    def __init__(self, enc: EncodingConfig, cfg: SDFConfig) -> None:
        super().__init__()
        self.encoding = HashGrid(
            enc.levels,
            enc.features,
            enc.log2_table_size,
            enc.base_resolution,
            enc.finest_resolution,
            enc.impl,
        )
        dims = [3 + self.encoding.output_dim] + [cfg.hidden] * cfg.layers + [1 + cfg.feature_dim]
        self.layers = nn.ModuleList(nn.Linear(a, b) for a, b in zip(dims[:-1], dims[1:]))
        # the compiled softplus goes with the compiled hash grid (encoding.impl auto|compiled)
        self.act = Softplus(beta=cfg.softplus_beta, compiled=enc.impl in ("auto", "compiled"))
        geometric_init(list(self.layers), cfg.init_radius)
        self.feature_dim = cfg.feature_dim

    def forward(self, x: Tensor, active_levels: int | None = None, groups: int = 1) -> Tensor:
        """`groups`: see HashGrid.forward (points n + k·N/G lie together)."""
        gamma = self.encoding((x + 1.0) * 0.5, active_levels, groups)
        # the fused kernel has no second derivative: x requiring grad (the autograd twin of
        # analytic gradients) takes the torch layers
        x_grad = x.requires_grad and torch.is_grad_enabled()
        if self.act.compiled and not x_grad and usable([x, gamma], self.layers):
            beta, threshold = float(self.act.beta), float(self.act.threshold)
            return fused_mlp([x, gamma], list(self.layers), SOFTPLUS, beta, threshold)
        h = torch.cat([x, gamma], dim=-1)
        for lin in self.layers[:-1]:
            h = self.act(lin(h))
        return self.layers[-1](h)

    def jet(
        self, x: Tensor, active_levels: int | None = None, need_laplacian: bool = True
    ) -> tuple[Tensor, Tensor, Tensor | None]:
        """forward(x), ∇f [N, 3] and Δf [N] (or None) by forward-mode differentiation: exact
        analytic derivatives, equal to autograd's double backward (parity test), at about the
        cost of four forward passes, and differentiable by plain first-order backward.

        Per input axis a, the tangent t_a = ∂u/∂x_a and the second derivative s_a = ∂²u/∂x_a²
        are pushed through the layers: for u = [x, γ], t_a = [e_a, ∂γ/∂x_a] (the encoding's
        Jacobian, the chain factor 1/2 of (x + 1) / 2 included) and s_a = 0 (trilinear weights
        are linear along each axis); for z = W u + b then σ: t ← σ'(z) ⊙ W t,
        s ← σ''(z) ⊙ (W t)² + σ'(z) ⊙ W s, with softplus σ' = sigmoid(βz), σ'' = β σ'(1 − σ').
        ∇f = (W_out t_a)_0, Δf = Σ_a (W_out s_a)_0 (the trace of the Hessian).
        """
        gamma, jac = self.encoding.jet((x + 1.0) * 0.5, active_levels)  # [N, E], [3, N, E]
        eye = torch.eye(3, dtype=x.dtype, device=x.device)[:, None].expand(3, x.shape[0], 3)
        h = torch.cat([x, gamma], dim=-1)  # [N, D]
        t = torch.cat([eye, 0.5 * jac], dim=-1)  # [3, N, D]
        s = None
        beta = self.act.beta
        for lin in self.layers[:-1]:
            z = lin(h)  # [N, H]
            wt = t @ lin.weight.t()  # [3, N, H]
            # softplus' and softplus'', with torch's linear branch above the threshold
            linear = beta * z > self.act.threshold
            d1 = torch.where(linear, 1.0, torch.sigmoid(beta * z))
            if need_laplacian:
                d2 = torch.where(linear, 0.0, beta * d1 * (1.0 - d1))
                ws = 0.0 if s is None else s @ lin.weight.t()
                s = d2 * wt.square() + d1 * ws
            h, t = self.act(z), d1 * wt
        last = self.layers[-1]
        out = last(h)
        grad = (t @ last.weight[0]).t()  # [N, 3]
        lap = None
        if need_laplacian:
            lap = (s @ last.weight[0]).sum(0) if s is not None else x.new_zeros(x.shape[0])
        return out, grad, lap

    def sdf(self, x: Tensor, active_levels: int | None = None) -> Tensor:
        """The SDF alone. [N, 3] -> [N]"""
        return self.forward(x, active_levels)[:, 0]


class ColorNetwork(nn.Module):
    """IDR-mode radiance: c = sigmoid(MLP([x, n, d, feature(, gamma_c(x))])), n the unit normal,
    d the ray direction; gamma_c an optional appearance hash grid, separate from the SDF's, so
    that texture detail need not pass through (and perturb) the geometry features."""

    def __init__(
        self, feature_dim: int, cfg: ColorConfig, base_resolution: int = 16, impl: str = "auto"
    ) -> None:
        """`impl`: the appearance grid's implementation, the SDF encoding's (encoding.impl)."""
        super().__init__()
        self.grid: HashGrid | None = None
        extra = 0
        if cfg.grid_levels > 0:
            self.grid = HashGrid(
                cfg.grid_levels, cfg.grid_features, cfg.grid_log2_table_size, base_resolution,
                max(cfg.grid_finest_resolution, base_resolution), impl,
            )  # fmt: skip
            extra = self.grid.output_dim
        self.view_dependent = cfg.view_dependent
        self.fused = impl in ("auto", "compiled")  # the fused MLP goes with the compiled grid
        dims = [6 + 3 * cfg.view_dependent + feature_dim + extra] + [cfg.hidden] * cfg.layers + [3]
        layers: list[nn.Module] = []
        for i, (a, b) in enumerate(zip(dims[:-1], dims[1:])):
            layers.append(nn.Linear(a, b))
            if i < len(dims) - 2:
                layers.append(nn.ReLU())
        self.mlp = nn.Sequential(*layers)

    def grid_levels_upto(self, resolution: float | None) -> int | None:
        """Appearance-grid levels whose resolution is at most `resolution` (at least one);
        None (all levels) for None or without a grid."""
        if self.grid is None or resolution is None:
            return None
        return max(1, sum(r <= resolution * (1 + 1e-6) for r in self.grid.resolutions))

    def forward(
        self,
        x: Tensor,
        normals: Tensor,
        dirs: Tensor,
        feature: Tensor,
        grid_levels: int | None = None,  # active appearance-grid levels (None: all)
    ) -> Tensor:
        parts = [x, normals, dirs, feature] if self.view_dependent else [x, normals, feature]
        shape = x.shape[:-1]
        if self.grid is not None:
            enc = self.grid((x.reshape(-1, 3) + 1.0) * 0.5, grid_levels)
            parts.append(enc.reshape(*shape, enc.shape[-1]))  # explicit: shape may hold a 0
        linears = [m for m in self.mlp if isinstance(m, nn.Linear)]
        flat = [p.reshape(-1, p.shape[-1]) for p in parts]
        if self.fused and usable(flat, linears):
            out = fused_mlp(flat, linears, RELU)
            return torch.sigmoid(out).reshape(*shape, out.shape[-1])
        return torch.sigmoid(self.mlp(torch.cat(parts, dim=-1)))


class Background(nn.Module):
    """The colour a ray sees when it leaves the box: one learned colour, or an MLP of direction."""

    def __init__(self, cfg: BackgroundConfig) -> None:
        super().__init__()
        self.kind = cfg.kind
        if cfg.kind == "constant":
            self.logit = nn.Parameter(torch.zeros(3))
        else:
            self.mlp = nn.Sequential(nn.Linear(3, cfg.hidden), nn.ReLU(), nn.Linear(cfg.hidden, 3))

    def forward(self, dirs: Tensor) -> Tensor:  # [R, 3] -> [R, 3]
        if self.kind == "constant":
            return torch.sigmoid(self.logit).expand(dirs.shape[0], 3)
        return torch.sigmoid(self.mlp(dirs))
