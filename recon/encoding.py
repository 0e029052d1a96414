"""Multi-resolution hash encoding (Instant-NGP, as used by Neuralangelo), in plain PyTorch.

γ(x) = [γ_0(x), …, γ_{L-1}(x)] with γ_l(x) the trilinear interpolation of the F-dimensional
features stored at the 8 corners of the level-l cell that contains x_l = x · res_l
(docs/design.md, "Formulas"; docs/encoding.md). A level whose (res_l + 1)^3 vertices fit the table
of T = 2^log2_table_size entries is indexed densely (i = ix + iy·(res+1) + iz·(res+1)^2, and only
(res+1)^3 entries are allocated); a finer level hashes its corners with Instant-NGP's XOR-of-primes,
h = (ix·1 ⊕ iy·2654435761 ⊕ iz·805459861) mod T, in int64 arithmetic.

All levels live in one flat parameter `table` [F, R], R = Σ_l size_l, stored feature-major
(the fast path gathers and scatters one contiguous feature row at a time); level l owns the
columns [offset_l, offset_l + size_l), `level_table(l)` is its [size_l, F] view. Two
implementations share that table:

- "reference": the plainest correct version, a Python loop over the levels (corner indices,
  gather, trilinear weights, sum), autograd end to end, double-backward capable.
- "fast": all active levels at once in one batched op and a custom autograd Function whose
  backward is one index_add_ per feature (recon/_encoding_fast.py); when x requires grad it runs
  the same batched op through autograd instead, so analytic gradients and double backward work.
- "compiled": a C++ kernel (kernels/hashgrid.cpp via recon/_encoding_compiled.py) for x
  without grad and for the jets, forward and backward to the table; calls with x requiring grad
  (double backward) take the fast path.
- "auto": the compiled kernel where it is built and covers the call (CPU, float32/64), else the
  fast path; a machine that cannot build it says so once on stderr.

Inputs are expected in [0, 1]^3 (the caller normalises its bounding box); points outside are
clamped to the unit cube, so they get the features of the nearest boundary point and zero
gradient w.r.t. x along the clamped axes.
"""

from __future__ import annotations

from typing import Literal

import torch
from torch import Tensor

from recon import _encoding_compiled as compiled
from recon._encoding_fast import encode_jet, fast_encode
from recon.levels import (
    HASH_PRIMES,
    LARGEST_LOG2_TABLE,
    LevelSpec,
    grid_resolutions,
    level_specs,
)

__all__ = [
    "HashGrid",
    "corner_offsets",
    "dense_index",
    "encoding_impl",
    "hash_index",
    "reference_encode",
]

Impl = Literal["auto", "compiled", "fast", "reference"]
IMPLS = ("auto", "compiled", "fast", "reference")


def encoding_impl(impl: str, device: torch.device | str) -> str:
    """What `impl` (encoding.impl) runs as on `device`: 'compiled', 'fast' or 'reference'.

    auto and compiled are the kernel on the CPU where it builds; on CUDA (and for auto where
    it does not build) the fast path. A run records this (metrics.json `encoding_impl`)."""
    if impl in ("fast", "reference"):
        return impl
    if torch.device(device).type != "cpu":
        return "fast"
    return "compiled" if compiled.available() else "fast"


def corner_offsets(device: torch.device | str | None = None) -> Tensor:
    """The 8 cell corners as 0/1 offsets [8, 3], in product order (x bit highest, z lowest)."""
    c = torch.arange(8, device=device)
    return torch.stack([(c >> 2) & 1, (c >> 1) & 1, c & 1], dim=-1)  # [8, 3]


def dense_index(corners: Tensor, resolution: int) -> Tensor:
    """Row of a vertex in a dense level: i = ix + iy·(res+1) + iz·(res+1)^2.

    corners: int64 [..., 3] in [0, res]; returns int64 [...].
    """
    side = resolution + 1
    return corners[..., 0] + corners[..., 1] * side + corners[..., 2] * (side * side)


def hash_index(corners: Tensor, table_size: int) -> Tensor:
    """Instant-NGP spatial hash h = (ix·1 ⊕ iy·2654435761 ⊕ iz·805459861) & (T − 1).

    corners: int64 [..., 3] (int64 so the products cannot overflow); T a power of two;
    returns int64 [...] in [0, T). Example: corner (1, 1, 1), T = 16 gives
    (1 ⊕ 2654435761 ⊕ 805459861) & 15 = 5.
    """
    h = corners[..., 0] * HASH_PRIMES[0]
    h = h ^ (corners[..., 1] * HASH_PRIMES[1])
    h = h ^ (corners[..., 2] * HASH_PRIMES[2])
    return h & (table_size - 1)


def _reference_level(x: Tensor, table: Tensor, spec: LevelSpec) -> Tensor:
    """γ_l(x) = Σ_c w_c(β) · table[idx(c)], w_c = Π_axes (β if corner bit else 1 − β).

    x: [N, 3] in [0, 1]; table: this level's entries [size, F]; returns [N, F].
    """
    res = spec.resolution
    xl = x * res  # [N, 3]
    # floor, kept inside [0, res-1] so that x = 1 lands in the last cell with β = 1.
    i0 = torch.floor(xl.detach()).clamp(0, res - 1)  # [N, 3]
    beta = xl - i0  # [N, 3], differentiable w.r.t. x
    offsets = corner_offsets(x.device)  # [8, 3]
    corners = i0.long()[:, None, :] + offsets  # [N, 8, 3]
    if spec.dense:
        idx = dense_index(corners, res)  # [N, 8]
    else:
        idx = hash_index(corners, spec.size)  # [N, 8]
    bit = offsets.bool()[None]  # [1, 8, 3]
    w = torch.where(bit, beta[:, None, :], 1.0 - beta[:, None, :]).prod(dim=-1)  # [N, 8]
    feats = table[idx]  # [N, 8, F]
    return (w[..., None] * feats).sum(dim=1)  # [N, F]


def reference_encode(x: Tensor, table: Tensor, specs: list[LevelSpec]) -> Tensor:
    """Concatenated features of the given levels, one level at a time.

    x: [N, 3]; table: the flat table [F, R]; returns [N, len(specs) · F].
    """
    if not specs:
        return x.new_zeros(x.shape[0], 0)
    x = x.clamp(0.0, 1.0)
    outs = [_reference_level(x, table[:, s.offset : s.offset + s.size].t(), s) for s in specs]
    return torch.cat(outs, dim=-1)


def _check_int(name: str, value: object, low: int, high: int | None = None) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise ValueError(f"HashGrid: {name} must be an int, got {value!r}")
    if value < low or (high is not None and value > high):
        bound = f">= {low}" if high is None else f"in [{low}, {high}]"
        raise ValueError(f"HashGrid: {name} must be {bound}, got {value}")
    return value


class HashGrid(torch.nn.Module):
    """Multi-resolution hash encoding [N, 3] in [0, 1]^3 -> [N, levels · features].

    Example:
        >>> grid = HashGrid(levels=4, features=2, log2_table_size=12, base_resolution=4,
        ...                 finest_resolution=32)
        >>> grid.resolutions, grid.output_dim
        ([4, 8, 16, 32], 8)
        >>> grid(torch.rand(5, 3), active_levels=2).shape  # levels 2, 3 are exactly zero
        torch.Size([5, 8])
    """

    def __init__(
        self,
        levels: int,
        features: int,
        log2_table_size: int,
        base_resolution: int,
        finest_resolution: int,
        impl: Impl = "auto",
    ) -> None:
        super().__init__()
        _check_int("levels", levels, 1)
        _check_int("features", features, 1)
        # 2^30 rows is already far beyond what any table in this project allocates.
        _check_int("log2_table_size", log2_table_size, 1, LARGEST_LOG2_TABLE)
        _check_int("base_resolution", base_resolution, 1)
        _check_int("finest_resolution", finest_resolution, base_resolution)
        if impl not in IMPLS:
            raise ValueError(f"HashGrid: impl must be one of {', '.join(IMPLS)}, got {impl!r}")
        if impl == "compiled" and not compiled.available():
            raise ValueError(
                "HashGrid: impl='compiled' but the compiled kernel cannot be built here "
                "(see the line above); use 'auto' or 'fast'"
            )
        self.levels = levels
        self.features = features
        self.log2_table_size = log2_table_size
        self.impl: Impl = impl
        self.resolutions = grid_resolutions(levels, base_resolution, finest_resolution)
        self.specs = level_specs(self.resolutions, log2_table_size)
        self.output_dim = levels * features
        rows = self.specs[-1].offset + self.specs[-1].size
        # Instant-NGP initialises the features uniformly in ±1e-4.
        self.table = torch.nn.Parameter(torch.empty(features, rows).uniform_(-1e-4, 1e-4))

    @property
    def params(self) -> int:
        """Number of allocated feature values: Σ_l size_l · F."""
        return self.table.numel()

    def cell_size(self, level: int) -> float:
        """Edge of a level's cell in normalised input units: 1 / res_level."""
        _check_int("level", level, 0, self.levels - 1)
        return 1.0 / self.resolutions[level]

    def level_table(self, level: int) -> Tensor:
        """View of one level's entries of the flat table, [size_l, F] (writes go to the table)."""
        _check_int("level", level, 0, self.levels - 1)
        s = self.specs[level]
        return self.table[:, s.offset : s.offset + s.size].t()

    def runs_on(self, x: Tensor) -> str:
        """The implementation a call with these points takes: 'compiled', 'fast' or
        'reference' (metrics.json records it as `encoding_impl`)."""
        if self.impl in ("auto", "compiled") and not compiled.supports(x, self.table):
            return "fast"
        return encoding_impl(self.impl, x.device)

    def forward(self, x: Tensor, active_levels: int | None = None, groups: int = 1) -> Tensor:
        """γ(x) [N, levels · F]; levels >= active_levels are exactly zero and not computed.

        `groups` = G says that points n + k·N/G (k < G) lie close together (a sample and its
        finite-difference taps): the compiled kernel then shares their cell loads. The result
        is the same whatever G; N must be a multiple of it."""
        n_active = self.levels if active_levels is None else active_levels
        _check_int("active_levels", n_active, 0, self.levels)
        if x.ndim != 2 or x.shape[-1] != 3 or not x.is_floating_point():
            raise ValueError(
                f"HashGrid: x must be a float tensor [N, 3], got {tuple(x.shape)} {x.dtype}"
            )
        if groups < 1 or x.shape[0] % groups:
            raise ValueError(f"HashGrid: N = {x.shape[0]} is not a multiple of groups={groups}")
        specs = self.specs[:n_active]
        impl = self.runs_on(x)
        if impl == "compiled" and not (x.requires_grad and torch.is_grad_enabled()):
            return compiled.compiled_encode(x, self.table, specs, self.levels, groups)
        if impl == "reference":
            feats = reference_encode(x, self.table, specs)  # [N, n_active · F]
        else:
            feats = fast_encode(x, self.table, specs)  # [N, n_active · F]
        # Inactive levels: constant zeros, so their table rows get no gradient at all.
        return torch.nn.functional.pad(feats, (0, (self.levels - n_active) * self.features))

    def jet(self, x: Tensor, active_levels: int | None = None) -> tuple[Tensor, Tensor]:
        """γ(x) [N, levels · F] and ∂γ/∂x_a [3, N, levels · F] (exact: trilinear weights), for
        analytic gradients without double backward; inactive levels are zero in both."""
        n_active = self.levels if active_levels is None else active_levels
        _check_int("active_levels", n_active, 0, self.levels)
        if self.runs_on(x) == "compiled":
            return compiled.compiled_jet(x, self.table, self.specs[:n_active], self.levels)
        val, jac = encode_jet(x, self.table, self.specs[:n_active])
        pad = (0, (self.levels - n_active) * self.features)
        return torch.nn.functional.pad(val, pad), torch.nn.functional.pad(jac, pad)

    def extra_repr(self) -> str:
        dense = sum(s.dense for s in self.specs)
        return (
            f"levels={self.levels}, features={self.features}, "
            f"log2_table_size={self.log2_table_size}, resolutions={self.resolutions}, "
            f"dense_levels={dense}, params={self.params}, impl={self.impl!r}"
        )
