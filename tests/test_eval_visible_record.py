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
