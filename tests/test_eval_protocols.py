from __future__ import annotations

import numpy as np
import pytest
import trimesh
from scipy.io import savemat

from eval.filters import ObsMask, above_plane, crop_box, obs_mask_filter, thin_radius
from eval.geometry import RECORD_KEYS, evaluate_mesh, evaluate_points, tau_key
from eval.protocols import PROTOCOLS, resolve
from eval.sampling import sample_dtu, sample_dtu_oriented


def grid(z: float, n: int = 10, spacing: float = 1.0) -> np.ndarray:
    x, y = np.meshgrid(np.arange(n) * spacing, np.arange(n) * spacing, indexing="ij")
    return np.stack([x.ravel(), y.ravel(), np.full(n * n, z)], axis=-1)


def right_triangle(a: float, b: float) -> trimesh.Trimesh:
    v = np.array([[0.0, 0, 0], [a, 0, 0], [0, b, 0]])
    return trimesh.Trimesh(v, [[0, 1, 2]], process=False)


# --- DTU subdivision sampling ------------------------------------------------------------------


def test_dtu_subdivision_hand_triangle():
    # Legs l1 = 1, l2 = 0.5, A2 = 0.5: thr = 0.25·√(1·0.5/0.5) = 0.25, n1 = 4, n2 = 2.
    # a = (i+0.5)/4 ∈ {.125, .375, .625, .875, 1.125}, b = (j+0.5)/2 ∈ {.25, .75, 1.25};
    # a + b < 1 keeps (.125,.25), (.375,.25), (.625,.25), (.125,.75): 4 grid points + 3 vertices.
    pts = sample_dtu(right_triangle(1.0, 0.5), spacing=0.25)
    assert len(pts) == 7
    np.testing.assert_array_equal(pts[:3], [[0, 0, 0], [1, 0, 0], [0, 0.5, 0]])
    # i-major order, as the official mgrid; a scales v1 = (1, 0, 0), b scales v2 = (0, 0.5, 0)
    grid_pts = [[0.125, 0.125, 0], [0.125, 0.375, 0], [0.375, 0.125, 0], [0.625, 0.125, 0]]
    np.testing.assert_allclose(pts[3:], grid_pts)


def test_dtu_subdivision_drops_zero_area_and_tiny_triangles_but_keeps_vertices():
    v = np.array([[0.0, 0, 0], [1, 0, 0], [0, 0.5, 0], [2, 0, 0], [0.01, 0, 0], [0, 0.01, 0]])
    faces = [[0, 1, 2], [0, 1, 3], [0, 4, 5]]  # the hand triangle, a collinear one, a tiny one
    pts = sample_dtu(trimesh.Trimesh(v, faces, process=False), spacing=0.25)
    assert len(pts) == 6 + 4  # all six vertices + the hand triangle's four grid points
    with pytest.raises(ValueError, match="spacing"):
        sample_dtu(right_triangle(1, 1), spacing=0.0)


def _dtu_twin(mesh: trimesh.Trimesh, spacing: float) -> np.ndarray:
    """Plain per-triangle loop of the official semantics (the slow reference)."""
    out = [np.asarray(mesh.vertices, dtype=float)]
    for f in np.asarray(mesh.faces):
        p0, p1, p2 = np.asarray(mesh.vertices, dtype=float)[f]
        v1, v2 = p1 - p0, p2 - p0
        l1, l2, a2 = np.linalg.norm(v1), np.linalg.norm(v2), np.linalg.norm(np.cross(v1, v2))
        if not a2 > 0:
            continue
        thr = spacing * np.sqrt(l1 * l2 / a2)
        n1, n2 = np.floor(l1 / thr), np.floor(l2 / thr)
        for i in range(int(n1) + 1):
            for j in range(int(n2) + 1):
                a, b = (i + 0.5) / max(n1, 1e-7), (j + 0.5) / max(n2, 1e-7)
                if a + b < 1:
                    out.append((v1 * a + v2 * b + p0)[None])
    return np.concatenate(out)


def test_dtu_subdivision_matches_the_plain_loop_twin():
    mesh = trimesh.creation.icosphere(subdivisions=1, radius=1.3)
    mesh.vertices += np.random.default_rng(0).normal(scale=0.05, size=mesh.vertices.shape)
    np.testing.assert_allclose(sample_dtu(mesh, 0.2), _dtu_twin(mesh, 0.2), rtol=0, atol=1e-12)


def test_dtu_normals_are_unit_face_normals_on_grid_points():
    pts, nrm = sample_dtu_oriented(right_triangle(1.0, 0.5), spacing=0.25)
    np.testing.assert_allclose(nrm[3:], np.tile([0, 0, 1.0], (4, 1)))
    assert nrm.shape == pts.shape


# --- filters -------------------------------------------------------------------------------


def test_thin_radius_greedy_in_order():
    line = np.array([[x, 0.0, 0.0] for x in (0, 0.15, 0.3, 0.45, 0.6)])
    np.testing.assert_array_equal(thin_radius(line, 0.2), [0, 2, 4])
    # a distance equal to the radius counts as a neighbour (sklearn's radius_neighbors)
    exact = np.array([[0.0, 0, 0], [0.25, 0, 0], [0.5, 0, 0]])
    np.testing.assert_array_equal(thin_radius(exact, 0.25), [0, 2])
    np.testing.assert_array_equal(thin_radius(exact[::-1], 0.25), [0, 2])
    assert thin_radius(np.zeros((0, 3)), 0.2).shape == (0,)
    with pytest.raises(ValueError, match="radius"):
        thin_radius(line, -1.0)


def test_thin_radius_matches_the_ports_mask_loop():
    # The DTU port's loop, literally: neighbours within ≤ r (self included), then
    # `if mask[curr]: mask[idxs] = 0; mask[curr] = 1`.
    pts = np.random.default_rng(3).random((400, 3))
    dist = np.linalg.norm(pts[:, None] - pts[None], axis=-1)  # [400, 400]
    mask = np.ones(len(pts), dtype=bool)
    for curr in range(len(pts)):
        if mask[curr]:
            mask[np.flatnonzero(dist[curr] <= 0.1)] = False
            mask[curr] = True
    np.testing.assert_array_equal(thin_radius(pts, 0.1), np.flatnonzero(mask))


def test_obs_mask_filter_box_grid_and_rounding():
    mask = np.zeros((11, 11, 11), dtype=bool)
    mask[2, 2, 2] = True
    obs = ObsMask(mask, np.array([[0.0, 0, 0], [10, 10, 10]]), 1.0)
    pts = np.array(
        [
            [2.2, 2.4, 1.6],  # rounds to (2, 2, 2): observed
            [2.5, 2.0, 2.0],  # 2.5 rounds half to even → 2: observed
            [3.5, 2.0, 2.0],  # → 4: in the box, not observed
            [-60.0, 0, 0],  # on the lower box face (≥ BB_min − 60): in the box, off the grid
            [-60.1, 0, 0],  # below it: out
            [129.9, 0, 0],  # below BB_max + 120: in the box, off the grid
            [130.0, 0, 0],  # not < BB_max + 120: out
        ]
    )
    in_box, in_obs = obs_mask_filter(pts, obs, patch=60.0)
    np.testing.assert_array_equal(in_box, [1, 1, 1, 1, 0, 1, 0])
    np.testing.assert_array_equal(in_obs, [1, 1, 0, 0, 0, 0, 0])


def test_above_plane_is_strict_and_crop_box_is_inclusive():
    pts = np.array([[0.0, 0, 0.5], [0, 0, 1.0], [0, 0, 1.5]])
    np.testing.assert_array_equal(above_plane(pts, [0, 0, 1, -1]), [0, 0, 1])  # z − 1 > 0
    np.testing.assert_array_equal(crop_box(pts, [[0, 0, 0.5], [1, 1, 1]]), [1, 1, 0])


# --- DTU protocol end to end ----------------------------------------------------------------


def dtu_points():
    """GT: a 10×10 grid (spacing 1 mm) at z = 0. Pred: the same at z = 0.5 plus two outliers at
    distances 20 (exactly the cut, excluded: strict <) and 30."""
    pred = np.concatenate([grid(0.5), [[0.0, 0.0, 20.0], [9.0, 9.0, 30.0]]])
    return pred, grid(0.0)


def test_dtu_outlier_cut_is_strict_and_only_on_the_means():
    pred, gt = dtu_points()
    rec = evaluate_points(pred, gt, protocol="dtu", taus=[1.0])
    assert rec["protocol"] == "dtu" and rec["status"] == "ok"
    assert rec["acc"] == 0.5 and rec["comp"] == 0.5 and rec["chamfer"] == 0.5
    assert rec["precision"] == pytest.approx(100 / 102)  # the outliers still count as misses
    assert rec["recall"] == 1.0
    p = rec["protocol_params"]
    assert (p["spacing"], p["thin"], p["max_dist"], p["patch"]) == (0.2, 0.2, 20.0, 60.0)
    assert p["points"] == {"pred": 102, "gt": 100}


def test_dtu_obs_mask_culls_accuracy_and_plane_filters_completeness():
    pred, gt = dtu_points()
    mask = np.zeros((10, 10, 40), dtype=bool)
    mask[:5] = True  # observed where x rounds to 0..4
    obs = ObsMask(mask, np.zeros((2, 3)), 1.0)
    rec = evaluate_points(pred, gt, protocol="dtu", taus=[1.0], obs_mask=obs, plane=[1, 0, 0, -4.5])
    # accuracy over the 50 observed grid points + the outlier at (0,0,20) (cut from the mean);
    # completeness over the GT with x > 4.5, matched against the whole box-filtered prediction.
    assert rec["acc"] == 0.5 and rec["comp"] == 0.5
    assert rec["precision"] == pytest.approx(50 / 51)
    assert rec["protocol_params"]["points"] == {"pred": 51, "gt": 50}
    assert rec["protocol_params"]["obs_mask"]["shape"] == [10, 10, 40]
    assert rec["protocol_params"]["plane"] == [1.0, 0.0, 0.0, -4.5]


def test_dtu_reads_the_official_mat_files(tmp_path):
    pred, gt = dtu_points()
    mask = np.zeros((10, 10, 40), dtype=np.uint8)
    mask[:5] = 1
    savemat(tmp_path / "ObsMask1_10.mat", {"ObsMask": mask, "BB": np.zeros((2, 3)), "Res": 1.0})
    savemat(tmp_path / "Plane1.mat", {"P": np.array([[1.0], [0], [0], [-4.5]])})
    rec = evaluate_points(
        pred, gt, protocol="dtu", taus=[1.0],
        obs_mask=tmp_path / "ObsMask1_10.mat", plane=str(tmp_path / "Plane1.mat"),
    )  # fmt: skip
    assert rec["protocol_params"]["points"] == {"pred": 51, "gt": 50}
    assert rec["protocol_params"]["obs_mask"]["source"].endswith("ObsMask1_10.mat")
    with pytest.raises(FileNotFoundError, match="Plane9.mat"):
        evaluate_points(pred, gt, protocol="dtu", plane=tmp_path / "Plane9.mat")


def test_dtu_all_points_beyond_the_cut_is_a_failure():
    rec = evaluate_points(grid(25.0), grid(0.0), protocol="dtu")
    assert rec["status"] == "failed" and "max_dist" in rec["reason"]
    assert rec["acc"] == float("inf") and rec["f1"] == 0.0


def test_dtu_on_meshes_samples_and_thins_both():
    sphere = trimesh.creation.icosphere(subdivisions=3, radius=5.0)  # mm
    rec = evaluate_mesh(sphere, sphere, protocol="dtu")
    assert rec["status"] == "ok" and rec["f1"] == 1.0
    assert rec["acc"] < 0.05 and rec["comp"] < 0.05  # same surface, thinned independently
    with pytest.raises(ValueError, match="n_points does not apply"):
        evaluate_mesh(sphere, sphere, protocol="dtu", n_points=1000)


# --- TnT and UrbanScene3D -------------------------------------------------------------------


def test_tnt_crops_and_voxel_downsamples_at_half_tau():
    gt = grid(0.0, n=5, spacing=0.1)
    # one point doubled 0.001 away (merged by the τ/2 = 0.005 voxels) and one far outlier
    pred = np.concatenate([gt + [0, 0, 0.002], [[0.001, 0, 0.002]], [[5.0, 5.0, 5.0]]])
    rec = evaluate_points(pred, gt, protocol="tnt", taus=[0.01], crop=[[-1, -1, -1], [1, 1, 1]])
    assert rec["protocol_params"]["voxel"] == 0.005
    assert rec["protocol_params"]["points"] == {"pred": 25, "gt": 25}
    assert (rec["precision"], rec["recall"], rec["f1"]) == (1.0, 1.0, 1.0)
    uncropped = evaluate_points(pred, gt, protocol="tnt", taus=[0.01])
    assert uncropped["precision"] == pytest.approx(25 / 26)


def test_urban_chamfer_is_the_sum():
    rec = evaluate_points(grid(0.25), grid(0.0), protocol="urban")
    assert rec["acc"] == rec["comp"] == 0.25 and rec["chamfer"] == 0.5
    assert rec["overall50"] == 0.25  # (acc50 + comp50) / 2, MegaSurf's Overall
    assert rec["protocol_params"]["chamfer"] == "acc + comp"


# --- protocol records and validation --------------------------------------------------------


@pytest.mark.parametrize("name", [n for n in PROTOCOLS if n != "synthetic-obs"])  # needs obs
def test_every_protocol_records_name_and_parameters(name):
    mesh = trimesh.creation.icosphere(subdivisions=2, radius=2.0)
    kwargs = {} if name == "dtu" else {"n_points": 2000}
    rec = evaluate_mesh(mesh, mesh, protocol=name, seed=4, **kwargs)
    assert tuple(rec) == RECORD_KEYS and rec["protocol"] == name
    params = rec["protocol_params"]
    assert params["seed"] == 4 and params["taus"][0] == rec["tau"]
    assert params["follows"] == PROTOCOLS[name].follows


def test_resolve_rejects_bad_names_and_values():
    with pytest.raises(ValueError, match="did you mean 'dtu'"):
        resolve("dtuu")
    with pytest.raises(ValueError, match="did you mean 'max_dist'"):
        resolve("dtu", max_dst=3)
    with pytest.raises(ValueError, match="taus"):
        resolve("synthetic", taus=[-0.1])
    with pytest.raises(ValueError, match="max_dist"):
        resolve("dtu", max_dist=0)
    with pytest.raises(ValueError, match="crop"):
        resolve("tnt", crop=[1, 2, 3])
    with pytest.raises(ValueError, match="n_points"):
        resolve("synthetic", n_points=0)
    with pytest.raises(ValueError, match="spacing"):
        resolve("dtu", spacing="fine")
    with pytest.raises(ValueError, match="plane"):
        resolve("dtu", plane=[0, 0, 1])


# --- TnT: per-τ voxels and the ICP refinement ------------------------------------------------


def noisy_plane(seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """GT: 4,000 points on the unit square; prediction: 4,000 others scattered 0.012 around it,
    so that F-scores at 0.005 and 0.02 depend on how the clouds are voxelized."""
    rng = np.random.default_rng(seed)
    gt = np.concatenate([rng.random((4000, 2)), np.zeros((4000, 1))], axis=1)
    pred = np.concatenate([rng.random((4000, 2)), rng.normal(0, 0.012, (4000, 1))], axis=1)
    return pred, gt


def test_tnt_f1_at_each_tau_uses_voxel_half_that_tau():
    pred, gt = noisy_plane()
    rec = evaluate_points(pred, gt, protocol="tnt", taus=[0.01, 0.005, 0.02])
    assert rec["protocol_params"]["voxel"] == 0.005 and rec["protocol_params"]["voxel_per_tau"]
    for tau in (0.005, 0.02):  # each as if the official tool ran with that τ
        alone = evaluate_points(pred, gt, protocol="tnt", taus=[tau])
        assert rec["f1_at"][tau_key(tau)] == alone["f1"]
        shared = evaluate_points(pred, gt, protocol="tnt", taus=[tau], voxel=0.005)
        assert shared["f1"] != alone["f1"]  # the former shared-voxel figure differs here
    assert rec["f1_at"]["0.01"] == rec["f1"]
    # a fixed voxel is used for every τ, as given
    fixed = evaluate_points(pred, gt, protocol="tnt", taus=[0.01, 0.02], voxel=0.005)
    assert "voxel_per_tau" not in fixed["protocol_params"]
    assert fixed["f1_at"]["0.02"] == shared["f1"]


def asymmetric_mesh() -> trimesh.Trimesh:
    """A box with a ball on one corner and a post on another: no symmetry for ICP to slide on."""
    box = trimesh.creation.box(extents=(1.0, 0.6, 0.3))
    ball = trimesh.creation.icosphere(subdivisions=3, radius=0.2)
    ball.apply_translation([0.4, 0.25, 0.2])
    post = trimesh.creation.cylinder(radius=0.05, height=0.5)
    post.apply_translation([-0.4, -0.2, 0.3])
    return trimesh.util.concatenate([box, ball, post])


def test_tnt_refine_icp_recovers_a_small_rigid_and_scale_displacement():
    from scipy.spatial.transform import Rotation

    gt = asymmetric_mesh()
    moved = np.eye(4)
    moved[:3, :3] = 1.01 * Rotation.from_euler("xyz", [1.0, -1.5, 2.0], degrees=True).as_matrix()
    moved[:3, 3] = [0.01, -0.008, 0.006]
    pred = gt.copy()
    pred.apply_transform(moved)
    plain = evaluate_mesh(pred, gt, protocol="tnt", n_points=50_000, taus=[0.01])
    rec = evaluate_mesh(pred, gt, protocol="tnt", n_points=50_000, taus=[0.01], refine="icp")
    icp = rec["protocol_params"]["icp"]
    found = np.asarray(icp["transform"])
    assert np.allclose(found @ moved, np.eye(4), atol=2e-3)  # pred → GT undoes the displacement
    assert icp["scale"] == pytest.approx(1 / 1.01, abs=1e-3)
    assert icp["fitness"] > 0.99 and icp["inlier_rmse"] < 0.01
    assert rec["f1"] > 0.95 > plain["f1"]
    assert "icp" not in plain["protocol_params"]
    # run.py's own call stops each stage once the fitness stops changing (eval.registration):
    # one iteration in stages 1 and 2, so it moves less of the way
    official = evaluate_mesh(
        pred, gt, protocol="tnt", n_points=50_000, taus=[0.01], refine="icp-official"
    )
    off = np.asarray(official["protocol_params"]["icp"]["transform"]) @ moved
    assert np.abs(off - np.eye(4)).max() > np.abs(found @ moved - np.eye(4)).max()
    with pytest.raises(ValueError, match="refine"):
        resolve("tnt", refine="p2plane")
