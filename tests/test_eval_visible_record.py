"""metrics.json's `visible` record and the per-part visible fraction (eval.run_figures over
eval.geometry and synthetic.visibility) on the bundled sanity sphere."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from eval.metadata import GEOMETRY_KEYS, metric_value
from eval.run_figures import empty_metrics, geometry_figures, part_figures


@pytest.fixture(autouse=True, scope="module")
def own_cache(tmp_path_factory):
    # one cache for the module: the three tests share the GT points, so the camera counts are
    # built once
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("SURFBENCH_CACHE", str(tmp_path_factory.mktemp("cache")))
        yield


def test_geometry_figures_add_the_masked_record_under_visible(tiny_sphere):
    mesh = tiny_sphere.gt_mesh
    out = geometry_figures(mesh, tiny_sphere, n_points=5000)
    vis = out["visible"]
    assert set(vis) == {*GEOMETRY_KEYS, "gt_fraction", "protocol", "status", "reason"}
    assert vis["protocol"] == "synthetic-obs" and vis["status"] == "ok"
    # a sphere under cameras all around it: every GT point is seen by at least two of the 12
    assert vis["gt_fraction"] == 1.0
    assert vis["chamfer"] == pytest.approx(out["chamfer"], rel=1e-12)
    assert metric_value(out, "visible.chamfer") == vis["chamfer"]
    # the unmasked record is evaluate_mesh's own, though the GT was sampled once outside it
    from eval.geometry import evaluate_mesh

    assert {k: v for k, v in out.items() if k != "visible"} == evaluate_mesh(
        mesh, tiny_sphere.gt_mesh, n_points=5000
    )
    assert set(empty_metrics()) >= {*GEOMETRY_KEYS, "visible"}


def test_the_masked_record_drops_what_the_cameras_cannot_see(tiny_sphere):
    # a floater inside the sphere: no camera sees into the sphere, so it is out of the observed
    # volume and out of the masked accuracy, while the unmasked record counts it
    inner = trimesh.creation.icosphere(subdivisions=2, radius=0.1)
    mesh = trimesh.util.concatenate([tiny_sphere.gt_mesh, inner])
    out = geometry_figures(mesh, tiny_sphere, n_points=5000)
    assert out["acc"] > 1.5 * out["visible"]["acc"]
    assert out["visible"]["comp"] == pytest.approx(out["comp"], rel=1e-12)


def test_part_figures_carry_the_visible_fraction(tiny_sphere):
    parts = part_figures(tiny_sphere.gt_mesh, tiny_sphere, 5000)
    assert parts["objects[0]:sphere"]["visible_fraction"] == 1.0
    assert np.isfinite(parts["objects[0]:sphere"]["comp"])


def test_one_set_of_distances_gives_both_records_exactly(tiny_sphere):
    # evaluate_mesh_and_visible shares the unmasked queries with the masked record: both must
    # equal two separate evaluations, a floater inside the sphere making the masks matter
    from eval.filters import SceneObs
    from eval.geometry import evaluate_mesh, evaluate_mesh_and_visible
    from eval.meshio import as_gt
    from eval.protocols import PROTOCOLS, resolve, sample
    from synthetic.visibility import scene_obs

    inner = trimesh.creation.icosphere(subdivisions=2, radius=0.1)
    mesh = trimesh.util.concatenate([tiny_sphere.gt_mesh, inner])
    gt_set = sample(as_gt(tiny_sphere.gt_mesh), resolve("synthetic", n_points=5000), "gt")
    knobs = PROTOCOLS["synthetic-obs"].knobs
    obs = SceneObs(*scene_obs(tiny_sphere.scene, gt_set.points, knobs["voxel"], knobs["margin"]))
    rec, masked = evaluate_mesh_and_visible(mesh, gt_set, obs, n_points=5000)
    assert rec == evaluate_mesh(mesh, gt_set, n_points=5000)
    assert masked == evaluate_mesh(mesh, gt_set, "synthetic-obs", n_points=5000, obs=obs)
    assert masked["acc"] < rec["acc"]


def test_a_scene_tau_sets_the_f_scores_thresholds(tiny_sphere):
    # the sanity sphere with gt.tau = 0.1: F1 at 0.1 (primary), 0.05 and 0.2 in both records and
    # the parts, against the protocol's 0.01 when unset; the distances are the same
    import dataclasses

    from eval.geometry import evaluate_mesh

    taus = (0.1, 0.05, 0.2)
    shifted = tiny_sphere.gt_mesh.copy()
    # radius 0.8 -> 0.86: every point-to-point distance is 0.06 plus at most the 5000-point
    # sampling's spacing (about 0.04), so all of them lie in (0.05, 0.1)
    shifted.vertices *= 0.86 / 0.8
    scaled = dataclasses.replace(tiny_sphere, gt_params={"taus": taus})
    out = geometry_figures(shifted, scaled, n_points=5000)
    plain = geometry_figures(shifted, tiny_sphere, n_points=5000)
    assert out["tau"] == 0.1 and set(out["f1_at"]) == {"0.1", "0.05", "0.2"}
    assert out["f1"] == 1.0 and out["f1_at"]["0.05"] == 0.0
    assert plain["tau"] == 0.01 and plain["f1"] == 0.0
    assert out["chamfer"] == plain["chamfer"]
    assert out["visible"]["f1"] == 1.0
    ref = evaluate_mesh(shifted, tiny_sphere.gt_mesh, n_points=5000, taus=taus)
    assert {k: v for k, v in out.items() if k != "visible"} == ref
    parts = part_figures(shifted, scaled, 5000)
    assert parts["objects[0]:sphere"]["f1"] == 1.0


def test_the_scene_file_carries_tau_into_the_rendered_dataset():
    import synthetic

    scene = synthetic.load_scene("sphere", {"gt.tau": 0.1})
    assert scene.gt.taus() == (0.1, 0.05, 0.2)
    assert synthetic.load_scene("sphere").gt.taus() is None
    assert scene.geometry_key() == synthetic.load_scene("sphere").geometry_key()  # GT shared
    tiny = {"image.width": 8, "image.height": 8, "cameras.views": 2, "cameras.test_views": 1}
    ds = synthetic.render(synthetic.load_scene("sphere", {**tiny, "gt.tau": 0.1}),
                          ground_truth=False)  # fmt: skip
    assert ds.gt_params == {"taus": (0.1, 0.05, 0.2)}
    with pytest.raises(synthetic.SceneError, match="gt.tau"):
        synthetic.load_scene("sphere", {"gt.tau": -1})
