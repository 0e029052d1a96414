from __future__ import annotations

import json
import math

import numpy as np
import pytest
import trimesh

from eval.geometry import (
    RECORD_KEYS,
    chamfer,
    evaluate_mesh,
    evaluate_points,
    nn_distances,
    percentile,
    precision_recall_f1,
    record_to_json,
    tau_key,
    trimmed_mean,
)
from eval.nn import morton_order, nn_query, nn_query_plain
from eval.sampling import sample_uniform


def square(z: float = 0.0, size: float = 1.0) -> trimesh.Trimesh:
    """The square [0, size]² at height z, two triangles."""
    v = np.array([[0, 0, z], [size, 0, z], [size, size, z], [0, size, z]], dtype=float)
    return trimesh.Trimesh(v, [[0, 1, 2], [0, 2, 3]], process=False)


def grid(z: float, n: int = 10, spacing: float = 1.0) -> np.ndarray:
    """n × n points at integer multiples of `spacing`, height z."""
    x, y = np.meshgrid(np.arange(n) * spacing, np.arange(n) * spacing, indexing="ij")
    return np.stack([x.ravel(), y.ravel(), np.full(n * n, z)], axis=-1)


# --- small pure functions, hand-computed -------------------------------------------------------


def test_chamfer_of_a_set_with_itself_is_zero():
    a = np.random.default_rng(0).random((500, 3))
    assert chamfer(a, a) == 0.0


def test_chamfer_hand_example():
    # a → b: distances 0 and 1 (mean 0.5); b → a: 0 (mean 0); CD = (0.5 + 0) / 2 = 0.25
    a = np.array([[0.0, 0, 0], [1, 0, 0]])
    b = np.array([[0.0, 0, 0]])
    assert chamfer(a, b) == pytest.approx(0.25)
    assert chamfer(np.zeros((1, 3)), np.array([[0.0, 0, 2]])) == 2.0


def test_chamfer_rejects_empty_sets():
    with pytest.raises(ValueError, match="non-empty"):
        chamfer(np.zeros((0, 3)), np.zeros((1, 3)))


def test_nn_distances_hand_example_and_edges():
    a = np.array([[0.0, 0, 0], [3, 4, 0]])
    b = np.array([[0.0, 0, 1], [3, 0, 0]])
    # (0,0,0): min(1, 3) = 1; (3,4,0): min(√(9+16+1), 4) = 4
    np.testing.assert_allclose(nn_distances(a, b), [1.0, 4.0])
    assert nn_distances(np.zeros((0, 3)), b).shape == (0,)
    with pytest.raises(ValueError, match="empty"):
        nn_distances(a, np.zeros((0, 3)))


def test_nn_query_matches_brute_force_twin():
    rng = np.random.default_rng(7)
    a, b = rng.normal(size=(300, 3)), rng.normal(size=(200, 3)) * [5, 1, 0.1]
    full = np.linalg.norm(a[:, None] - b[None], axis=-1)  # [300, 200]
    d, idx = nn_query(a, b)
    np.testing.assert_array_equal(idx, full.argmin(axis=1))
    np.testing.assert_allclose(d, full.min(axis=1), rtol=1e-12)


def test_morton_order_is_a_permutation_even_for_degenerate_sets():
    pts = np.random.default_rng(8).random((1000, 3))
    np.testing.assert_array_equal(np.sort(morton_order(pts)), np.arange(1000))
    same = np.ones((5, 3))  # zero extent
    np.testing.assert_array_equal(np.sort(morton_order(same)), np.arange(5))
    d, idx = nn_query(same, same[:1])
    assert d.tolist() == [0.0] * 5 and idx.tolist() == [0] * 5


def test_trimmed_mean_is_the_mean_of_the_smallest_p_percent():
    d = np.array([4.0, 1.0, 3.0, 2.0])
    assert trimmed_mean(d, 50) == 1.5  # k = 2: (1 + 2) / 2
    assert trimmed_mean(d, 95) == 2.0  # k = ⌊3.8⌋ = 3: (1 + 2 + 3) / 3
    assert trimmed_mean(d, 100) == 2.5  # all four
    assert trimmed_mean(np.arange(1.0, 21.0), 95) == 10.0  # k = 19: mean of 1..19
    assert trimmed_mean(np.array([7.0]), 50) == 7.0  # ⌊0.5⌋ = 0, but one point keeps its value


@pytest.mark.parametrize("p", [0, -5, 101])
def test_trimmed_mean_and_percentile_reject_bad_p(p):
    with pytest.raises(ValueError, match="percentage"):
        trimmed_mean(np.ones(3), p)
    with pytest.raises(ValueError, match="percentage"):
        percentile(np.ones(3), p)


def test_trimmed_mean_and_percentile_reject_empty():
    with pytest.raises(ValueError, match="empty"):
        trimmed_mean(np.zeros(0), 50)
    with pytest.raises(ValueError, match="empty"):
        percentile(np.zeros(0), 50)


def test_percentile_is_an_order_statistic():
    d = np.array([4.0, 1.0, 3.0, 2.0])  # sorted 1, 2, 3, 4
    assert percentile(d, 50) == 3.0  # sorted[⌊2⌋]
    assert percentile(d, 95) == 4.0  # sorted[⌊3.8⌋]
    assert percentile(d, 100) == 4.0  # clamped to the last
    assert percentile(d, 10) == 1.0  # sorted[⌊0.4⌋]
    assert percentile(np.array([7.0]), 95) == 7.0


def test_precision_recall_f1_counts_strictly_below_tau():
    d_pred, d_gt = np.array([0.25, 0.5]), np.array([0.25])
    assert precision_recall_f1(d_pred, d_gt, 0.25) == (0.0, 0.0, 0.0)  # 0.25 is not < 0.25
    p, r, f = precision_recall_f1(d_pred, d_gt, 0.5)
    assert (p, r) == (0.5, 1.0)
    assert f == pytest.approx(2 * 0.5 * 1.0 / 1.5)
    assert precision_recall_f1(np.zeros(0), d_gt, 1.0) == (0.0, 0.0, 0.0)


def test_tau_key():
    assert [tau_key(t) for t in (0.005, 0.01, 0.02, 1.0)] == ["0.005", "0.01", "0.02", "1"]


# --- evaluate_points / evaluate_mesh --------------------------------------------------------


def test_record_has_exactly_the_metrics_json_keys():
    rec = evaluate_points(grid(0.5), grid(0.0))
    assert tuple(rec) == RECORD_KEYS
    assert rec["status"] == "ok" and rec["reason"] == ""
    assert rec["protocol"] == "synthetic" and rec["tau"] == 0.01
    assert list(rec["f1_at"]) == ["0.005", "0.01", "0.02"]
    assert rec["protocol_params"]["taus"] == [0.01, 0.005, 0.02]
    extra = evaluate_points(grid(0.5), grid(0.0), percentiles=True)
    assert set(extra) - set(RECORD_KEYS) == {"acc_p50", "acc_p95", "comp_p50", "comp_p95"}


def test_exact_offset_grids_strictly_below_tau():
    # Every nearest neighbour is straight below/above: all distances are exactly 0.25.
    pred, gt = grid(0.25), grid(0.0)
    at = evaluate_points(pred, gt, taus=[0.25], clamp_dist=None)
    above = evaluate_points(pred, gt, taus=[0.25 + 1e-9], clamp_dist=None)
    assert at["acc"] == at["comp"] == at["chamfer"] == 0.25
    assert (at["precision"], at["recall"], at["f1"]) == (0.0, 0.0, 0.0)
    assert (above["precision"], above["recall"], above["f1"]) == (1.0, 1.0, 1.0)
    assert at["acc50"] == at["comp95"] == at["overall95"] == 0.25


def test_swapping_pred_and_gt_swaps_acc_and_comp():
    rng = np.random.default_rng(1)
    a, b = rng.random((300, 3)), rng.random((200, 3)) + 0.1
    ab, ba = evaluate_points(a, b, taus=[0.05, 0.1]), evaluate_points(b, a, taus=[0.05, 0.1])
    for x, y in (
        ("acc", "comp"),
        ("acc50", "comp50"),
        ("acc95", "comp95"),
        ("precision", "recall"),
    ):
        assert ab[x] == ba[y] and ab[y] == ba[x]
    assert ab["chamfer"] == ba["chamfer"] and ab["f1"] == ba["f1"]


def test_scaling_both_inputs_scales_distances():
    rng = np.random.default_rng(2)
    a, b = rng.random((400, 3)), rng.random((300, 3))
    s = 3.0
    base = evaluate_points(a, b, taus=[0.05], clamp_dist=0.5)
    scaled = evaluate_points(s * a, s * b, taus=[s * 0.05], clamp_dist=s * 0.5)
    for key in ("acc", "comp", "chamfer", "acc50", "acc95", "comp50", "overall95"):
        assert scaled[key] == pytest.approx(s * base[key], rel=1e-12)
    assert scaled["f1"] == base["f1"]


def test_scaled_meshes_give_scaled_distances():
    s = 7.0
    mesh, gt = trimesh.creation.icosphere(subdivisions=2), trimesh.creation.box()
    base = evaluate_mesh(mesh, gt, n_points=5000, seed=3, clamp_dist=None)
    big_mesh, big_gt = mesh.copy(), gt.copy()
    big_mesh.apply_scale(s)
    big_gt.apply_scale(s)
    scaled = evaluate_mesh(
        big_mesh,
        big_gt,
        n_points=5000,
        seed=3,
        taus=[s * t for t in (0.01, 0.005, 0.02)],
        clamp_dist=None,
    )
    for key in ("acc", "comp", "chamfer", "acc50", "comp95"):
        assert scaled[key] == pytest.approx(s * base[key], rel=1e-9)


def test_concentric_spheres_are_d_apart():
    r, d = 1.0, 0.05
    inner = trimesh.creation.icosphere(subdivisions=4, radius=r)
    outer = trimesh.creation.icosphere(subdivisions=4, radius=r + d)
    rec = evaluate_mesh(outer, inner, n_points=100_000)
    # Facets of the two scaled icospheres are d·cos(facet angle) ≈ 0.998 d apart; sampling adds
    # about δ²/2d with δ ≈ 0.006 the sample spacing: both well inside 2 %.
    assert rec["acc"] == pytest.approx(d, rel=0.02)
    assert rec["comp"] == pytest.approx(d, rel=0.02)
    assert rec["chamfer"] == pytest.approx(d, rel=0.02)
    assert rec["normal_consistency"] > 0.99


def test_offset_square_f1_is_one_above_and_zero_below_the_offset():
    d = 0.01
    rec = evaluate_mesh(square(z=d), square(z=0.0), taus=[0.02, 0.005], n_points=100_000)
    # Every distance is ≥ d (the planes are d apart); above 2d only a lateral gap of √3·d ≈ 0.017
    # could fail, which has probability exp(−π 0.017² · 1e5) ≈ e⁻⁹⁴ per point.
    assert rec["f1"] == 1.0
    assert rec["f1_at"] == {"0.005": 0.0, "0.02": 1.0}
    assert rec["normal_consistency"] == pytest.approx(1.0)


def test_normal_consistency_hand_values():
    pts = grid(0.0, n=3)
    up = np.tile([0.0, 0.0, 1.0], (9, 1))
    tilted = np.tile([0.6, 0.0, -0.8], (9, 1))  # |n · up| = 0.8
    rec = evaluate_points(pts, pts, pred_normals=tilted, gt_normals=up)
    assert rec["normal_consistency"] == pytest.approx(0.8)
    assert evaluate_points(pts, pts)["normal_consistency"] is None  # no normals: not computed


def test_same_seed_same_record_other_seed_other_samples():
    mesh, gt = (
        trimesh.creation.icosphere(subdivisions=2),
        trimesh.creation.icosphere(subdivisions=3),
    )
    a = evaluate_mesh(mesh, gt, n_points=3000, seed=5)
    b = evaluate_mesh(mesh, gt, n_points=3000, seed=5)
    c = evaluate_mesh(mesh, gt, n_points=3000, seed=6)
    assert a == b
    assert a["acc"] != c["acc"]
    # pred and GT draw from independent streams: a mesh against itself shows the sampling floor
    floor = evaluate_mesh(mesh, mesh, n_points=3000)
    assert 0 < floor["chamfer"] < 0.05


def test_sample_uniform_is_seeded_and_on_the_surface():
    pts, nrm = sample_uniform(square(z=2.0), 1000, seed=4)
    again, _ = sample_uniform(square(z=2.0), 1000, seed=4)
    np.testing.assert_array_equal(pts, again)
    np.testing.assert_allclose(pts[:, 2], 2.0, rtol=1e-12)  # barycentric sums round in the last bit
    assert pts[:, :2].min() >= 0 and pts[:, :2].max() <= 1 + 1e-12
    np.testing.assert_allclose(np.abs(nrm[:, 2]), 1.0)
    with pytest.raises(ValueError, match="n must be"):
        sample_uniform(square(), 0)


# --- edge cases: recorded failures, never crashes or NaN ----------------------------------------


def assert_failed(rec: dict, reason_part: str) -> None:
    assert tuple(rec) == RECORD_KEYS
    assert rec["status"] == "failed" and reason_part in rec["reason"]
    assert rec["acc"] == rec["comp"] == rec["chamfer"] == rec["overall95"] == math.inf
    assert rec["precision"] == rec["recall"] == rec["f1"] == 0.0
    assert set(rec["f1_at"].values()) == {0.0}


def test_empty_mesh_is_a_failed_record():
    assert_failed(evaluate_mesh(trimesh.Trimesh(), square()), "no faces")


def test_nan_vertices_are_a_failed_record():
    v = np.array([[0, 0, 0], [1, 0, 0], [0, np.nan, 0]], dtype=float)
    mesh = trimesh.Trimesh(v, [[0, 1, 2]], process=False)
    assert_failed(evaluate_mesh(mesh, square()), "NaN")


def test_zero_area_mesh_is_a_failed_record():
    v = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0]], dtype=float)  # collinear
    mesh = trimesh.Trimesh(v, [[0, 1, 2]], process=False)
    assert_failed(evaluate_mesh(mesh, square()), "zero surface area")


def test_bad_prediction_points_are_failed_records():
    assert_failed(evaluate_points(np.zeros((0, 3)), grid(0.0)), "no points")
    bad = grid(0.0)
    bad[3, 1] = np.inf
    assert_failed(evaluate_points(bad, grid(0.0)), "NaN or inf")


def test_single_prediction_point():
    rec = evaluate_points(np.array([[0.0, 0.0, 0.5]]), grid(0.0), taus=[1.0], clamp_dist=None)
    assert rec["status"] == "ok"
    assert rec["acc"] == rec["acc50"] == rec["acc95"] == 0.5
    assert rec["precision"] == 1.0
    assert rec["recall"] == pytest.approx(
        np.mean(np.linalg.norm(grid(0.0) - [0, 0, 0.5], axis=1) < 1)
    )


def test_broken_ground_truth_raises():
    with pytest.raises(ValueError, match="non-empty"):
        evaluate_points(grid(0.0), np.zeros((0, 3)))
    bad = grid(0.0)
    bad[0, 0] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        evaluate_points(grid(0.0), bad)
    with pytest.raises(ValueError, match="ground-truth mesh"):
        evaluate_mesh(square(), trimesh.Trimesh())
    with pytest.raises(ValueError, match="ground-truth normals"):
        evaluate_points(grid(0.0), grid(0.0), gt_normals=np.full((100, 3), np.nan))
    with pytest.raises(ValueError, match="pred_normals"):
        evaluate_points(grid(0.0), grid(0.0), pred_normals=np.ones((3, 3)))


def test_missing_and_unreadable_files_raise_naming_the_path(tmp_path):
    missing = tmp_path / "nope.ply"
    with pytest.raises(FileNotFoundError, match="nope.ply"):
        evaluate_mesh(missing, square())
    junk = tmp_path / "junk.ply"
    junk.write_text("not a mesh")
    with pytest.raises(ValueError, match="junk.ply"):
        evaluate_mesh(square(), junk)


def test_failed_record_serializes_as_strict_json():
    text = record_to_json(evaluate_mesh(trimesh.Trimesh(), square()))

    def reject(name):
        raise AssertionError(f"non-standard JSON constant {name}")

    data = json.loads(text, parse_constant=reject)
    assert data["acc"] is None and data["status"] == "failed"


def test_gt_as_points_with_normals_and_as_file(tmp_path):
    gt_mesh = square()
    pts, nrm = sample_uniform(gt_mesh, 20_000, seed=9)
    from_points = evaluate_mesh(square(z=0.01), (pts, nrm), n_points=20_000, taus=[0.02])
    assert from_points["status"] == "ok" and from_points["normal_consistency"] == pytest.approx(1.0)
    path = tmp_path / "gt.ply"
    gt_mesh.export(path)
    from_file = evaluate_mesh(square(z=0.01), path, n_points=20_000, taus=[0.02])
    # 20k samples per unit area: lateral gaps ρ with E[ρ²] = 1/(π·2e4) add E[ρ²]/2d ≈ 0.0008
    assert from_file["acc"] == pytest.approx(0.0108, abs=0.0005)


def test_nn_query_is_exact_for_far_points():
    # hand-made: b has points at distance 1 and 3 from the two queries; no bound, no clamp
    a = np.zeros((2, 3))
    a[1] = [0.0, 0.0, 10.0]
    b = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 13.0]])
    d, idx = nn_query(a, b)
    assert np.allclose(d, [1.0, 3.0]) and list(idx) == [0, 1]


def shell_pair(seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """GT on the unit sphere, prediction on a sphere of radius 0.5: every distance is 0.5."""
    rng = np.random.default_rng(seed)
    gt = rng.normal(size=(2000, 3))
    gt /= np.linalg.norm(gt, axis=1, keepdims=True)
    return gt * 0.5, gt


def test_synthetic_headline_is_unclamped_and_the_clamped_figure_has_its_own_keys():
    pred, gt = shell_pair()  # every prediction point 0.5 away: beyond the 0.1 clamp
    rec = evaluate_points(pred, gt)
    assert rec["protocol_params"]["clamp_dist"] == 0.1
    # the standard means: the true distance is 0.5 up to the spacing of the 2000 GT points
    assert rec["acc"] == pytest.approx(0.5, abs=0.02) and rec["comp"] == pytest.approx(0.5)
    assert rec["chamfer"] == (rec["acc"] + rec["comp"]) / 2
    # the p % Averages on unclamped distances too
    assert rec["acc50"] > 0.45 and rec["comp95"] == pytest.approx(0.5)
    assert rec["overall95"] == (rec["acc95"] + rec["comp95"]) / 2
    # the clamped figure: every distance clamped at 0.1
    for key in ("acc_clamped", "comp_clamped", "chamfer_clamped"):
        assert rec[key] == pytest.approx(0.1, rel=1e-12)
    assert rec["f1"] == 0.0
    assert evaluate_points(pred, gt, clamp_dist=None)["chamfer_clamped"] is None
    other = evaluate_points(pred, gt, clamp_dist=0.3)
    assert other["chamfer_clamped"] == pytest.approx(0.3) and other["chamfer"] == rec["chamfer"]


def old_clamped_figures(pred: np.ndarray, gt: np.ndarray, clamp: float) -> tuple:
    """The synthetic protocol's former acc / comp / chamfer: a bounded cKDTree query that gives
    exact distances below the bound and the bound beyond, then plain means."""
    from scipy.spatial import cKDTree

    def side(a, b):
        d = cKDTree(b).query(a, k=1, distance_upper_bound=clamp)[0]
        d[~np.isfinite(d)] = clamp
        return float(d.mean())

    acc, comp = side(pred, gt), side(gt, pred)
    return acc, comp, 0.5 * (acc + comp)


def test_chamfer_clamped_reproduces_the_old_clamped_figure_bit_for_bit():
    # a reconstruction with a hole and a floater: many distances on both sides of the clamp
    gt_mesh = trimesh.creation.icosphere(subdivisions=3, radius=0.5)
    pred_mesh = gt_mesh.copy()
    pred_mesh.vertices *= 1.01
    keep = pred_mesh.triangles_center[:, 2] < 0.3  # a hole over the north cap
    pred_mesh.update_faces(keep)
    floater = trimesh.creation.icosphere(subdivisions=1, radius=0.05)
    floater.apply_translation([0.0, 0.0, 0.9])
    pred_mesh = trimesh.util.concatenate([pred_mesh, floater])
    rec = evaluate_mesh(pred_mesh, gt_mesh, n_points=20_000, seed=4)
    pred, _ = sample_uniform(pred_mesh, 20_000, seed=[4, 0])
    gt, _ = sample_uniform(gt_mesh, 20_000, seed=[4, 1])
    acc, comp, cd = old_clamped_figures(pred, gt, 0.1)
    assert (rec["acc_clamped"], rec["comp_clamped"], rec["chamfer_clamped"]) == (acc, comp, cd)
    assert rec["chamfer"] > 1.2 * rec["chamfer_clamped"]  # the clamp had hidden a lot


def test_normal_consistency_counts_far_points_with_their_nearest_normal():
    # every prediction point is 0.5 from the GT (beyond the old clamp, which scored 0 there):
    # now each scores |n · n_nn|
    pts = grid(0.0, n=3)
    up = np.tile([0.0, 0.0, 1.0], (9, 1))
    tilted = np.tile([0.6, 0.0, -0.8], (9, 1))
    rec = evaluate_points(pts + [0.0, 0.0, 0.5], pts, pred_normals=tilted, gt_normals=up)
    assert rec["normal_consistency"] == pytest.approx(0.8)


def test_urban_p_index_is_the_official_integer_one():
    # n = 1999: (n / 100) * p in C++ integer arithmetic is 19 * 95 = 1805 (floor rule: 1899)
    d = np.arange(1, 2000, dtype=np.float64)  # 1 .. 1999, the k smallest are 1 .. k
    assert trimmed_mean(d, 95, rule="urban") == (1805 + 1) / 2
    assert trimmed_mean(d, 95) == (1899 + 1) / 2
    assert percentile(d, 95, rule="urban") == 1806.0  # sorted[1805]
    assert percentile(d, 50, rule="urban") == 951.0  # sorted[19 * 50]
    # equal when 100 divides n
    d2 = np.arange(1, 2001, dtype=np.float64)
    assert trimmed_mean(d2, 95, rule="urban") == trimmed_mean(d2, 95)
    # in the records: urban takes the official index, synthetic keeps ⌊n·p/100⌋
    gt = np.zeros((1999, 3))
    pred = np.stack([d, np.zeros(1999), np.zeros(1999)], axis=-1) * 1e-3  # d_acc = d / 1000
    urban = evaluate_points(pred, gt[:1], protocol="urban", percentiles=True)
    synth = evaluate_points(pred, gt[:1], percentiles=True)
    assert urban["acc95"] == pytest.approx(0.903, rel=1e-12)  # mean of 1 .. 1805, / 1000
    assert synth["acc95"] == pytest.approx(0.950, rel=1e-12)  # mean of 1 .. 1899, / 1000
    assert urban["acc_p95"] == pytest.approx(1.806, rel=1e-12)
    assert synth["acc_p95"] == pytest.approx(1.900, rel=1e-12)


def test_fast_exact_query_equals_the_plain_reference_on_many_far_points():
    # GT: a sphere; prediction: the sphere with its north cap missing (GT points up to ~0.35
    # from it), a floater far outside and a blob at the centre (every GT point ~0.5 away): most
    # distances are far beyond any bound the old path used
    gt, _ = sample_uniform(trimesh.creation.icosphere(subdivisions=4, radius=0.5), 30_000, seed=1)
    pred = gt[gt[:, 2] < 0.2] * 1.002
    rng = np.random.default_rng(3)
    floater = rng.normal(size=(2000, 3)) * 0.02 + [0.0, 0.0, 1.2]
    blob = rng.normal(size=(500, 3)) * 0.01
    pred = np.concatenate([pred, floater, blob])
    for a, b in ((pred, gt), (gt, pred)):
        d, idx = nn_query(a, b)
        d_ref, idx_ref = nn_query_plain(a, b)
        assert (d >= 0.1).sum() > 2000  # many far points on each side
        assert np.array_equal(d, d_ref) and np.array_equal(idx, idx_ref)
