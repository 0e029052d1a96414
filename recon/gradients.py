"""SDF gradients and Laplacians, analytic (autograd) or numerical (finite differences).

One function, one return type: `sdf_grad_and_laplacian(fn, x, mode, taps, eps, need_laplacian)`
-> GradOut(sdf [N], grad [N, 3], laplacian [N] | None, feature [N, F]). `fn` maps points [N, 3] to
[N] (an SDF) or [N, 1 + F] (SDF first, then a feature vector, evaluated at x only).

Numerical formulas (docs/design.md, "Formulas"):
- 6 taps: df/dx_a = (f(x + eps e_a) - f(x - eps e_a)) / 2 eps;
  Lap f = sum_a (f(x + eps e_a) + f(x - eps e_a) - 2 f(x)) / eps^2.
- 4 taps (tetrahedron): offsets eps' k, eps' = eps / sqrt(3), k in {(1,-1,-1), (-1,-1,1),
  (-1,1,-1), (1,1,1)}; grad f = sum_k k f(x + eps' k) / 4 eps';
  Lap f = (sum_k f(x + eps' k) / 2 - 2 f(x)) / eps'^2.
Because sum_k k k^T = 4 I and sum_k k = 0 both 4-tap estimates are exact on linear functions and
the Laplacian on quadratics; but sum_k k_x k_y k_z = 4, so the 4-tap gradient carries an O(eps)
error eps' H_yz (from mixed second derivatives) and the Laplacian an O(eps) error 2 eps' f_xyz.
The 6-tap estimates are O(eps^2). Analytic: autograd with create_graph (double backward); the
Laplacian is the trace of the Hessian, sum_a d^2 f / dx_a^2 (three more backward passes), not
1^T H 1.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Literal, NamedTuple

import torch
from torch import Tensor

__all__ = ["GradOut", "sdf_grad_and_laplacian", "tetra_offsets", "axis_offsets"]

SDFFn = Callable[[Tensor], Tensor]


class GradOut(NamedTuple):
    sdf: Tensor  # [N]
    grad: Tensor  # [N, 3]
    laplacian: Tensor | None  # [N], None unless asked for
    feature: Tensor  # [N, F] (F = 0 when fn returns the SDF only)


def tetra_offsets(dtype: torch.dtype = torch.float32, device: str | torch.device = "cpu") -> Tensor:
    """The 4 tetrahedron directions k (entries +-1, |k| = sqrt 3). [4, 3]"""
    k = [[1.0, -1.0, -1.0], [-1.0, -1.0, 1.0], [-1.0, 1.0, -1.0], [1.0, 1.0, 1.0]]
    return torch.tensor(k, dtype=dtype, device=device)


def axis_offsets(dtype: torch.dtype = torch.float32, device: str | torch.device = "cpu") -> Tensor:
    """The 6 axis directions +e_x, -e_x, +e_y, -e_y, +e_z, -e_z. [6, 3]"""
    eye = torch.eye(3, dtype=dtype, device=device)
    return torch.stack([eye[0], -eye[0], eye[1], -eye[1], eye[2], -eye[2]])


def _split(out: Tensor) -> tuple[Tensor, Tensor]:
    if out.dim() == 1:
        return out, out.new_zeros(out.shape[0], 0)
    return out[:, 0], out[:, 1:]


def _numerical(
    fn: SDFFn, x: Tensor, taps: int, eps: float, need_laplacian: bool, grouped: bool
) -> GradOut:
    n = x.shape[0]
    if taps == 4:
        step = eps / math.sqrt(3.0)
        dirs = tetra_offsets(x.dtype, x.device)  # [4, 3]
    elif taps == 6:
        step = eps
        dirs = axis_offsets(x.dtype, x.device)  # [6, 3]
    else:
        raise ValueError(f"grad.taps must be 4 or 6, got {taps!r}")
    pts = torch.cat([x, (x[None] + step * dirs[:, None]).reshape(-1, 3)])  # [(1+T) N, 3]
    # point n's taps are rows n + k·N: a grouped fn may share work within each group
    sdf_all, feat_all = _split(fn(pts, groups=1 + len(dirs)) if grouped else fn(pts))
    sdf, tap_sdf = sdf_all[:n], sdf_all[n:].reshape(len(dirs), n)  # [N], [T, N]
    # grad is made [N, 3] row-major: a transposed [3, N] view made every later op on the
    # gradients (normals, the eikonal norm, their backward) stride across N, 3-4x slower
    if taps == 4:
        grad = (tap_sdf.T @ dirs) / (4.0 * step)  # [N, 3]
        lap = (tap_sdf.sum(0) / 2.0 - 2.0 * sdf) / step**2 if need_laplacian else None
    else:
        grad = (tap_sdf[0::2] - tap_sdf[1::2]).T.contiguous() / (2.0 * step)  # [N, 3]
        lap = (tap_sdf.sum(0) - 6.0 * sdf) / step**2 if need_laplacian else None
    return GradOut(sdf, grad, lap, feat_all[:n])


def _analytic(fn: SDFFn, x: Tensor, need_laplacian: bool, create_graph: bool) -> GradOut:
    with torch.enable_grad():
        xg = x.detach().requires_grad_(True)
        sdf, feat = _split(fn(xg))
        keep = create_graph or need_laplacian
        (grad,) = torch.autograd.grad(sdf.sum(), xg, create_graph=keep)
        lap = None
        if need_laplacian:
            # trace of the Hessian: one backward pass per axis, keeping the diagonal entry
            diag = [
                torch.autograd.grad(grad[:, a].sum(), xg, create_graph=create_graph)[0][:, a]
                for a in range(3)
            ]
            lap = torch.stack(diag, dim=0).sum(0)
    if not create_graph:
        sdf, grad, feat = sdf.detach(), grad.detach(), feat.detach()
    return GradOut(sdf, grad, lap, feat)


def sdf_grad_and_laplacian(
    fn: SDFFn,
    x: Tensor,  # [N, 3]
    mode: Literal["numerical", "analytic"] = "numerical",
    taps: int = 4,
    eps: float = 1e-3,
    need_laplacian: bool = False,
    create_graph: bool = True,
    grouped: bool = False,
) -> GradOut:
    """SDF, gradient, optional Laplacian (and the feature) of `fn` at the points x.

    grouped=True: numerical mode calls fn(points, groups=1 + taps), the points being x and then
    each tap's copy of x, so that fn can share work within a sample's group (the compiled hash
    grid does); fn must return what fn(points) would.

    `eps` is in the units of x. With mode="analytic", create_graph=True keeps the graph for the
    eikonal / curvature losses (double / triple backward); False returns detached values (for
    rendering without training). Example: a sphere |x| - 1 at x = (2, 0, 0) gives sdf 1,
    grad (1, 0, 0), Laplacian 2 / |x| = 1.
    """
    if x.dim() != 2 or x.shape[-1] != 3:
        raise ValueError(f"points must be [N, 3], got {tuple(x.shape)}")
    if mode == "numerical":
        if not eps > 0:
            raise ValueError(f"eps must be > 0, got {eps!r}")
        return _numerical(fn, x, taps, eps, need_laplacian, grouped)
    if mode == "analytic":
        return _analytic(fn, x, need_laplacian, create_graph)
    raise ValueError(f"grad.mode must be 'numerical' or 'analytic', got {mode!r}")
