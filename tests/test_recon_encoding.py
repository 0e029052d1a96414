from __future__ import annotations

import pytest
import torch

from recon.encoding import HashGrid, dense_index, hash_index
from recon.levels import grid_resolutions, level_specs

IMPLS = ["reference", "fast"]


def make_grid(impl: str = "reference", **kw) -> HashGrid:
    args = dict(levels=4, features=2, log2_table_size=12, base_resolution=4, finest_resolution=32)
    args.update(kw)
    return HashGrid(impl=impl, **args)


def random_table(grid: HashGrid, seed: int = 0) -> None:
    # O(1) features so that relative tolerances are meaningful (the ±1e-4 init is tiny).
    gen = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        grid.table.copy_(torch.randn(grid.table.shape, generator=gen))


def make_grid_from(grid: HashGrid, impl: str) -> HashGrid:
    other = make_grid(impl)  # same default sizes as `grid`
    other.load_state_dict(grid.state_dict())
    return other


# ---------------------------------------------------------------- resolutions and layout


@pytest.mark.parametrize(
    ("levels", "base", "finest", "expected"),
    [
        (4, 16, 128, [16, 32, 64, 128]),  # b = 2
        (3, 4, 9, [4, 6, 9]),  # b = 1.5
        (5, 16, 256, [16, 32, 64, 128, 256]),  # b = 2; exp(ln 16) rounds below 16 unguarded
        (3, 10, 20, [10, 14, 20]),  # b = √2: 10·1.414… = 14.14 -> 14
        (1, 8, 8, [8]),
        (2, 5, 5, [5, 5]),  # b = 1
    ],
)
def test_resolutions_follow_geometric_growth(levels, base, finest, expected):
    assert grid_resolutions(levels, base, finest) == expected
    grid = HashGrid(levels, 2, 12, base, finest)
    assert grid.resolutions == expected
    assert grid.output_dim == levels * 2


@pytest.mark.parametrize(
    ("levels", "base", "finest", "level", "expected"),
    [
        # 50-digit decimals: 47 · (3127/47)^(10/11) = 2134.99999880…, 7 · 69^(10/19) = 64.9999991…
        (12, 47, 3127, 10, 2134),
        (20, 7, 483, 10, 64),
    ],
)
def test_resolutions_are_exact_floors_near_integers(levels, base, finest, level, expected):
    assert grid_resolutions(levels, base, finest)[level] == expected


@pytest.mark.parametrize(
    ("levels", "base", "finest"), [(16, 16, 2048), (12, 16, 256), (16, 16, 1024)]
)
def test_typical_resolutions_end_at_finest(levels, base, finest):
    res = grid_resolutions(levels, base, finest)
    assert res[0] == base and res[-1] == finest
    assert all(a <= b for a, b in zip(res, res[1:]))


def test_cell_size_is_inverse_resolution():
    grid = make_grid(base_resolution=16, finest_resolution=128)
    assert grid.cell_size(0) == 1 / 16
    assert grid.cell_size(3) == 1 / 128
    for bad in (-1, 4, 1.0):
        with pytest.raises(ValueError, match="level"):
            grid.cell_size(bad)


def test_dense_and_hashed_levels_and_params():
    # T = 4096; res [4, 8, 16]: 5^3 = 125 and 9^3 = 729 fit, 17^3 = 4913 does not.
    grid = HashGrid(3, 2, 12, 4, 16)
    assert grid.resolutions == [4, 8, 16]
    assert [s.dense for s in grid.specs] == [True, True, False]
    assert [s.size for s in grid.specs] == [125, 729, 4096]
    assert [s.offset for s in grid.specs] == [0, 125, 854]
    assert grid.params == (125 + 729 + 4096) * 2
    assert grid.table.shape == (2, 4950)
    assert grid.level_table(2).shape == (4096, 2)


def test_dense_boundary_is_inclusive():
    # T = 2^15 = 32768 = 32^3: res 31 exactly fits (dense), res 32 (33^3 = 35937) is hashed.
    specs = level_specs([31, 32], 15)
    assert [(s.dense, s.size) for s in specs] == [(True, 32768), (False, 32768)]


def test_init_is_uniform_small():
    grid = make_grid()
    assert grid.table.abs().max() <= 1e-4
    assert grid.table.std() > 1e-5  # not all zero


def test_dense_index_by_hand():
    # (1, 2, 3) at res 4 (side 5): 1 + 2·5 + 3·25 = 86.
    assert dense_index(torch.tensor([1, 2, 3]), 4).item() == 86
    assert dense_index(torch.tensor([4, 4, 4]), 4).item() == 124  # last of 125 vertices


def test_hash_index_by_hand_and_in_range():
    # (1 ⊕ 2654435761 ⊕ 805459861) & 15: low nibbles 1 ⊕ 1 ⊕ 5 = 5.
    assert hash_index(torch.tensor([1, 1, 1]), 16).item() == 5
    # 2 ⊕ 3·2654435761 ⊕ 5·805459861 = 2 ⊕ 7963307283 ⊕ 4027299305; & 255 = 248.
    assert hash_index(torch.tensor([2, 3, 5]), 256).item() == 248
    corners = torch.randint(0, 2049, (10_000, 3))
    h = hash_index(corners, 1 << 19)
    assert h.dtype == torch.int64
    assert h.min() >= 0 and h.max() < (1 << 19)


# ---------------------------------------------------------------- interpolation


def linear_features(grid: HashGrid, level: int) -> None:
    """Set a dense level's features to f(v) = (1 + 2x − 3y + z/2, x + y + z) at vertex v."""
    spec = grid.specs[level]
    side = spec.resolution + 1
    i = torch.arange(side**3)
    v = torch.stack([i % side, (i // side) % side, i // (side * side)], -1) / spec.resolution
    f = torch.stack([1 + 2 * v[:, 0] - 3 * v[:, 1] + 0.5 * v[:, 2], v.sum(-1)], -1)
    with torch.no_grad():
        grid.level_table(level).copy_(f)


@pytest.mark.parametrize("impl", IMPLS)
def test_trilinear_reproduces_linear_function(impl):
    grid = make_grid(impl, levels=2, base_resolution=4, finest_resolution=8)  # both dense
    linear_features(grid, 0)
    linear_features(grid, 1)
    pts = torch.tensor([[0.1, 0.7, 0.3], [0.0, 0.0, 0.0], [1.0, 1.0, 1.0], [0.25, 0.5, 0.75]])
    # By hand: (0.1, 0.7, 0.3) -> (1 + 0.2 − 2.1 + 0.15, 1.1) = (−0.75, 1.1);
    # 0 -> (1, 0); 1 -> (0.5, 3); (0.25, 0.5, 0.75) -> (0.375, 1.5) (on vertices of both levels).
    expected = torch.tensor([[-0.75, 1.1], [1.0, 0.0], [0.5, 3.0], [0.375, 1.5]])
    out = grid(pts)
    torch.testing.assert_close(out[:, :2], expected, rtol=0, atol=1e-5)
    torch.testing.assert_close(out[:, 2:], expected, rtol=0, atol=1e-5)
    x = torch.rand(200, 3, generator=torch.Generator().manual_seed(3))
    f = torch.stack([1 + 2 * x[:, 0] - 3 * x[:, 1] + 0.5 * x[:, 2], x.sum(-1)], -1)
    torch.testing.assert_close(grid(x), torch.cat([f, f], -1), rtol=0, atol=1e-5)


@pytest.mark.parametrize("impl", IMPLS)
def test_trilinear_weight_of_one_vertex_by_hand(impl):
    grid = make_grid(impl, levels=1, features=1, base_resolution=2, finest_resolution=2)
    with torch.no_grad():
        grid.table.zero_()
        grid.level_table(0)[dense_index(torch.tensor([1, 1, 1]), 2)] = 1.0
    # x_l = (1.5, 1.0, 0.5): cell (1, 1, 0), β = (0.5, 0, 0.5); corner (1,1,1) = offset (0, 0, 1):
    # w = (1 − 0.5)(1 − 0)(0.5) = 0.25.  Vertex (1,1,1) itself: 1; outside its cells: 0.
    pts = torch.tensor([[0.75, 0.5, 0.25], [0.5, 0.5, 0.5], [0.0, 0.0, 0.0], [0.25, 0.25, 0.25]])
    out = grid(pts)[:, 0]
    torch.testing.assert_close(out, torch.tensor([0.25, 1.0, 0.0, 0.125]), rtol=0, atol=1e-7)


@pytest.mark.parametrize("impl", IMPLS)
def test_points_outside_are_clamped(impl):
    grid = make_grid(impl)
    random_table(grid)
    x = torch.tensor([[-0.5, 0.3, 1.7], [2.0, -1.0, 0.5]])
    inside = torch.tensor([[0.0, 0.3, 1.0], [1.0, 0.0, 0.5]])
    torch.testing.assert_close(grid(x), grid(inside), rtol=0, atol=0)


# ---------------------------------------------------------------- level mask


@pytest.mark.parametrize("impl", IMPLS)
def test_level_mask_zeroes_inactive_levels_and_their_gradient(impl):
    grid = make_grid(impl, log2_table_size=10)  # res [4, 8, 16, 32]: 1 dense, 3 hashed
    random_table(grid)
    x = torch.rand(64, 3, generator=torch.Generator().manual_seed(1))
    full = grid(x)
    out = grid(x, active_levels=2)
    assert out.shape == (64, 8)
    assert torch.equal(out[:, 4:], torch.zeros(64, 4))
    torch.testing.assert_close(out[:, :4], full[:, :4], rtol=0, atol=0)
    (grad,) = torch.autograd.grad((out * torch.randn_like(out)).sum(), grid.table)
    for level, spec in enumerate(grid.specs):
        rows = grad[:, spec.offset : spec.offset + spec.size]
        if level < 2:
            assert rows.abs().sum() > 0
        else:
            assert torch.equal(rows, torch.zeros_like(rows))


@pytest.mark.parametrize("impl", IMPLS)
def test_zero_active_levels_gives_zeros(impl):
    grid = make_grid(impl)
    out = grid(torch.rand(5, 3), active_levels=0)
    assert torch.equal(out, torch.zeros(5, 8))


@pytest.mark.parametrize("bad", [-1, 5, True, 2.0])
def test_bad_active_levels_raise(bad):
    with pytest.raises(ValueError, match="active_levels"):
        make_grid()(torch.rand(3, 3), active_levels=bad)


# ---------------------------------------------------------------- fast vs reference parity

CONFIGS = [
    dict(levels=4, features=2, log2_table_size=12, base_resolution=4, finest_resolution=32),
    dict(levels=6, features=4, log2_table_size=10, base_resolution=3, finest_resolution=50),
    dict(levels=3, features=1, log2_table_size=15, base_resolution=16, finest_resolution=64),
    dict(levels=1, features=3, log2_table_size=8, base_resolution=40, finest_resolution=40),
]


def parity_points(grid: HashGrid, n: int = 500) -> torch.Tensor:
    """Random points plus 0, 1, and points exactly on the cell boundaries of every level."""
    gen = torch.Generator().manual_seed(7)
    pts = [torch.rand(n, 3, generator=gen), torch.zeros(1, 3), torch.ones(1, 3)]
    for res in grid.resolutions:
        k = torch.randint(0, res + 1, (20, 3), generator=gen)
        pts.append(k.float() / res)
    pts.append(torch.tensor([[0.0, 1.0, 0.5], [1.0, 0.0, 1.0]]))
    return torch.cat(pts)


@pytest.mark.parametrize("cfg", CONFIGS)
@pytest.mark.parametrize("active", [None, 1])
def test_fast_matches_reference_forward_and_table_grad(cfg, active):
    ref, fast = HashGrid(impl="reference", **cfg), HashGrid(impl="fast", **cfg)
    random_table(ref)
    fast.load_state_dict(ref.state_dict())
    x = parity_points(ref)
    g_out = torch.randn(x.shape[0], ref.output_dim, generator=torch.Generator().manual_seed(2))
    a, b = ref(x, active), fast(x, active)
    torch.testing.assert_close(b, a, rtol=1e-6, atol=1e-6)
    (ga,) = torch.autograd.grad((a * g_out).sum(), ref.table)
    (gb,) = torch.autograd.grad((b * g_out).sum(), fast.table)
    torch.testing.assert_close(gb, ga, rtol=1e-6, atol=1e-5)


@pytest.mark.parametrize("cfg", CONFIGS[:2])
def test_fast_matches_reference_x_grad_and_double_backward(cfg):
    ref, fast = HashGrid(impl="reference", **cfg), HashGrid(impl="fast", **cfg)
    random_table(ref)
    fast.load_state_dict(ref.state_dict())
    x0 = torch.rand(300, 3, generator=torch.Generator().manual_seed(4))
    results = []
    for grid in (ref, fast):
        x = x0.clone().requires_grad_()
        out = grid(x)
        (gx,) = torch.autograd.grad(out.square().sum(), x, create_graph=True)  # [N, 3]
        gt, gxx = torch.autograd.grad(gx.square().sum(), (grid.table, x))
        results.append((gx.detach(), gt, gxx))
    for a, b in zip(*results):
        # Sums of many float32 terms of size up to ~1e7: compare relative to the largest entry.
        torch.testing.assert_close(b, a, rtol=1e-5, atol=1e-6 * a.abs().max().item())


def test_reference_gradcheck_and_gradgradcheck_in_double():
    grid = make_grid("reference", levels=2, features=2, log2_table_size=6).double()
    random_table(grid)
    # Away from cell faces so the finite differences stay inside one cell.
    x = (torch.rand(6, 3, dtype=torch.float64) * 0.8 + 0.1).requires_grad_()
    fn = lambda p, t: torch.func.functional_call(grid, {"table": t}, (p,))  # noqa: E731
    assert torch.autograd.gradcheck(fn, (x, grid.table.detach().requires_grad_()))
    assert torch.autograd.gradgradcheck(fn, (x, grid.table.detach().requires_grad_()))


@pytest.mark.parametrize("impl", IMPLS)
def test_empty_and_single_point(impl):
    grid = make_grid(impl)
    random_table(grid)
    empty = grid(torch.zeros(0, 3))
    assert empty.shape == (0, 8)
    (g,) = torch.autograd.grad(empty.sum(), grid.table)
    assert torch.equal(g, torch.zeros_like(g))
    one = grid(torch.tensor([[0.3, 0.6, 0.9]]))
    assert one.shape == (1, 8)
    torch.testing.assert_close(
        one, make_grid_from(grid, "reference")(torch.tensor([[0.3, 0.6, 0.9]]))
    )


def graph_names(t: torch.Tensor) -> set[str]:
    names, todo = set(), [t.grad_fn]
    while todo:
        fn = todo.pop()
        if fn is not None and fn.name() not in names:
            names.add(fn.name())
            todo.extend(f for f, _ in fn.next_functions)
    return names


def test_fast_uses_fused_backward_only_without_x_grad():
    grid = make_grid("fast")
    random_table(grid)
    ref = make_grid_from(grid, "reference")
    x = torch.rand(50, 3)
    assert "_FusedGridBackward" in graph_names(grid(x))
    assert "_FusedGridBackward" not in graph_names(ref(x))
    xg = x.clone().requires_grad_()
    assert "_FusedGridBackward" not in graph_names(grid(xg))  # autograd path: d/dx exists
    torch.testing.assert_close(grid(xg), ref(xg), rtol=1e-6, atol=1e-6)


# ---------------------------------------------------------------- bad arguments


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        (dict(levels=0), "levels"),
        (dict(features=0), "features"),
        (dict(log2_table_size=31), "log2_table_size"),
        (dict(base_resolution=0), "base_resolution"),
        (dict(base_resolution=64, finest_resolution=32), "finest_resolution"),
        (dict(levels=4.0), "levels"),
        (dict(impl="cuda"), "impl"),
    ],
)
def test_bad_constructor_arguments_raise(kw, match):
    impl = kw.pop("impl", "reference")
    with pytest.raises(ValueError, match=match):
        make_grid(impl, **kw)


@pytest.mark.parametrize("x", [torch.rand(4, 2), torch.rand(3), torch.ones(4, 3, dtype=torch.long)])
def test_bad_points_raise(x):
    with pytest.raises(ValueError, match=r"\[N, 3\]"):
        make_grid()(x)


# ---------------------------------------------------------------- fast-path internals


def test_index_dtype_is_int32_only_when_products_fit():
    from recon._encoding_fast import index_dtype

    # 2048 · (2^19 − 1) = 1 073 739 776 < 2^31: int32; 2048 · (2^21 − 1) = 4 294 965 248: int64.
    assert index_dtype(tuple(level_specs([16, 2048], 19))) == torch.int32
    assert index_dtype(tuple(level_specs([16, 2048], 21))) == torch.int64
    # All dense: rows < 5^3 + 9^3.
    assert index_dtype(tuple(level_specs([4, 8], 12))) == torch.int32


@pytest.mark.parametrize("dtype", [torch.int32, torch.int64])
def test_fast_rows_equal_reference_hash_and_dense_index(dtype, monkeypatch):
    from recon import _encoding_fast as fe

    monkeypatch.setattr(fe, "index_dtype", lambda _specs: dtype)
    grid = HashGrid(5, 2, 12, 4, 2048)  # res [4, 20, 90, 452, 2048]: 2 dense, 3 hashed
    specs = tuple(grid.specs)
    x = torch.cat([torch.rand(100, 3), torch.ones(1, 3), torch.zeros(1, 3)])
    rows, w = fe._corners(x.t().contiguous(), specs)  # [L, 8, N]
    assert rows.dtype == dtype
    # The 8 corners in product order (x bit highest), as the fast path lays them out.
    offsets = torch.tensor(
        [[0, 0, 0], [0, 0, 1], [0, 1, 0], [0, 1, 1], [1, 0, 0], [1, 0, 1], [1, 1, 0], [1, 1, 1]]
    )
    for level, spec in enumerate(specs):
        i0 = torch.floor(x * spec.resolution).clamp(0, spec.resolution - 1).long()  # [N, 3]
        corners = i0[:, None, :] + offsets  # [N, 8, 3]
        if spec.dense:
            expected = dense_index(corners, spec.resolution)
        else:
            expected = hash_index(corners, spec.size)  # int64, unreduced primes
        assert torch.equal(rows[level].t().long(), expected + spec.offset)
    torch.testing.assert_close(w.sum(dim=1), torch.ones(5, x.shape[0]))  # partition of unity


def test_fast_int64_and_int32_paths_agree(monkeypatch):
    from recon import _encoding_fast as fe

    grid = make_grid("fast", levels=6, log2_table_size=10, finest_resolution=128)
    random_table(grid)
    x = torch.rand(300, 3)
    a = grid(x)
    monkeypatch.setattr(fe, "index_dtype", lambda _specs: torch.int64)
    assert torch.equal(grid(x), a)


def test_fast_gradcheck_in_double():
    grid = make_grid("fast", levels=3, features=2, log2_table_size=6).double()
    random_table(grid)
    x = torch.rand(5, 3, dtype=torch.float64) * 0.8 + 0.1
    table = grid.table.detach().requires_grad_()
    fn = lambda p, t: torch.func.functional_call(grid, {"table": t}, (p,))  # noqa: E731
    # x without grad: the fused Function's table gradient.
    assert torch.autograd.gradcheck(lambda t: fn(x, t), (table,))
    # x with grad: the autograd path, first and second order.
    assert torch.autograd.gradcheck(fn, (x.clone().requires_grad_(), table))
    assert torch.autograd.gradgradcheck(fn, (x.clone().requires_grad_(), table))


@pytest.mark.parametrize("impl", IMPLS)
def test_clamped_axes_get_zero_x_gradient(impl):
    grid = make_grid(impl)
    random_table(grid)
    x = torch.tensor([[1.5, 0.3, 0.4], [0.2, -0.5, 0.7]], requires_grad=True)
    (g,) = torch.autograd.grad(grid(x).sum(), x)
    assert g[0, 0] == 0 and g[1, 1] == 0
    assert g[0, 1] != 0 and g[1, 0] != 0
