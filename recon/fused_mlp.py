"""The fields' MLPs on the compiled fused kernel (kernels/mlp.cpp) where it runs.

`fused_mlp(parts, linears, activation, beta, threshold)` equals running `torch.cat(parts, -1)`
through the nn.Linear layers with the activation between them (softplus(beta, threshold) or
ReLU) and none after the last, for float32 CPU tensors, forward and backward to the inputs that
require grad and to every weight and bias. Its backward is not differentiable again: a graph
that needs double backward (x requiring grad with create_graph, the autograd twin of analytic
gradients) must use the torch layers, which `usable` tells. Parity with torch: tests/
test_recon_fused_mlp.py; why it is faster: docs/encoding.md, "The step around the kernel".
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import Tensor, nn
from torch.autograd.function import once_differentiable

import kernels

__all__ = ["RELU", "SOFTPLUS", "fused_mlp", "usable"]

SOFTPLUS, RELU = 0, 1


def usable(parts: Sequence[Tensor], linears: Sequence[nn.Linear]) -> bool:
    """Whether the kernel covers this call: float32 CPU tensors, and no input that would need a
    second derivative (an input requiring grad while x-gradients are taken twice is not
    detectable here, so any input requiring grad other than through the table is the caller's
    to exclude)."""
    tensors = [*parts, *(p for lin in linears for p in (lin.weight, lin.bias))]
    if any(t is None or t.device.type != "cpu" or t.dtype != torch.float32 for t in tensors):
        return False
    return kernels.load("mlp") is not None


class _FusedMLP(torch.autograd.Function):
    @staticmethod
    def forward(ctx, n_parts: int, activation: int, beta: float, threshold: float, *tensors):
        parts, params = list(tensors[:n_parts]), tensors[n_parts:]
        weights, biases = list(params[0::2]), list(params[1::2])
        ops = kernels.load("mlp")
        out, kept = ops.forward_train(parts, weights, biases, activation, beta, threshold)
        ctx.save_for_backward(*tensors, *kept)
        ctx.n_parts, ctx.n_tensors, ctx.act = n_parts, len(tensors), (activation, beta, threshold)
        return out

    @staticmethod
    @once_differentiable
    def backward(ctx, grad_out: Tensor):
        saved = ctx.saved_tensors
        n, m = ctx.n_parts, ctx.n_tensors
        parts, params, kept = list(saved[:n]), saved[n:m], list(saved[m:])
        weights, biases = list(params[0::2]), list(params[1::2])
        need = sum(1 << j for j in range(n) if ctx.needs_input_grad[4 + j])
        d_parts, d_w, d_b = kernels.load("mlp").backward(
            parts, grad_out, weights, biases, *ctx.act, need, kept
        )
        grads: list[Tensor | None] = [d if (need >> j) & 1 else None for j, d in enumerate(d_parts)]
        for w, b in zip(d_w, d_b):
            grads += [w, b]
        return (None, None, None, None, *grads)


def fused_mlp(
    parts: Sequence[Tensor],
    linears: Sequence[nn.Linear],
    activation: int,
    beta: float = 1.0,
    threshold: float = 20.0,
) -> Tensor:
    """MLP(cat(parts, -1)) [N, out] on the kernel (see the module doc); `usable` must hold."""
    params = [p for lin in linears for p in (lin.weight, lin.bias)]
    tensors = [p.contiguous() for p in parts] + params
    if torch.is_grad_enabled() and any(t.requires_grad for t in tensors):
        return _FusedMLP.apply(len(parts), activation, float(beta), float(threshold), *tensors)
    ws, bs = [lin.weight.detach() for lin in linears], [lin.bias.detach() for lin in linears]
    return kernels.load("mlp").forward(
        [p.detach() for p in tensors[: len(parts)]], ws, bs, activation, beta, threshold
    )
