"""The compiled hash-grid kernel (kernels/hashgrid.cpp) against its reference twin.

docs/encoding.md, "The compiled kernel": forward, table backward and jets equal the reference
(recon.encoding.reference_encode, autograd) within float32 rounding; the result does not depend
on the thread count or on `groups`; where the kernel cannot be built the fast path runs, with
one line on stderr.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch

import kernels
from recon import _encoding_compiled as compiled
from recon.encoding import HashGrid, encoding_impl, reference_encode
from recon.gradients import sdf_grad_and_laplacian

ROOT = Path(__file__).resolve().parents[1]
KERNELS_OFF = os.environ.get("SURFBENCH_KERNELS", "on").lower() in ("off", "0", "no")
needs_kernel = pytest.mark.skipif(KERNELS_OFF, reason="SURFBENCH_KERNELS=off")

# (levels, features, log2_table_size, base, finest): dense only; dense + hashed; hashed with
# the fast path's int64 rows (res · T >= 2^31); odd feature counts (the kernel's generic F).
CONFIGS = {
    "dense": (3, 2, 16, 4, 16),
    "mixed": (6, 2, 12, 4, 128),
    "int64-rows": (3, 1, 21, 512, 2048),
    "F=3": (4, 3, 10, 4, 64),
    "F=4": (4, 4, 12, 8, 64),
    "F=5": (3, 5, 9, 4, 40),
    "tiny": (2, 2, 5, 2, 8),  # a dense level of 27 rows and a hashed one of 32: gradcheck's size
}


def grid_of(name: str, impl: str = "compiled", dtype=torch.float32, seed: int = 0) -> HashGrid:
    levels, feats, log2t, base, finest = CONFIGS[name]
    grid = HashGrid(levels, feats, log2t, base, finest, impl=impl).to(dtype)
    gen = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        grid.table.copy_(torch.randn(grid.table.shape, generator=gen, dtype=dtype))
    return grid


def awkward_points(n: int, grid: HashGrid, dtype=torch.float32, seed: int = 1) -> torch.Tensor:
    """Random points plus the hard ones: cell faces of every level, 0 and 1, points outside."""
    gen = torch.Generator().manual_seed(seed)
    x = torch.rand(n, 3, generator=gen, dtype=dtype)
    faces = [torch.full((1, 3), k / r, dtype=dtype) for r in grid.resolutions for k in (1, r // 2)]
    edge = torch.tensor(
        [[0, 0, 0], [1, 1, 1], [1, 0, 0.5], [0.5, 1, 1], [-0.2, 0.5, 1.3], [1.5, -1, 0.25]],
        dtype=dtype,
    )
    return torch.cat([x, *faces, edge])


def reference_of(grid: HashGrid, x: torch.Tensor, active: int) -> torch.Tensor:
    feats = reference_encode(x, grid.table, grid.specs[:active])
    return torch.nn.functional.pad(feats, (0, (grid.levels - active) * grid.features))


def table_grad(fn, grid: HashGrid, x: torch.Tensor, g_out: torch.Tensor) -> torch.Tensor:
    grid.table.grad = None
    (fn(x) * g_out).sum().backward()
    out = grid.table.grad.clone()
    grid.table.grad = None
    return out


@needs_kernel
def test_the_kernel_builds_here():
    """CI builds it from nothing (scripts/setup.sh): the default tier runs on the kernel."""
    assert compiled.available(), kernels.status()
    assert kernels.build_dir().is_dir()
    assert encoding_impl("auto", "cpu") == "compiled"


@needs_kernel
@pytest.mark.parametrize("name", sorted(CONFIGS))
@pytest.mark.parametrize("active", ["all", "some"])
def test_forward_and_table_gradient_equal_the_reference(name, active):
    grid = grid_of(name)
    n_active = grid.levels if active == "all" else max(1, grid.levels - 2)
    x = awkward_points(500, grid)
    g_out = torch.randn(x.shape[0], grid.output_dim, generator=torch.Generator().manual_seed(2))
    want = reference_of(grid, x, n_active)
    got = grid(x, n_active)
    assert got.shape == want.shape
    torch.testing.assert_close(got, want, atol=1e-6, rtol=1e-6)
    g_ref = table_grad(lambda p: reference_of(grid, p, n_active), grid, x, g_out)
    g_cmp = table_grad(lambda p: grid(p, n_active), grid, x, g_out)
    scale = g_ref.abs().max()
    torch.testing.assert_close(g_cmp / scale, g_ref / scale, atol=1e-6, rtol=0)
    # inactive levels: zero output and not one table entry touched
    assert torch.all(got[:, n_active * grid.features :] == 0)
    inactive = grid.specs[n_active:]
    for s in inactive:
        assert torch.all(g_cmp[:, s.offset : s.offset + s.size] == 0)


@needs_kernel
@pytest.mark.parametrize("name", ["mixed", "F=3"])
def test_groups_give_the_same_features_and_gradients(name):
    """Points n + k·N/G as groups (a sample and its taps): the same output bit for bit, the same
    table gradient to float rounding (per group the shared-cell sums are added once)."""
    grid = grid_of(name)
    centres = torch.rand(200, 3, generator=torch.Generator().manual_seed(3)) * 0.9 + 0.05
    taps = torch.tensor([[1.0, -1, -1], [-1, -1, 1], [-1, 1, -1], [1, 1, 1]]) * 0.004
    x = torch.cat([centres, (centres[None] + taps[:, None]).reshape(-1, 3)])
    g_out = torch.randn(x.shape[0], grid.output_dim, generator=torch.Generator().manual_seed(4))
    assert torch.equal(grid(x, groups=5), grid(x, groups=1))
    g1 = table_grad(lambda p: grid(p, groups=1), grid, x, g_out)
    g5 = table_grad(lambda p: grid(p, groups=5), grid, x, g_out)
    torch.testing.assert_close(g5, g1, atol=1e-5, rtol=1e-5)
    with pytest.raises(ValueError, match="multiple of groups"):
        grid(x[:-1], groups=5)


@needs_kernel
@pytest.mark.parametrize("name", ["mixed", "dense", "F=3"])
def test_results_do_not_depend_on_the_thread_count(name):
    """The backward runs over levels, each thread adding into its own levels' rows in point
    order: 1 and 2 threads give the same bits (and so does a second call)."""
    grid = grid_of(name)
    x = awkward_points(3000, grid)
    g_out = torch.randn(x.shape[0], grid.output_dim, generator=torch.Generator().manual_seed(5))
    before = torch.get_num_threads()
    results = []
    try:
        for threads in (1, 2, 2):
            torch.set_num_threads(threads)
            out = grid(x)
            grad = table_grad(grid, grid, x, g_out)
            val, jac = grid.jet(x)
            grid.table.grad = None
            ((val * g_out).sum() + (jac * g_out).sum()).backward()
            results.append((out, grad, val, jac, grid.table.grad.clone()))
            grid.table.grad = None
    finally:
        torch.set_num_threads(before)
    for other in results[1:]:
        assert all(torch.equal(a, b) for a, b in zip(results[0], other))


@needs_kernel
@pytest.mark.parametrize("n", [0, 1])
def test_empty_and_single_point_batches(n):
    grid = grid_of("mixed")
    x = torch.rand(n, 3)
    out = grid(x)
    assert out.shape == (n, grid.output_dim)
    torch.testing.assert_close(out, reference_of(grid, x, grid.levels))
    out.sum().backward()
    assert grid.table.grad.shape == grid.table.shape
    val, jac = grid.jet(x)
    assert val.shape == (n, grid.output_dim) and jac.shape == (3, n, grid.output_dim)


@needs_kernel
@pytest.mark.parametrize("name", ["mixed", "dense", "F=3"])
def test_the_jet_equals_the_autograd_jacobian_of_the_reference(name):
    """γ and ∂γ/∂x_a against autograd through the reference (float64, within cells and at the
    clamped points outside), and the table gradient of a loss on both."""
    grid = grid_of(name, dtype=torch.float64)
    x = awkward_points(300, grid, torch.float64)
    x = x[((x * torch.tensor(grid.resolutions[-1])).frac() > 1e-6).all(1) | (x < 0).any(1)]
    val, jac = grid.jet(x)
    xr = x.clone().requires_grad_()
    ref = reference_of(grid, xr, grid.levels)
    torch.testing.assert_close(val, ref.detach(), atol=1e-12, rtol=1e-12)
    for a in range(3):
        # column j of the Jacobian: d ref[:, j] / d x_a, point by point (each point's own row)
        rows = [
            torch.autograd.grad(ref[:, j].sum(), xr, retain_graph=True)[0][:, a]
            for j in range(grid.output_dim)
        ]
        torch.testing.assert_close(jac[a], torch.stack(rows, 1), atol=1e-9, rtol=1e-9)
    g_val = torch.randn_like(val)
    g_jac = torch.randn_like(jac)
    grid.table.grad = None
    ((val * g_val).sum() + (jac * g_jac).sum()).backward()
    got = grid.table.grad.clone()
    grid.impl = "fast"
    grid.table.grad = None
    v2, j2 = grid.jet(x)
    ((v2 * g_val).sum() + (j2 * g_jac).sum()).backward()
    torch.testing.assert_close(got, grid.table.grad, atol=1e-10, rtol=1e-10)


@needs_kernel
def test_gradcheck_of_forward_and_jet_in_float64():
    grid = grid_of("tiny", dtype=torch.float64)
    assert [s.dense for s in grid.specs] == [True, False]
    x = torch.rand(7, 3, dtype=torch.float64, generator=torch.Generator().manual_seed(6))
    table = grid.table.detach().clone().requires_grad_()
    specs = grid.specs

    def encode(t):
        return compiled.compiled_encode(x, t, specs, grid.levels)

    def jet(t):
        val, jac = compiled.compiled_jet(x, t, specs, grid.levels)
        return val, jac

    assert torch.autograd.gradcheck(encode, (table,), eps=1e-6, atol=1e-8)
    assert torch.autograd.gradcheck(jet, (table,), eps=1e-6, atol=1e-8)


def test_x_with_grad_takes_the_fast_path_and_keeps_double_backward():
    """grad.analytic_impl=autograd differentiates γ w.r.t. x twice: the kernel has no such
    derivative, so those calls run the batched PyTorch path (same values)."""
    grid = grid_of("mixed")
    x = torch.rand(50, 3).requires_grad_()
    out = grid(x)
    (gx,) = torch.autograd.grad(out.square().sum(), x, create_graph=True)
    gx.sum().backward()
    assert grid.table.grad is not None and x.grad is not None
    torch.testing.assert_close(out, reference_of(grid, x.detach(), grid.levels))


@needs_kernel
def test_numerical_gradients_share_the_taps_cells_with_the_same_result():
    """recon.gradients with grouped=True hands fn the taps as groups: SDF, gradient, Laplacian
    and feature as without."""
    grid = grid_of("mixed")
    w = torch.randn(grid.output_dim, 3, generator=torch.Generator().manual_seed(7))

    def fn(p, groups=1):
        return grid((p + 1) * 0.5, groups=groups) @ w

    x = torch.rand(64, 3) * 1.6 - 0.8
    for taps in (4, 6):
        a = sdf_grad_and_laplacian(fn, x, "numerical", taps, 0.01, True, grouped=True)
        b = sdf_grad_and_laplacian(fn, x, "numerical", taps, 0.01, True, grouped=False)
        for u, v in zip(a, b):
            assert torch.equal(u, v)


def test_a_disabled_kernel_falls_back_with_one_notice_line(monkeypatch, capsys):
    """SURFBENCH_KERNELS=off (or no compiler): `auto` takes the fast path after one line on
    stderr, `compiled` is refused with a message; the figures are the reference's."""
    monkeypatch.setenv("SURFBENCH_KERNELS", "off")
    monkeypatch.setattr(kernels, "_loaded", {})
    monkeypatch.setattr(kernels, "_failed", {})
    grid = grid_of("mixed", impl="auto")
    x = torch.rand(40, 3)
    assert grid.runs_on(x) == "fast" and encoding_impl("auto", "cpu") == "fast"
    torch.testing.assert_close(grid(x), reference_of(grid, x, grid.levels))
    grid(x)
    err = capsys.readouterr().err
    assert err.count("surfbench: the compiled kernels are not available") == 1, err
    assert "SURFBENCH_KERNELS=off" in err
    with pytest.raises(ValueError, match="impl='compiled'"):
        grid_of("mixed", impl="compiled")


@pytest.mark.skipif(sys.platform != "linux", reason="the build cache layout is Linux's")
def test_a_fresh_process_without_kernels_trains_on_the_fast_path(tmp_path):
    """The fallback end to end in its own process: the notice, then a config that runs."""
    code = (
        "import torch; from recon.encoding import HashGrid; "
        "g = HashGrid(4, 2, 12, 4, 32); x = torch.rand(8, 3); g(x).sum().backward(); "
        "print(g.runs_on(x))"
    )
    env = {**os.environ, "SURFBENCH_KERNELS": "off", "PYTHONPATH": str(ROOT)}
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True
    )
    assert done.stdout.strip() == "fast"
    assert done.stderr.count("not available") == 1


def test_the_build_folder_follows_the_source_flags_and_torch(monkeypatch, tmp_path):
    monkeypatch.setenv("SURFBENCH_CACHE", str(tmp_path))
    folder = kernels.build_dir()
    assert folder.parent == tmp_path / "kernels"
    assert torch.__version__.replace("+", "_") in folder.name
    monkeypatch.setattr(kernels, "CFLAGS", (*kernels.CFLAGS, "-DX"))
    assert kernels.build_dir() != folder
    with pytest.raises(ValueError, match="unknown kernel"):
        kernels.load("nope")


@needs_kernel
def test_the_kernels_join_the_run_id_and_the_checkpoint_key(tiny_sphere, monkeypatch):
    """Runs on the kernels sum in another order than the PyTorch paths (and see scenes rendered
    by the compiled tracer): their run ids (the trainer's context) and checkpoint keys say so;
    without the kernels, runs keep the ids they had before."""
    from ablations.run.recon_trainer import ReconTrainer
    from recon.config import make_config
    from recon.train import run_hash

    t = ReconTrainer()
    assert t.context(t.resolve({})) == {"kernels": "compiled"}
    assert t.context(t.resolve({"encoding.impl": "fast"})) == {"kernels": "compiled"}
    on = run_hash(make_config({}), tiny_sphere)
    monkeypatch.setenv("SURFBENCH_KERNELS", "off")  # the same config where the kernels are absent
    monkeypatch.setattr(kernels, "_loaded", {})
    monkeypatch.setattr(kernels, "_failed", {})
    assert run_hash(make_config({}), tiny_sphere) != on
    assert t.context(t.resolve({})) == {}
