"""The compiled path of the hash encoding (kernels/hashgrid.cpp) as autograd Functions.

Same results as `reference_encode` and `encode_jet` (parity tests in
tests/test_recon_encoding_compiled.py); what it covers and what it leaves to the fast path is in
docs/encoding.md, "The compiled kernel":

- `compiled_encode`: γ(x) for x without grad (numerical gradients, rendering, extraction), with a
  backward to the table; `groups` marks points n + k·N/G as one group (a sample and its taps);
- `compiled_jet`: γ(x) and ∂γ/∂x (analytic gradients in forward mode), backward to the table.

The x-gradient of γ with double backward (grad.analytic_impl=autograd, the twin) stays on the
fast path: the kernel has no derivative of its own backward.
"""

from __future__ import annotations

from functools import lru_cache

import torch
from torch import Tensor
from torch.autograd.function import once_differentiable

import kernels
from recon.levels import LevelSpec

__all__ = ["available", "compiled_encode", "compiled_jet", "supports"]

Specs = tuple[LevelSpec, ...]
MAX_FEATURES = 32  # the kernel's per-corner buffers (kMaxFeatures)


def _ops():
    return kernels.load("hashgrid")


def available() -> bool:
    """Whether the kernel is built (or can be built) here."""
    return _ops() is not None


def supports(x: Tensor, table: Tensor) -> bool:
    """Whether the kernel covers this call: CPU, float32/float64, at most 32 features."""
    return (
        x.device.type == "cpu"
        and table.device.type == "cpu"
        and x.dtype in (torch.float32, torch.float64)
        and x.dtype == table.dtype
        and table.shape[0] <= MAX_FEATURES
    )


@lru_cache(maxsize=64)
def _meta(specs: Specs) -> Tensor:
    """int64 [L, 4]: resolution, dense, size, offset per level (the kernel's level table)."""
    rows = [[s.resolution, int(s.dense), s.size, s.offset] for s in specs]
    return torch.tensor(rows, dtype=torch.int64).reshape(len(specs), 4)


class _Encode(torch.autograd.Function):
    @staticmethod
    def forward(ctx, x: Tensor, table: Tensor, specs: Specs, levels: int, groups: int) -> Tensor:
        meta = _meta(specs)
        ctx.save_for_backward(x)
        ctx.meta, ctx.groups, ctx.table_shape = meta, groups, table.shape
        return _ops().forward(x, table, meta, levels, groups)

    @staticmethod
    @once_differentiable
    def backward(ctx, grad_out: Tensor):
        (x,) = ctx.saved_tensors
        f, r = ctx.table_shape
        grad = _ops().backward(x, grad_out, ctx.meta, ctx.groups, f, r)
        return None, grad, None, None, None


class _Jet(torch.autograd.Function):
    @staticmethod
    def forward(ctx, x: Tensor, table: Tensor, specs: Specs, levels: int):
        meta = _meta(specs)
        ctx.save_for_backward(x)
        ctx.meta, ctx.table_shape = meta, table.shape
        return tuple(_ops().jet_forward(x, table, meta, levels))

    @staticmethod
    @once_differentiable
    def backward(ctx, grad_val: Tensor, grad_jac: Tensor):
        (x,) = ctx.saved_tensors
        f, r = ctx.table_shape
        grad = _ops().jet_backward(x, grad_val, grad_jac, ctx.meta, f, r)
        return None, grad, None, None


def compiled_encode(
    x: Tensor, table: Tensor, specs: list[LevelSpec], levels: int, groups: int = 1
) -> Tensor:
    """γ(x) [N, levels · F] of the first len(specs) levels (the rest zeros), x [N, 3] in [0, 1]^3
    (clamped) without grad; N must be a multiple of `groups`."""
    x = x.detach().contiguous()
    if torch.is_grad_enabled() and table.requires_grad:
        return _Encode.apply(x, table, tuple(specs), levels, groups)
    return _ops().forward(x, table.detach(), _meta(tuple(specs)), levels, groups)


def compiled_jet(
    x: Tensor, table: Tensor, specs: list[LevelSpec], levels: int
) -> tuple[Tensor, Tensor]:
    """γ(x) [N, levels · F] and ∂γ/∂x_a [3, N, levels · F] (zero along clamped axes and at
    inactive levels), differentiable w.r.t. the table."""
    x = x.detach().contiguous()
    if torch.is_grad_enabled() and table.requires_grad:
        return _Jet.apply(x, table, tuple(specs), levels)
    val, jac = _ops().jet_forward(x, table.detach(), _meta(tuple(specs)), levels)
    return val, jac
