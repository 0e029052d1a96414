"""The SDF MLP's softplus, on the compiled kernel (kernels/softplus.cpp) where it runs.

torch's CPU softplus took about a fifth of a training step (docs/encoding.md, "The step around
the kernel"). `Softplus(beta, compiled=True)` computes torch's definition with the kernel for
float32 CPU inputs, forward and backward; a backward that is itself differentiated (the autograd
twin of analytic gradients, create_graph=True) takes torch's ops, so double backward works.
`compiled=False`, other dtypes, other devices and a machine without the kernels take
torch.nn.functional.softplus itself.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

import kernels

__all__ = ["Softplus"]


def _ops_for(z: Tensor):
    if z.device.type != "cpu" or z.dtype != torch.float32:
        return None
    return kernels.load("softplus")


class _CompiledSoftplus(torch.autograd.Function):
    @staticmethod
    def forward(ctx, z: Tensor, beta: float, threshold: float) -> Tensor:
        ctx.save_for_backward(z)
        ctx.beta, ctx.threshold = beta, threshold
        return kernels.load("softplus").forward(z, beta, threshold)

    @staticmethod
    def backward(ctx, grad: Tensor):
        (z,) = ctx.saved_tensors
        if torch.is_grad_enabled():  # create_graph: a differentiable backward, torch's ops
            t = z * ctx.beta
            slope = torch.where(t > ctx.threshold, torch.ones_like(t), torch.sigmoid(t))
            return grad * slope, None, None
        return kernels.load("softplus").backward(grad, z, ctx.beta, ctx.threshold), None, None


class Softplus(nn.Softplus):
    """nn.Softplus(beta, threshold) with the compiled kernel where it runs (see module doc)."""

    def __init__(self, beta: float = 1.0, threshold: float = 20.0, compiled: bool = True):
        super().__init__(beta, threshold)
        self.compiled = compiled

    def forward(self, z: Tensor) -> Tensor:
        if not self.compiled or _ops_for(z) is None:
            return super().forward(z)
        if torch.is_grad_enabled() and z.requires_grad:
            return _CompiledSoftplus.apply(z, float(self.beta), float(self.threshold))
        return kernels.load("softplus").forward(z, float(self.beta), float(self.threshold))

    def extra_repr(self) -> str:
        return f"{super().extra_repr()}, compiled={self.compiled}"
