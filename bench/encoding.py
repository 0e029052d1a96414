"""`python -m bench encoding`: hash-grid forward+backward, compiled and fast against the reference.

Every variant encodes the same points with the same table, and the variants of one setting run
interleaved (round r runs each variant once) so that load from other processes hits them alike;
each variant's time is its best round. Figures are ratios (reference time / variant time).

Variants, mode "table" (x without grad, loss backward to the table — numerical gradients):
  reference      per-level loop over slices of the flat table, autograd (recon.encoding)
  ref_tables     the same loop over one separate tensor per level (no slicing of the flat table)
  compiled       the C++ kernel (kernels/hashgrid.cpp), points one by one
  compiled_taps  the kernel on a sample and its 4 finite-difference taps as groups (groups=5):
                 the points of a training step, whose taps share cells at the coarser levels
  fast           recon._encoding_fast as shipped (int32 index arithmetic where safe)
  fast_int64     fast with int64 index arithmetic forced
  fast_autograd  fast's batched ops recorded by autograd instead of the fused Function
  point_major    batched, fused, but laid out [N, L, 8, F] with an [R, F] table (points not
                 innermost)
Mode "analytic" (x requires grad: γ, ∂/∂x with create_graph, loss on both, backward to the table
and x — analytic gradients): reference against fast. Mode "jet" (γ and ∂γ/∂x in one pass, loss
on both, backward to the table — analytic gradients in forward mode): fast against compiled.

The points are samples with their 4 tetrahedral taps at one finest cell (a training step's SDF
evaluations: `step` = N / 5 samples), so every variant sees the same cache behaviour as in
training. `--only default` is the default model's encoding at one step's N = 40,960.
"""

from __future__ import annotations

import argparse
import copy
import time
from collections.abc import Callable
from unittest import mock

import torch
from torch import Tensor

import kernels
from recon import _encoding_compiled as compiled
from recon import _encoding_fast as fe
from recon.encoding import HashGrid, _reference_level
from recon.levels import LevelSpec

# (N, levels, features, log2_table_size, finest): typical sizes of this project on CPU (brief).
SETTINGS = {
    "default": (40_960, 8, 2, 15, 256),  # the default model, one step's SDF evaluations
    "small": (1 << 15, 12, 4, 15, 512),
    "mid": (1 << 16, 16, 2, 19, 2048),
    "large": (1 << 18, 16, 2, 19, 2048),
}
QUICK = {"tiny": (4_095, 8, 2, 14, 256)}
TETRA = torch.tensor([[1.0, -1, -1], [-1, -1, 1], [-1, 1, -1], [1, 1, 1]])


def step_points(n: int, finest: int, gen: torch.Generator) -> Tensor:
    """n // 5 samples in [0.1, 0.9]^3, then their 4 tetrahedral taps at eps = one finest cell
    (recon/gradients.py), [5 · (n // 5), 3]: the layout of a training step's SDF points."""
    centres = torch.rand(n // 5, 3, generator=gen) * 0.8 + 0.1
    taps = centres[None] + TETRA[:, None] * (1.0 / finest / 3**0.5)
    return torch.cat([centres, taps.reshape(-1, 3)])


class _PointMajor(torch.autograd.Function):
    """The first fast version: [N, L, 8] corners, [R, F] table, index_add_ of [M, F] rows."""

    @staticmethod
    def forward(ctx, x: Tensor, table_rf: Tensor, specs: tuple[LevelSpec, ...]) -> Tensor:
        rows, w = fe._corners(x.t().contiguous(), specs)  # [L, 8, N]
        rows, w = rows.long().permute(2, 0, 1).contiguous(), w.permute(2, 0, 1).contiguous()
        ctx.save_for_backward(rows, w)
        ctx.shape = table_rf.shape
        n, g, _ = rows.shape
        feats = table_rf.index_select(0, rows.view(-1)).view(n, g, 8, -1)  # [N, L, 8, F]
        return (w[..., None] * feats).sum(2).view(n, -1)  # [N, L·F]

    @staticmethod
    def backward(ctx, grad_out: Tensor) -> tuple[None, Tensor, None]:
        rows, w = ctx.saved_tensors
        n, g, _ = rows.shape
        f = ctx.shape[1]
        contrib = w[..., None] * grad_out.reshape(n, g, 1, f)  # [N, L, 8, F]
        grad = grad_out.new_zeros(ctx.shape)
        grad.index_add_(0, rows.view(-1), contrib.view(-1, f))
        return None, grad, None


def _table_variants(grid: HashGrid) -> dict[str, tuple[Callable[[Tensor], Tensor], Tensor]]:
    """name -> (encode x -> [N, L·F], the leaf tensors its table gradient lands in)."""
    table, specs = grid.table, tuple(grid.specs)
    per_level = [grid.level_table(i).detach().clone().requires_grad_() for i in range(len(specs))]
    table_rf = table.detach().t().contiguous().requires_grad_()
    ref = copy.copy(grid)  # shares the parameter dict, so the very same table
    ref.impl = "reference"
    comp = copy.copy(grid)
    comp.impl = "compiled"

    def fast_int64(x: Tensor) -> Tensor:
        with mock.patch.object(fe, "index_dtype", lambda _specs: torch.int64):
            return grid(x)

    def fast_autograd(x: Tensor) -> Tensor:
        out = fe._interpolate(table, *fe._corners(x.clamp(0, 1).t().contiguous(), specs))
        return out.permute(2, 1, 0).reshape(x.shape[0], -1)

    def ref_tables(x: Tensor) -> Tensor:
        x = x.clamp(0, 1)
        return torch.cat([_reference_level(x, t, s) for t, s in zip(per_level, specs)], -1)

    kernel = {}
    if compiled.available():
        kernel = {
            "compiled": (comp, [table]),
            "compiled_taps": (lambda x: comp(x, groups=5), [table]),
        }
    return {
        "reference": (ref, [table]),
        "ref_tables": (ref_tables, per_level),
        **kernel,
        "fast": (grid, [table]),
        "fast_int64": (fast_int64, [table]),
        "fast_autograd": (fast_autograd, [table]),
        "point_major": (lambda x: _PointMajor.apply(x.clamp(0, 1), table_rf, specs), [table_rf]),
    }


def _table_step(encode: Callable[[Tensor], Tensor], x: Tensor, g_out: Tensor) -> None:
    encode(x).backward(g_out)


def _analytic_step(encode: Callable[[Tensor], Tensor], x: Tensor, g_out: Tensor) -> None:
    xr = x.clone().requires_grad_()
    out = encode(xr)  # [N, L·F]
    (gx,) = torch.autograd.grad((out * g_out).sum(), xr, create_graph=True)  # [N, 3]
    ((out * g_out).sum() + gx.square().sum()).backward()


def _time_variants(variants: dict, step: Callable, x: Tensor, g_out: Tensor, reps: int) -> dict:
    best = dict.fromkeys(variants, float("inf"))
    for _ in range(reps + 1):  # round 0 warms up (allocator, caches)
        for name, (encode, leaves) in variants.items():
            t0 = time.perf_counter()
            step(encode, x, g_out)
            best[name] = min(best[name], time.perf_counter() - t0)
            for leaf in leaves:
                leaf.grad = None
    return best


def _jet_step(encode: Callable, x: Tensor, g_out: Tensor) -> None:
    val, jac = encode(x)
    ((val * g_out).sum() + (jac * g_out).sum()).backward()


def _bench_setting(
    key: str, n: int, levels: int, feats: int, log2t: int, finest: int, reps: int, device: str
) -> dict:
    torch.manual_seed(0)
    grid = HashGrid(levels, feats, log2t, 16, finest, impl="fast").to(device)
    with torch.no_grad():
        grid.table.normal_()
    x = step_points(n, finest, torch.Generator().manual_seed(0)).to(device)
    g_out = torch.randn(x.shape[0], grid.output_dim, device=device)
    dense = sum(s.dense for s in grid.specs)
    label = f"N={x.shape[0]} L={levels} F={feats} log2T={log2t} finest={finest} dense={dense}"
    figures = {}
    table_vs = _table_variants(grid)
    if device != "cpu":  # the kernel is CPU code
        table_vs = {k: v for k, v in table_vs.items() if not k.startswith("compiled")}
    best = _time_variants(table_vs, _table_step, x, g_out, reps)
    print(f"[{key}] {label}  mode=table")
    for name, t in best.items():
        ratio, vs_fast = best["reference"] / t, best["fast"] / t
        figures[f"{key}.table.{name}_speedup"] = round(ratio, 2)
        figures[f"{key}.table.{name}_vs_fast"] = round(vs_fast, 2)
        figures[f"{key}.table.{name}_ms"] = round(t * 1e3, 2)
        print(
            f"  {name:14s} {t * 1e3:9.1f} ms   x{ratio:5.2f} vs reference   x{vs_fast:5.2f} vs fast"
        )
    if x.shape[0] <= 1 << 16:  # the reference's double-backward graph gets large beyond that
        analytic = {k: table_vs[k] for k in ("reference", "fast")}
        best = _time_variants(analytic, _analytic_step, x, g_out, reps)
        ratio = best["reference"] / best["fast"]
        figures[f"{key}.analytic.fast_speedup"] = round(ratio, 2)
        print(
            f"  analytic: reference {best['reference'] * 1e3:.1f} ms, fast "
            f"{best['fast'] * 1e3:.1f} ms   x{ratio:.2f}"
        )
    if "compiled" in table_vs:
        comp = table_vs["compiled"][0]
        jets = {"fast": (lambda p: fe.encode_jet(p, grid.table, grid.specs), [grid.table]),
                "compiled": (comp.jet, [grid.table])}  # fmt: skip
        best = _time_variants(jets, _jet_step, x, g_out, reps)
        ratio = best["fast"] / best["compiled"]
        figures[f"{key}.jet.compiled_vs_fast"] = round(ratio, 2)
        print(
            f"  jet: fast {best['fast'] * 1e3:.1f} ms, compiled "
            f"{best['compiled'] * 1e3:.1f} ms   x{ratio:.2f}"
        )
    return figures


def run(argv: list[str]) -> dict:
    parser = argparse.ArgumentParser(prog="python -m bench encoding", description=__doc__)
    parser.add_argument("--reps", type=int, default=3, help="timed rounds per variant (best kept)")
    parser.add_argument("--quick", action="store_true", help="one tiny setting (smoke test)")
    parser.add_argument("--only", nargs="*", choices=sorted(SETTINGS), help="settings to run")
    parser.add_argument(
        "--threads",
        type=int,
        nargs="*",
        default=None,
        help="torch thread counts to run each setting at (default: as set)",
    )
    parser.add_argument("--device", default="cpu", help="cpu or cuda (no compiled variants)")
    args = parser.parse_args(argv)
    settings = QUICK if args.quick else {k: SETTINGS[k] for k in (args.only or SETTINGS)}
    figures = {"threads": torch.get_num_threads(), "torch": torch.__version__,
               "kernels": kernels.status(), "device": args.device}  # fmt: skip
    before = torch.get_num_threads()
    try:
        for threads in args.threads or [before]:
            torch.set_num_threads(threads)
            tag = "" if args.threads is None else f"t{threads}."
            for key, setting in settings.items():
                out = _bench_setting(key, *setting, reps=args.reps, device=args.device)
                figures.update({f"{tag}{k}": v for k, v in out.items()})
    finally:
        torch.set_num_threads(before)
    return figures
