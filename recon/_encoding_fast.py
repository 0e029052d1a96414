"""Fast path of the hash encoding: all active levels in one batched op, fused backward.

The reference (recon/encoding.py) loops over levels and lets autograd record ~15 ops per level.
Here the corner rows and trilinear weights of a whole group of levels (the dense prefix and the
hashed suffix, see `level_specs`) come from one broadcast op each. What made it fast on CPU
(measured, docs/encoding.md):

- points innermost ([G, 8, N], the table stored feature-major [F, R]): every broadcast runs over
  long contiguous rows; with [N, G, 8, F] the tiny inner dims made it 1.0–3.1x slower;
- separability: the 8 corner rows are sums (dense) or XORs (hashed) of 2 per-axis terms per axis,
  and the 8 weights are products of 2 per-axis factors (1 − β, β);
- int32 index arithmetic where it cannot overflow (int64 multiplies do not vectorise): the hash
  only keeps the low log2 T bits, and (i · P) mod T = (i · (P mod T)) mod T, so with the primes
  reduced mod T every product stays below res · T < 2^31;
- one custom autograd Function for all levels: its backward allocates the table gradient once and
  adds into it with one index_add_ per feature:
  ∂L/∂table[f, r] = Σ_{(l, c, n): row = r} w_{l,c,n} · ∂L/∂γ_{l,f}(x_n).

When x requires grad (analytic gradients) the same ops run under autograd instead, which gives
d/dx and its double backward.
"""

from __future__ import annotations

from functools import lru_cache

import torch
from torch import Tensor

from recon.levels import HASH_PRIMES, LevelSpec

__all__ = ["fast_encode", "encode_jet", "index_dtype"]

Specs = tuple[LevelSpec, ...]


def index_dtype(specs: Specs) -> torch.dtype:
    """int32 when no index product or row can reach 2^31, else int64.

    Dense: rows < offset + (res+1)^3; hashed: i · (P mod T) <= res · (T − 1) per axis term.
    """
    total = specs[-1].offset + specs[-1].size
    terms = [s.resolution * (s.size - 1) for s in specs if not s.dense]
    return torch.int32 if max([total, *terms]) < 2**31 - 1 else torch.int64


@lru_cache(maxsize=64)
def _consts(specs: Specs, dtype: torch.dtype, device: torch.device) -> dict[str, Tensor]:
    """Per-level constants of one group of levels (all dense or all hashed)."""
    g = len(specs)
    res = torch.tensor([s.resolution for s in specs], dtype=torch.float32, device=device)
    if specs[0].dense:
        mult = [[1, s.resolution + 1, (s.resolution + 1) ** 2] for s in specs]
    else:
        # Reducing the primes mod T changes no kept bit (see the module docstring).
        mult = [[p % s.size for p in HASH_PRIMES] for s in specs]
    return {
        "res": res.view(g, 1, 1),
        "res_m1": (res - 1.0).view(g, 1, 1),
        "mult": torch.tensor(mult, dtype=dtype, device=device).view(g, 1, 3, 1),
        "offset": torch.tensor([s.offset for s in specs], dtype=dtype, device=device),
        "step": torch.tensor([0, 1], dtype=dtype, device=device).view(1, 2, 1, 1),
        "sign": torch.tensor([-1.0, 1.0], device=device).view(1, 2, 1, 1),
        "one_zero": torch.tensor([1.0, 0.0], device=device).view(1, 2, 1, 1),
    }


def _group_corners(xt: Tensor, specs: Specs, dtype: torch.dtype) -> tuple[Tensor, Tensor]:
    """Rows [G, 8, N] into the flat table and trilinear weights [G, 8, N] of one group.

    x_l = x · res_l,  i0 = min(floor(x_l), res_l − 1),  β = x_l − i0  (x in [0, 1], so i0 >= 0);
    corner (a, b, c) in {0,1}^3: w = w_a(β_x) w_b(β_y) w_c(β_z), w_0(β) = 1 − β, w_1(β) = β;
    row = offset_l + (dense: Σ_axes (i0 + bit) · stride | hashed: (⊕_axes (i0 + bit) · P) & (T−1)).
    """
    k = _consts(specs, dtype, xt.device)
    g, n = len(specs), xt.shape[1]
    xl = xt * k["res"]  # [G, 3, N]
    i0 = torch.minimum(torch.floor(xl.detach()), k["res_m1"])  # [G, 3, N]
    beta = (xl - i0)[:, None]  # [G, 1, 3, N]
    wa = k["one_zero"] + k["sign"] * beta  # [G, 2, 3, N]: (1 − β, β) per axis
    w = (wa[:, :, None, None, 0] * wa[:, None, :, None, 1]) * wa[:, None, None, :, 2]
    t = (i0.to(dtype)[:, None] + k["step"]) * k["mult"]  # [G, 2, 3, N]
    tx, ty, tz = t[:, :, None, None, 0], t[:, None, :, None, 1], t[:, None, None, :, 2]
    offset = k["offset"].view(g, 1, 1, 1, 1)
    if specs[0].dense:
        rows = (tx + ty) + (tz + offset)  # [G, 2, 2, 2, N]
    else:
        rows = (tx ^ ty) ^ tz  # [G, 2, 2, 2, N]
        rows &= specs[0].size - 1
        rows += offset
    return rows.view(g, 8, n), w.view(g, 8, n)


def _corners(xt: Tensor, specs: Specs) -> tuple[Tensor, Tensor]:
    """Rows and weights [L, 8, N] of all given levels (dense group, then hashed group)."""
    dtype = index_dtype(specs)
    groups = [tuple(s for s in specs if s.dense), tuple(s for s in specs if not s.dense)]
    parts = [_group_corners(xt, grp, dtype) for grp in groups if grp]
    if len(parts) == 1:
        return parts[0]
    return torch.cat([p[0] for p in parts]), torch.cat([p[1] for p in parts])


def _interpolate(table: Tensor, rows: Tensor, w: Tensor) -> Tensor:
    """γ[f, l, n] = Σ_c w[l, c, n] · table[f, rows[l, c, n]]: table [F, R] -> [F, L, N]."""
    f = table.shape[0]
    flat = rows.view(-1)
    if torch.is_grad_enabled() and (table.requires_grad or w.requires_grad):
        feats = table.index_select(1, flat)  # [F, L·8·N], differentiable
    else:
        feats = table.new_empty(f, flat.numel())  # one gather per feature: the fastest here
        for i in range(f):
            torch.index_select(table[i], 0, flat, out=feats[i])
    return (feats.view(f, *rows.shape) * w).sum(dim=2)  # [F, L, N]


class _FusedGrid(torch.autograd.Function):
    """γ [F, L, N] with a one-index_add_-per-feature backward w.r.t. the table (x: no grad)."""

    @staticmethod
    def forward(ctx, xt: Tensor, table: Tensor, specs: Specs) -> Tensor:
        with torch.no_grad():
            rows, w = _corners(xt, specs)  # [L, 8, N] each
            out = _interpolate(table, rows, w)  # [F, L, N]
        ctx.save_for_backward(rows, w)
        ctx.table_shape = table.shape
        return out

    @staticmethod
    def backward(ctx, grad_out: Tensor) -> tuple[None, Tensor, None]:
        rows, w = ctx.saved_tensors
        contrib = grad_out.contiguous()[:, :, None, :] * w  # [F, L, 8, N]
        grad_table = grad_out.new_zeros(ctx.table_shape)  # [F, R]
        flat = rows.view(-1)
        for i in range(ctx.table_shape[0]):
            grad_table[i].index_add_(0, flat, contrib[i].reshape(-1))
        return None, grad_table, None


def fast_encode(x: Tensor, table: Tensor, specs: list[LevelSpec]) -> Tensor:
    """Same result as `reference_encode(x, table, specs)`: [N, 3], table [F, R] -> [N, L·F]."""
    n, f = x.shape[0], table.shape[0]
    if not specs:
        return x.new_zeros(n, 0)
    xt = x.clamp(0.0, 1.0).t().contiguous()  # [3, N]: points innermost
    if x.requires_grad or not (table.requires_grad and torch.is_grad_enabled()):
        out = _interpolate(table, *_corners(xt, tuple(specs)))  # autograd: d/dx, double backward
    else:
        out = _FusedGrid.apply(xt, table, tuple(specs))  # [F, L, N]
    return out.permute(2, 1, 0).reshape(n, len(specs) * f)  # column l·F + f


def _group_jet(xt: Tensor, specs: Specs, dtype: torch.dtype) -> tuple[Tensor, Tensor, Tensor]:
    """Rows [G, 8, N], weights [G, 8, N] and their x-derivatives [3, G, 8, N] of one group.

    With w = w_a(β_x) w_b(β_y) w_c(β_z) and β = x · res − i0 (i0 locally constant),
    ∂w/∂x = res · w_a'(β_x) w_b(β_y) w_c(β_z), w_0' = −1, w_1' = +1 (and likewise for y, z).
    """
    rows, w = _group_corners(xt, specs, dtype)
    k = _consts(specs, dtype, xt.device)
    g, n = len(specs), xt.shape[1]
    xl = xt * k["res"]  # [G, 3, N]
    i0 = torch.minimum(torch.floor(xl), k["res_m1"])
    wa = k["one_zero"] + k["sign"] * (xl - i0)[:, None]  # [G, 2, 3, N]
    da = (k["sign"] * k["res"][:, None]).expand(g, 2, 3, n)  # [G, 2, 3, N]: ±res
    ax, ay, az = wa[:, :, None, None, 0], wa[:, None, :, None, 1], wa[:, None, None, :, 2]
    dx, dy, dz = da[:, :, None, None, 0], da[:, None, :, None, 1], da[:, None, None, :, 2]
    dw = torch.stack([dx * ay * az, ax * dy * az, ax * ay * dz]).view(3, g, 8, n)
    return rows, w, dw


def encode_jet(x: Tensor, table: Tensor, specs: list[LevelSpec]) -> tuple[Tensor, Tensor]:
    """γ(x) [N, L·F] and its Jacobian ∂γ/∂x_a as [3, N, L·F], differentiable w.r.t. the table.

    Exact within each cell (the trilinear weights are multilinear, so ∂²γ/∂x_a² = 0 there; the
    forward-mode analytic gradients of recon/fields.py rely on it). Outside [0, 1]^3 x is clamped,
    so the Jacobian is 0 there, as autograd gives for clamp.
    """
    n, f = x.shape[0], table.shape[0]
    if not specs:
        return x.new_zeros(n, 0), x.new_zeros(3, n, 0)
    xc = x.detach().clamp(0.0, 1.0)
    xt = xc.t().contiguous()  # [3, N]
    inside = ((x >= 0.0) & (x <= 1.0)).t().to(x.dtype)  # [3, N]
    dtype = index_dtype(tuple(specs))
    groups = [tuple(s for s in specs if s.dense), tuple(s for s in specs if not s.dense)]
    jets = [_group_jet(xt, grp, dtype) for grp in groups if grp]
    rows = torch.cat([j[0] for j in jets]) if len(jets) > 1 else jets[0][0]  # [L, 8, N]
    w = torch.cat([j[1] for j in jets]) if len(jets) > 1 else jets[0][1]
    dw = torch.cat([j[2] for j in jets], dim=1) if len(jets) > 1 else jets[0][2]  # [3, L, 8, N]
    dw = dw * inside[:, None, None, :]
    feats = table.index_select(1, rows.view(-1)).view(f, *rows.shape)  # [F, L, 8, N]
    val = (feats * w).sum(dim=2)  # [F, L, N]
    jac = (feats[None] * dw[:, None]).sum(dim=3)  # [3, F, L, N]
    levels = len(specs)
    return (
        val.permute(2, 1, 0).reshape(n, levels * f),
        jac.permute(0, 3, 2, 1).reshape(3, n, levels * f),
    )
