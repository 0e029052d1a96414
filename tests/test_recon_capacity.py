"""model.size=auto (recon/capacity.py): each piece of the rule on hand-made cases, the rule on
small renders (a farther scene, a plane against a sphere, city-block against its twice-as-wide
twin), the config's guards, the run's record and the run id."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import yaml

import synthetic
from recon import capacity as cap
from recon.config import ConfigError, make_config
from recon.model import SurfaceModel, count_params
from synthetic.library import scene_path

SMALL = {"image.width": 32, "image.height": 32, "cameras.views": 12, "cameras.test_views": 1}


def _box(shape, lo, hi):
    occ = np.zeros(shape, dtype=bool)
    occ[tuple(slice(a, b) for a, b in zip(lo, hi))] = True
    return occ


# --- the voxel surface: exposed faces, their centres and normals ---


def test_exposed_faces_by_hand():
    assert cap.exposed_faces(_box((3, 3, 3), (1, 1, 1), (2, 2, 2))) == 6  # one voxel
    # a 2 x 2 x 1 slab: top 4 + bottom 4 + four sides of 2 faces = 16
    assert cap.exposed_faces(_box((4, 4, 3), (1, 1, 1), (3, 3, 2))) == 16
    # touching the grid's border counts as exposed: the same slab in a grid of its own size
    assert cap.exposed_faces(np.ones((2, 2, 1), dtype=bool)) == 16
    assert cap.exposed_faces(np.zeros((4, 4, 4), dtype=bool)) == 0


def test_a_flat_plate_exposes_fewer_faces_than_a_ball_of_the_same_extent():
    n = 32  # extent in voxels
    plate = _box((n, n, 3), (0, 0, 1), (n, n, 2))  # one voxel thick: 2 n² + 4 n faces
    assert cap.exposed_faces(plate) == 2 * n * n + 4 * n
    c = (np.indices((n, n, n)) + 0.5 - n / 2) / (n / 2)
    ball = (c**2).sum(0) <= 1.0
    # a digital ball is one run per axis line: 2 faces per column hitting it, 3 axes, so about
    # 3 · 2 · π R² = 6π R² (R = n / 2), the sphere's ∫ |n|_1 dA
    assert cap.exposed_faces(ball) == pytest.approx(6 * math.pi * (n / 2) ** 2, rel=0.03)
    assert cap.exposed_faces(plate) < 0.5 * cap.exposed_faces(ball)


def test_hull_faces_centres_and_outward_normals():
    hull = cap.Hull(_box((3, 3, 3), (1, 1, 1), (2, 2, 2)), np.zeros(3), 2.0, "test")
    centres, normals = cap.hull_faces(hull)
    assert len(centres) == 6 == cap.exposed_faces(hull.occupied)
    got = {(tuple(c), tuple(n)) for c, n in zip(centres.tolist(), normals.tolist())}
    # the voxel spans [2, 4]^3 (voxel edge 2): faces at 2 and 4 along each axis
    assert ((3.0, 3.0, 2.0), (0.0, 0.0, -1.0)) in got and ((3.0, 3.0, 4.0), (0.0, 0.0, 1.0)) in got
    assert ((2.0, 3.0, 3.0), (-1.0, 0.0, 0.0)) in got and ((3.0, 4.0, 3.0), (0.0, 1.0, 0.0)) in got


# --- cameras: footprints, facing, the hull ---


def _camera(f=100.0, size=100, z=0.0):
    """One camera at (0, 0, z) looking along +z (c2w = identity, OpenCV axes)."""
    k = np.array([[f, 0, size / 2], [0, f, size / 2], [0, 0, 1.0]])
    c2w = np.eye(4)
    c2w[2, 3] = z
    return k, c2w


def test_point_footprints_by_hand():
    k, c2w = _camera()
    pts = np.array([[0.0, 0.0, 2.0], [0.0, 0.0, -1.0], [5.0, 0.0, 1.0]])  # ahead, behind, outside
    fp = cap.point_footprints(pts, k[None], c2w[None], (100, 100))
    assert fp[0] == pytest.approx(2.0 / 100) and np.isinf(fp[1]) and np.isinf(fp[2])
    k2, c2w2 = _camera(z=1.0)  # a second camera 1 closer: the finest footprint wins
    fp = cap.point_footprints(pts[:1], np.stack([k, k2]), np.stack([c2w, c2w2]), (100, 100))
    assert fp[0] == pytest.approx(1.0 / 100)


def test_only_faces_some_camera_faces_count():
    k, c2w = _camera()
    pts = np.array([[0.0, 0.0, 2.0], [0.0, 0.0, 2.0]])
    normals = np.array([[0.0, 0.0, -1.0], [0.0, 0.0, 1.0]])  # towards the camera, away from it
    assert cap.facing_some_view(pts, normals, k[None], c2w[None], (100, 100)).tolist() == [
        True,
        False,
    ]


def test_visual_hull_carves_what_a_mask_leaves_out():
    k, c2w = _camera(f=50.0)
    masks = np.zeros((1, 100, 100), dtype=bool)
    masks[0, 45:55, 45:55] = True  # a square around the image centre
    bbox = np.array([[-1.0, -1.0, 1.0], [1.0, 1.0, 3.0]])
    hull = cap.visual_hull(k[None], c2w[None], masks, (100, 100), bbox, 16)
    assert hull.occupied.shape == (16, 16, 16) and hull.voxel == pytest.approx(0.125)
    # the axis is kept at every depth; a corner column (far outside the square) is carved
    assert hull.occupied[7:9, 7:9, :].all() and not hull.occupied[0, 0, :].any()
    everything = cap.visual_hull(k[None], c2w[None], None, (100, 100), bbox, 16)
    assert everything.occupied.all() and everything.source == "bbox (no masks)"


# --- the three numbers ---


def test_finest_resolution_by_hand():
    assert cap.finest_resolution(2.1, 0.014, 1.0, 16) == 150
    assert cap.finest_resolution(2.1, 0.014, 2.0, 16) == 75  # cells of two footprints
    assert cap.finest_resolution(2.1, 1.0, 1.0, 16) == 16  # never below the base


def test_occupied_cells_by_hand():
    assert cap.occupied_cells(1.0, 0.1) == pytest.approx(100.0)  # a unit square, axis-aligned
    # a unit sphere: ∫ |n|_1 dA = 1.5 · 4π
    assert cap.occupied_cells(6 * math.pi, 0.1) == pytest.approx(600 * math.pi)


def test_table_log2_by_hand():
    assert cap.table_log2(100_000, 16.0) == 13  # log2(6,250) = 12.61: load 12.2 at 2^13
    assert cap.table_log2(65_536, 16.0) == 12  # exactly 16 per entry at 2^12
    assert cap.table_log2(65_537, 16.0) == 13
    assert cap.table_log2(0.0, 8.0) == cap.MIN_LOG2_TABLE
    assert cap.table_log2(1e12, 1.0) == cap.MAX_LOG2_TABLE


def test_level_count_by_hand():
    assert cap.level_count(16, 256, 1.5) == 8  # 1 + ceil(6.84): today's default
    assert cap.level_count(16, 36, 1.5) == 3  # ln 2.25 / ln 1.5 = 2 exactly: no extra level
    assert cap.level_count(16, 24, 1.5) == 2
    assert cap.level_count(16, 16, 1.5) == 1
    assert cap.level_count(16, 256, 2.0) == 5


# --- the rule on renders ---


def _sphere(overrides):
    return synthetic.render(
        synthetic.load_scene("sphere", {**SMALL, **overrides}), ground_truth=False
    )


def test_a_scene_twice_as_far_away_gets_a_coarser_finest_level():
    cfg = make_config({"model.size": "auto"})
    wide = {"image.width": 64, "image.height": 64}  # fine enough that neither hits the base
    near = cap.choose(cfg, _sphere({"cameras.radius": 3.0, **wide}))
    far = cap.choose(cfg, _sphere({"cameras.radius": 6.0, **wide}))
    n, f = near.chosen["encoding.finest_resolution"], far.chosen["encoding.finest_resolution"]
    # the nearest surface is 3 - 0.8 = 2.2 and 6 - 0.8 = 5.2 away: footprints about 2.4x apart
    assert f > make_config({}).encoding.base_resolution
    assert f < n and 1.8 < n / f < 2.8
    assert far.inputs["footprint"] > 1.8 * near.inputs["footprint"]
    assert far.chosen["encoding.levels"] <= near.chosen["encoding.levels"]


def _scene_file(tmp_path, name, obj):
    data = yaml.safe_load(scene_path("sphere").read_text())
    data |= {"name": name, "objects": [obj | {"material": "paint"}]}
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(data))
    return synthetic.render(synthetic.load_scene(path, SMALL), ground_truth=False)


def test_a_flat_plane_needs_fewer_occupied_cells_than_a_sphere_of_the_same_extent(tmp_path):
    cfg = make_config({"model.size": "auto"})
    plate = _scene_file(tmp_path, "plate", {"type": "box", "half_size": [0.8, 0.8, 0.02]})
    ball = _scene_file(tmp_path, "ball", {"type": "sphere", "radius": 0.8})
    p, b = cap.choose(cfg, plate), cap.choose(cfg, ball)
    # exact ∫ |n|_1 dA: plate 2 · 1.6² = 5.1 (+ thin sides), sphere 1.5 · 4π 0.8² = 12.1
    assert p.inputs["l1_area"] < 0.7 * b.inputs["l1_area"]
    per_area = [a.inputs["occupied_cells"] * (a.inputs["cube_side"] / a.chosen[
        "encoding.finest_resolution"]) ** 2 for a in (p, b)]  # fmt: skip
    assert per_area[0] < 0.7 * per_area[1]  # the same at a common cell size
    assert p.chosen["encoding.log2_table_size"] <= b.chosen["encoding.log2_table_size"]
    # the hull is a fat estimate of the sphere: within 1.6x of its exact ∫ |n|_1 dA here
    assert 12.06 <= b.inputs["l1_area"] < 1.6 * 12.06


def _city(name, views):
    over = {"image.width": 40, "image.height": 30, "cameras.views": views, "cameras.test_views": 1}
    return synthetic.render(synthetic.load_scene(name, over), ground_truth=False)


def test_city_block_twice_as_wide_doubles_the_surface_not_the_volume():
    cfg = make_config({"model.size": "auto"})
    one, two = (
        cap.choose(cfg, _city("city-block", 20)),
        cap.choose(cfg, _city("city-block-wide", 40)),
    )
    assert two.inputs["cube_side"] == pytest.approx(2 * one.inputs["cube_side"])  # 8x the volume
    r1, r2 = one.chosen["encoding.finest_resolution"], two.chosen["encoding.finest_resolution"]
    assert abs(r2 - 2 * r1) <= 2  # the same footprint over twice the edge
    ratio = two.inputs["occupied_cells"] / one.inputs["occupied_cells"]
    assert 1.6 < ratio < 2.5  # the surface's cells, not the cube's (which grow 8x)
    assert two.chosen["encoding.log2_table_size"] - one.chosen["encoding.log2_table_size"] <= 1


# --- config, resolution, record, identity ---


def test_auto_conflicts_with_a_size_it_picks_and_manual_with_rule_settings():
    with pytest.raises(ConfigError, match="encoding.finest_resolution=128 conflicts"):
        make_config({"model.size": "auto", "encoding.finest_resolution": 128})
    with pytest.raises(ConfigError, match="color.grid_log2_table_size=12 conflicts"):
        make_config({"model.size": "auto", "color.grid_log2_table_size": 12})
    with pytest.raises(ConfigError, match="model.table_load=4.0 has no effect"):
        make_config({"model.table_load": 4.0})
    # what auto does not pick stays the user's: the MLPs, the base, no appearance grid
    make_config({"model.size": "auto", "sdf.hidden": 32, "encoding.base_resolution": 8})
    make_config({"model.size": "auto", "color.grid_levels": 0, "model.table_load": 4.0})


def test_resolve_sets_the_chosen_sizes_and_returns_to_manual(tiny_sphere):
    manual = make_config({})
    assert cap.resolve(manual, tiny_sphere) == (manual, None)
    cfg = make_config({"model.size": "auto", "sdf.hidden": 32})
    resolved, auto = cap.resolve(cfg, tiny_sphere)
    assert resolved.model == make_config({}).model and resolved.sdf.hidden == 32
    for key, value in auto.chosen.items():
        section, name = key.split(".")
        assert getattr(getattr(resolved, section), name) == value
    assert auto.chosen["color.grid_levels"] == auto.chosen["encoding.levels"]
    no_grid = cap.choose(make_config({"model.size": "auto", "color.grid_levels": 0}), tiny_sphere)
    assert not any(k.startswith("color.") for k in no_grid.chosen)


# The rule's output on the test sphere under CAPACITY_RULE_VERSION. When a change to
# recon/capacity.py moves it, bump CAPACITY_RULE_VERSION (it keys the run ids of auto runs)
# and update both numbers here.
PINNED_RULE = (
    1,
    {"encoding.levels": 3, "encoding.finest_resolution": 26, "encoding.log2_table_size": 10},
)


def test_the_rule_is_pinned_to_its_version(tiny_sphere):
    auto = cap.choose(make_config({"model.size": "auto"}), tiny_sphere)
    version, pinned = PINNED_RULE
    assert cap.CAPACITY_RULE_VERSION == version
    assert {k: v for k, v in auto.chosen.items() if k.startswith("encoding.")} == pinned


# tests/test_recon_train.py's tiny run, without the sizes auto picks
TINY_RUN = {
    "device": "cpu", "schedule.start_levels": 2, "schedule.level_every": 2,
    "schedule.curvature_warmup": 4, "schedule.lr_warmup": 2, "sdf.init_radius": 0.7,
    "sampling.grid_resolution": 16, "sampling.grid_every": 2, "sampling.uniform_samples": 4,
    "sampling.importance_samples": 8, "sampling.march_steps": 32, "loss.box_points": 32,
    "train.steps": 4, "train.rays_per_batch": 64, "train.log_every": 2,
    "train.checkpoint_every": 3, "train.surface_check_every": 2, "extract.resolution": 32,
    "eval.geometry_points": 2000, "eval.parts_points": 2000, "eval.chunk_rays": 256,
    "curve.enabled": False,
}  # fmt: skip


def test_an_auto_run_records_its_choice(tiny_sphere, tmp_path):
    from recon.train import train

    over = TINY_RUN
    res = train(make_config({**over, "model.size": "auto"}), tiny_sphere, tmp_path, False)
    assert res.status == "ok"
    m = json.loads((tmp_path / "metrics.json").read_text())
    auto = m["model"]["auto"]
    assert auto["rule_version"] == cap.CAPACITY_RULE_VERSION and auto["seconds"] > 0
    assert auto["inputs"]["surface_source"] == "visual hull of the training masks"
    assert m["cost"]["capacity_s"] == auto["seconds"]
    written = yaml.safe_load((tmp_path / "config.yaml").read_text())
    assert written["model"]["size"] == "manual"  # the sizes are now the config's
    chosen = {k: written[k.split(".")[0]][k.split(".")[1]] for k in auto["chosen"]}
    assert chosen == auto["chosen"]
    resolved, _ = cap.resolve(make_config({**over, "model.size": "auto"}), tiny_sphere)
    assert m["cost"]["params"] == count_params(SurfaceModel.from_config(resolved))


def test_auto_runs_carry_the_rule_version_in_their_run_context():
    from ablations.run.recon_trainer import ReconTrainer
    from recon.train import kernel_context

    t = ReconTrainer()
    assert t.context(t.resolve({"model.size": "auto"})) == {
        "capacity_rule": cap.CAPACITY_RULE_VERSION,
        **kernel_context(),
    }
    assert t.context(t.resolve({})) == kernel_context()
    # model.size=manual at its defaults leaves the identity (and the run ids) as they were
    assert "model" not in t.identity(t.resolve({}))
    assert "model" in t.identity(t.resolve({"model.size": "auto"}))


def test_cli_prints_the_choice_and_rejects_bad_input(capsys):
    args = ["--scene", "sphere", *sum((["--scene-set", f"{k}={v}"] for k, v in SMALL.items()), [])]
    assert cap.main(args) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["rule_version"] == cap.CAPACITY_RULE_VERSION and out["params"] > 0
    assert cap.main(["--scene", "sphere", "--set", "encoding.finest_resolution=64"]) == 2
    assert "conflicts with model.size=auto" in capsys.readouterr().err
    assert cap.main(["--scene", "shpere"]) == 2


def test_cost_params_count_what_the_default_allocates():
    # SDF grid, 16 -> 256 in 8 levels (16, 23, 35, 52, 78, 115, 172, 256): 16 and 23 are dense
    # ((res + 1)^3 rows), the rest hashed (2^15 rows each), 2 features per row; the appearance
    # grid the same; MLPs: SDF 19·64 + 64 + 64·16 + 16 = 2,320, colour 40·64 + 64 + 64·64 + 64
    # + 64·3 + 3 = 6,979, sky 3·32 + 32 + 32·3 + 3 = 227, and log s
    grid = (17**3 + 24**3 + 6 * 2**15) * 2
    model = SurfaceModel.from_config(make_config({}))
    assert model.sdf_net.encoding.resolutions == [16, 23, 35, 52, 78, 115, 172, 256]
    assert count_params(model) == 2 * grid + 2_320 + 6_979 + 227 + 1 == 870_907
