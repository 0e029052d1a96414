"""Per-part metrics: part names and surface labels of synthetic scenes (synthetic.parts) and the
metrics per part (eval.part_metrics), against hand-computed and analytic values."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import torch
import trimesh
import yaml
from scipy.spatial.transform import Rotation

import synthetic
from eval.geometry import evaluate_mesh
from eval.part_metrics import PART_KEYS, evaluate_parts, per_part_metrics
from synthetic.groundtruth import ground_truth
from synthetic.parts import leaf_distances, part_names, surface_labels
from synthetic.scene import load_scene_file

BUNNY_SMALL = "stanford_bunny/bun_zipper_res2.ply"
CSG_NAMES = [
    "objects[0].children[0]:box",
    "objects[0].children[1]:sphere",  # the dent
    "objects[0].children[2]:cylinder",  # the tunnel
    "objects[1]:torus",
    "objects[2]:cone",
    "objects[3].children[0]:sphere",
    "objects[3].children[1]:capsule",
]

# Two placed objects: a rotated + translated subtraction (translated box minus translated sphere)
# and a scaled + translated union.
PLACED = [
    {
        "type": "subtraction",
        "material": "m",
        "translate": [0.1, -0.2, 0.15],
        "rotate": [30.0, 0.0, 45.0],
        "children": [
            {"type": "box", "half_size": [0.4, 0.3, 0.2], "translate": [0.05, 0.0, -0.1]},
            {"type": "sphere", "radius": 0.25, "translate": [0.05, 0.0, 0.1]},
        ],
    },
    {
        "type": "union",
        "material": "m",
        "scale": 0.5,
        "translate": [-0.6, 0.5, 0.2],
        "children": [
            {"type": "sphere", "radius": 0.3, "translate": [0.1, 0.0, 0.0]},
            {"type": "cylinder", "radius": 0.1, "height": 0.8, "translate": [-0.4, 0.0, 0.0]},
        ],
    },
]


def scene_file(tmp_path: Path, objects: list[dict]) -> synthetic.Scene:
    data = {
        "name": "parts",
        "description": "a hand-written scene for part tests",
        "cameras": {"rig": "sphere", "views": 4, "test_views": 1},
        "materials": {"m": {"type": "constant", "color": [0.5, 0.5, 0.5]}},
        "objects": objects,
    }
    path = tmp_path / "parts.yaml"
    path.write_text(yaml.safe_dump(data))
    return load_scene_file(path)


def placed(x: np.ndarray, *frames: tuple) -> np.ndarray:
    """World points of local points x [P, 3] through frames (translate, rotate, scale), innermost
    first: x ← s R x + t per frame (scipy's extrinsic 'xyz' Euler = Rz Ry Rx, as scene files)."""
    for t, r, s in frames:
        x = s * x @ Rotation.from_euler("xyz", r, degrees=True).as_matrix().T + np.asarray(t)
    return x


@pytest.fixture(scope="module")
def gt_cache(tmp_path_factory):
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("SURFBENCH_CACHE", str(tmp_path_factory.mktemp("cache")))
        yield


# ---- synthetic.parts ---------------------------------------------------------------------------


@pytest.mark.scan
def test_part_names_depth_first_with_paths_and_types(tmp_path):
    objects = [
        {
            "type": "subtraction",
            "material": "m",
            "children": [
                {"type": "box", "half_size": [0.5, 0.5, 0.5]},
                {
                    "type": "union",
                    "children": [
                        {"type": "sphere", "radius": 0.2},
                        {"type": "capsule", "a": [0, 0, 0], "b": [0, 0, 1], "radius": 0.1},
                    ],
                },
            ],
        },
        {"type": "torus", "major_radius": 0.3, "minor_radius": 0.05, "material": "m"},
        {"type": "mesh", "path": BUNNY_SMALL, "material": "m"},
    ]
    assert part_names(scene_file(tmp_path, objects)) == [
        "objects[0].children[0]:box",
        "objects[0].children[1].children[0]:sphere",
        "objects[0].children[1].children[1]:capsule",
        "objects[1]:torus",
        "objects[2]:mesh",
    ]


@pytest.mark.scan
def test_part_names_of_bundled_scenes():
    assert part_names(synthetic.load_scene("csg-object")) == CSG_NAMES
    assert part_names(synthetic.load_scene("sphere")) == ["objects[0]:sphere"]
    assert part_names(synthetic.load_scene("bunny")) == ["objects[0]:mesh"]


def test_surface_labels_compose_every_ancestor_placement(tmp_path):
    scene = scene_file(tmp_path, PLACED)
    op0 = ([0.1, -0.2, 0.15], [30.0, 0.0, 45.0], 1.0)
    op1 = ([-0.6, 0.5, 0.2], [0.0, 0.0, 0.0], 0.5)
    box_local = np.array([[0.45, 0.1, -0.2], [0.4, 0.25, 0.1], [0.05, 0.0, -0.3]])  # faces
    cavity = np.array(
        [[0.05, 0.0, -0.15], [0.05 + 0.25 * math.sqrt(0.5), 0.0, 0.1 - 0.25 * 0.5**0.5]]
    )
    ball = np.array([[0.4, 0.0, 0.0], [0.1, 0.0, 0.3]])  # on the sphere of radius 0.3 at x=0.1
    rod = np.array([[-0.4, 0.1, 0.0]])  # on the cylinder wall
    pts = np.concatenate([
        placed(box_local, op0),
        placed(cavity, op0),  # op-frame points: both children are placed in that frame
        placed(ball, op1),
        placed(rod, op1),
    ])  # fmt: skip
    labels = surface_labels(scene, pts)
    assert labels.dtype == np.int64
    assert labels.tolist() == [0, 0, 0, 1, 1, 2, 2, 3]
    # the points lie on the scene surface: every one has a leaf with |f| = 0
    # (1e-12 is the norm floor of synthetic.sdf: sqrt(max(|v|², 1e-24)))
    assert np.abs(leaf_distances(scene, pts)).min(axis=1).max() < 1e-9
    assert np.abs(scene.sdf(torch.from_numpy(pts)).numpy()).max() < 1e-9


def test_leaf_distances_are_scaled_world_distances(tmp_path):
    scene = scene_file(tmp_path, PLACED)
    op0 = ([0.1, -0.2, 0.15], [30.0, 0.0, 45.0], 1.0)
    op1 = ([-0.6, 0.5, 0.2], [0.0, 0.0, 0.0], 0.5)
    # 0.1 outside the radius-0.3 ball in the union's frame is 0.05 in the world (scale 0.5);
    # 0.03 inside the cavity's sphere is -0.03 (rotation keeps distances)
    p = np.concatenate([placed(np.array([[0.5, 0.0, 0.0]]), op1),
                        placed(np.array([[0.05, 0.0, -0.12]]), op0)])  # fmt: skip
    d = leaf_distances(scene, p)
    assert d.shape == (2, 4)
    assert d[0, 2] == pytest.approx(0.05, abs=1e-12)
    assert d[1, 1] == pytest.approx(-0.03, abs=1e-12)
    assert d[0, 3] == pytest.approx(0.5 * (0.9 - 0.1), abs=1e-12)  # cylinder wall 0.9 - 0.1 away


@pytest.mark.scan
def test_surface_labels_of_a_mesh_leaf(tmp_path):
    objects = [
        {"type": "mesh", "path": BUNNY_SMALL, "scale": 0.5, "translate": [0.4, 0, 0],
         "material": "m"},
        {"type": "sphere", "radius": 0.2, "translate": [-0.6, 0, 0], "material": "m"},
    ]  # fmt: skip
    scene = scene_file(tmp_path, objects)
    verts = np.asarray(scene.objects[0].shape.world_mesh().vertices)[::50]
    pts = np.concatenate([verts, [[-0.4, 0.0, 0.0], [-0.6, 0.0, 0.2]]])
    assert surface_labels(scene, pts).tolist() == [0] * len(verts) + [1, 1]


def test_surface_labels_edge_cases(tmp_path):
    scene = synthetic.load_scene("sphere")
    assert surface_labels(scene, np.zeros((0, 3))).shape == (0,)
    assert surface_labels(scene, np.array([[0.0, 0.0, -0.8]])).tolist() == [0]  # a single point
    with pytest.raises(ValueError, match=r"\[P, 3\]"):
        surface_labels(scene, np.zeros((4, 2)))
    with pytest.raises(ValueError, match="NaN"):
        surface_labels(scene, np.array([[np.nan, 0.0, 0.0]]))


def test_labels_chunk_boundary_does_not_change_results(monkeypatch, tmp_path):
    scene = scene_file(tmp_path, PLACED)
    pts = np.random.default_rng(0).uniform(-1, 1, (257, 3))
    whole = leaf_distances(scene, pts)
    monkeypatch.setattr("synthetic.parts.CHUNK", 100)
    np.testing.assert_allclose(leaf_distances(scene, pts), whole, rtol=0, atol=1e-14)


# ---- eval.part_metrics.per_part_metrics ----------------------------------------------------------

# part A: two GT points, part B: three; 1 apart so that every nearest neighbour is the twin point
GT_A = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
GT_B = np.array([[0.0, 1.0, 0.0], [1.0, 1.0, 0.0], [2.0, 1.0, 0.0]])
GT = np.concatenate([GT_A, GT_B])
LABELS = np.array([0, 0, 1, 1, 1])


def test_per_part_metrics_hand_example():
    pred = np.concatenate([GT_A, GT_B + [0.0, 0.0, 0.02]])
    rec = per_part_metrics(pred, GT, LABELS, ["a", "b", "c"], tau=0.01)
    a, b, c = rec["a"], rec["b"], rec["c"]
    assert set(a) == set(PART_KEYS)
    assert (a["comp"], a["recall"], a["acc"], a["precision"], a["f1"]) == (0, 1, 0, 1, 1)
    assert b["comp"] == pytest.approx(0.02) and b["acc"] == pytest.approx(0.02)
    assert (b["recall"], b["precision"], b["f1"]) == (0, 0, 0)
    assert (a["n_gt"], a["n_pred"], b["n_gt"], b["n_pred"]) == (2, 2, 3, 3)
    assert (a["share_comp"], b["share_comp"], a["share_acc"], b["share_acc"]) == (0, 1, 0, 1)
    assert c == {**dict.fromkeys(PART_KEYS), "n_gt": 0, "n_pred": 0}


def test_per_part_shares_and_strict_tau():
    # A: one point off by 0.004 → comp 0.002; B: all off by exactly 0.25 = τ → not counted
    pred = np.concatenate([GT_A + [[0.0, 0.0, 0.0], [0.0, 0.0, 0.004]], GT_B + [0.0, 0.0, 0.25]])
    rec = per_part_metrics(pred, GT, LABELS, ["a", "b"], tau=0.25, clamp=None)
    assert rec["a"]["comp"] == pytest.approx(0.002)
    assert rec["b"]["recall"] == 0.0 and rec["a"]["recall"] == 1.0
    total = 0.004 + 3 * 0.25
    assert rec["a"]["share_comp"] == pytest.approx(0.004 / total)
    assert rec["b"]["share_comp"] == pytest.approx(0.75 / total)
    assert rec["b"]["f1"] == 0.0 and rec["a"]["f1"] == 1.0


def test_part_without_predicted_points_and_clamp():
    # the prediction is part A exactly plus one point 3 away from everything; part B's GT points
    # are 1, 1 and √2 from it, clamped to 0.1 (the default is exact: below)
    pred = np.concatenate([GT_A, [[0.0, 0.0, 3.0]]])
    rec = per_part_metrics(pred, GT, LABELS, ["a", "b"], tau=0.01, clamp=0.1)
    assert rec["b"]["comp"] == pytest.approx(0.1)  # three clamped distances
    assert (rec["b"]["acc"], rec["b"]["precision"], rec["b"]["f1"]) == (None, None, 0.0)
    assert rec["b"]["recall"] == 0.0 and rec["b"]["n_pred"] == 0
    # the far point is beyond the clamp: it belongs to no part but counts in the acc shares
    assert rec["a"]["n_pred"] == 2 and rec["a"]["share_acc"] == 0.0
    exact = per_part_metrics(pred, GT, LABELS, ["a", "b"], tau=0.01)
    assert exact == per_part_metrics(pred, GT, LABELS, ["a", "b"], tau=0.01, clamp=None)
    assert exact["a"]["n_pred"] == 3 and exact["a"]["acc"] == pytest.approx(3.0 / 3)
    assert exact["b"]["comp"] == pytest.approx((2 + math.sqrt(2)) / 3)


def test_single_point_sets():
    rec = per_part_metrics(np.zeros((1, 3)), np.zeros((1, 3)), np.array([0]), ["only"], tau=0.01)
    assert rec["only"]["comp"] == 0 and rec["only"]["f1"] == 1
    assert rec["only"]["share_comp"] == 0.0  # no error to share


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"pred_points": np.zeros((0, 3))}, "pred_points must be a non-empty"),
        ({"gt_points": np.zeros((5, 2))}, "gt_points must be a non-empty"),
        ({"gt_labels": np.array([0, 0, 1])}, r"shape \(5,\)"),
        ({"gt_labels": LABELS.astype(float)}, "integer array"),
        ({"gt_labels": np.array([0, 0, 1, 1, 2])}, "must index names"),
        ({"names": ["a", "a"]}, "distinct"),
        ({"tau": 0.0}, "tau must be a finite number > 0"),
        ({"clamp": -1.0}, "clamp must be a finite number > 0 or None"),
    ],
)
def test_per_part_metrics_rejects_bad_arguments(kwargs, match):
    args = {"pred_points": GT, "gt_points": GT, "gt_labels": LABELS, "names": ["a", "b"]}
    with pytest.raises(ValueError, match=match):
        per_part_metrics(**{**args, "tau": 0.01, **kwargs})


# ---- eval.part_metrics.evaluate_parts ------------------------------------------------------------


def test_evaluate_parts_of_the_gt_mesh_itself(gt_cache):
    # a small rig: the parts' visible fractions (a sphere-traced volume, most of the time at the
    # default 48 views) are not what this test checks
    scene = synthetic.load_scene("sphere", {"gt.mesh_resolution": 64, "gt.points": 1000,
                                            "image.width": 32, "image.height": 32,
                                            "cameras.views": 8})  # fmt: skip
    mesh = ground_truth(scene)[0]
    rec = evaluate_parts(mesh, scene, n_points=20_000, tau=0.05)
    assert rec["status"] == "ok" and (rec["tau"], rec["n_points"]) == (0.05, 20_000)
    part = rec["parts"]["objects[0]:sphere"]
    assert (part["n_gt"], part["n_pred"], part["f1"], part["share_comp"]) == (20_000, 20_000, 1, 1)
    assert rec["unassigned"] == {"n_pred": 0, "share_acc": 0.0}
    # pred and GT are independent samples: the floor is the Poisson nearest-neighbour mean
    # 1 / (2 √ρ), ρ = n / area (≈ 0.010 here), not 0
    floor = 0.5 * math.sqrt(mesh.area / 20_000)
    assert part["comp"] == pytest.approx(floor, rel=0.1)
    assert part["acc"] == pytest.approx(floor, rel=0.1)
    # one part: the same points and numbers as the scene-level evaluation
    whole = evaluate_mesh(mesh, mesh, n_points=20_000, taus=[0.05])
    assert (part["comp"], part["acc"]) == (whole["comp"], whole["acc"])
    assert (part["recall"], part["precision"]) == (whole["recall"], whole["precision"])


@pytest.mark.parametrize(
    ("mesh", "reason"),
    [
        (trimesh.Trimesh(np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)), "no faces"),
        (trimesh.Trimesh([[0, 0, 0], [1, 0, 0], [2, 0, 0]], [[0, 1, 2]], process=False), "zero"),
        (
            trimesh.Trimesh([[np.nan, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]], process=False),
            "NaN",
        ),
    ],
)
def test_evaluate_parts_of_a_degenerate_mesh_is_a_failed_record(mesh, reason):
    scene = synthetic.load_scene("csg-object")
    rec = evaluate_parts(mesh, scene, n_points=1000)
    assert rec["status"] == "failed" and reason in rec["reason"]
    assert list(rec["parts"]) == CSG_NAMES
    part = rec["parts"][CSG_NAMES[1]]
    assert (part["comp"], part["acc"], part["f1"]) == (math.inf, math.inf, 0.0)


def test_evaluate_parts_rejects_bad_arguments():
    scene = synthetic.load_scene("sphere")
    mesh = trimesh.creation.icosphere()
    with pytest.raises(ValueError, match="tau"):
        evaluate_parts(mesh, scene, tau=-1.0)
    with pytest.raises(ValueError, match="n_points"):
        evaluate_parts(mesh, scene, n_points=0)


def test_csg_object_label_shares_match_analytic_areas(gt_cache):
    scene = synthetic.load_scene("csg-object", {"gt.mesh_resolution": 128, "gt.points": 50_000})
    mesh, pts, _ = ground_truth(scene)
    labels = surface_labels(scene, pts)
    share = np.bincount(labels, minlength=len(CSG_NAMES)) / len(labels)
    # areas by quadrature / closed form (see the report): dent = sphere cap below the box top
    # outside the tunnel, tunnel = cylinder wall inside the box outside the dent sphere
    torus = 4 * math.pi**2 * 0.35 * 0.035
    assert share[3] * mesh.area == pytest.approx(torus, rel=0.05)
    assert share[1] * mesh.area == pytest.approx(dent_area(), rel=0.05)
    assert share[2] * mesh.area == pytest.approx(tunnel_area(), rel=0.05)
    assert (share > 0.02).all()  # every part is on the surface
    # every GT point is on some leaf's surface (|f| at the GT tolerance) or in the knob's smooth
    # blend, where no operand is 0; a few blend points near the box are nearer the box (flat rule)
    d = np.abs(leaf_distances(scene, pts))  # [M, 7]
    off = d.min(axis=1) > 1e-4
    assert off.mean() < 0.05
    assert d[off][:, 5:].min(axis=1).max() < 0.05


def dent_area(n: int = 800) -> float:
    """Midpoint quadrature of the sphere (centre z 0.05, r 0.4) where z < 0 and outside the
    cylinder y² + (z + 0.45)² < 0.15²: ∫∫ r² sin θ dθ dφ."""
    th, ph = np.meshgrid((np.arange(n) + 0.5) * math.pi / n,
                         (np.arange(2 * n) + 0.5) * math.pi / n, indexing="ij")  # fmt: skip
    y, z = 0.4 * np.sin(th) * np.sin(ph), 0.05 + 0.4 * np.cos(th)
    keep = (z < 0) & (y**2 + (z + 0.45) ** 2 > 0.15**2)
    return float((0.16 * np.sin(th) * keep).sum() * (math.pi / n) ** 2)


def tunnel_area(n: int = 800) -> float:
    """Midpoint quadrature of the cylinder wall (axis x, y 0, z −0.45, r 0.15) for |x| < 0.55
    outside the dent sphere: ∫∫ r dφ dx."""
    u, x = np.meshgrid((np.arange(2 * n) + 0.5) * math.pi / n,
                       -0.55 + (np.arange(n) + 0.5) * 1.1 / n, indexing="ij")  # fmt: skip
    y, z = 0.15 * np.cos(u), -0.45 + 0.15 * np.sin(u)
    keep = x**2 + y**2 + (z - 0.05) ** 2 > 0.16
    return float((0.15 * keep).sum() * (math.pi / n) * (1.1 / n))
