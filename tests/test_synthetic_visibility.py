"""What the training cameras saw (synthetic.visibility) and the protocol synthetic-obs that culls
with it, on hand-made scenes whose counts are worked out by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from eval.filters import SceneObs
from eval.geometry import evaluate_points
from synthetic.scene import parse_scene
from synthetic.visibility import (
    point_camera_counts,
    scene_obs,
    train_cameras,
    volume_counts,
    volume_grid,
)

MATERIALS = {"m": {"type": "constant", "color": [0.5, 0.5, 0.5]}}
# a slab: top face at z = 0.1, underside at z = −0.1
SLAB = {"type": "box", "half_size": [0.6, 0.6, 0.1], "material": "m"}


def scene(objects: list[dict], views: int, elevation: float, size: int = 32, **extra):
    """A scene whose training cameras are one ring: `views` cameras at `elevation` degrees,
    azimuths 360°·j / views, 3 units from the origin, looking at it."""
    data = {
        "name": "vis",
        "description": "hand-made visibility scene",
        "image": {"width": size, "height": size},
        "cameras": {"rig": "rings", "views": views, "test_views": 0, "radius": 3.0,
                    "elevations_deg": [elevation]},
        "materials": MATERIALS,
        "objects": objects,
        **extra,
    }  # fmt: skip
    return parse_scene(data, "test scene")


def blocker(azimuth_deg: float) -> dict:
    """A block on the slab 0.4 from the origin towards `azimuth_deg`, up to z = 0.6: it cuts the
    ray from the origin's top point (0, 0, 0.1) to a camera at that azimuth and 30° elevation
    (which passes 0.4 out at height 0.1 + 0.4·tan 30° ≈ 0.33)."""
    a = math.radians(azimuth_deg)
    return {"type": "box", "half_size": [0.08, 0.08, 0.25], "material": "m",
            "translate": [0.4 * math.cos(a), 0.4 * math.sin(a), 0.35]}  # fmt: skip


@pytest.fixture(scope="module")
def occluded():
    return scene([SLAB, blocker(120.0), blocker(240.0)], views=3, elevation=30.0)


def test_ring_cameras_are_where_the_hand_cases_assume(occluded):
    _, c2w = train_cameras(occluded)
    eyes = c2w[:, :3, 3]
    expect = [[3 * math.cos(math.radians(30)) * math.cos(math.radians(a)),
               3 * math.cos(math.radians(30)) * math.sin(math.radians(a)), 1.5]
              for a in (0.0, 120.0, 240.0)]  # fmt: skip
    assert np.allclose(eyes, expect)


def test_a_point_behind_occluders_is_seen_by_one_camera_and_a_clear_one_by_three(occluded):
    points = np.array([
        [0.0, 0.0, 0.1],   # blocked towards 120° and 240°: only the camera at 0° sees it
        [-0.5, 0.0, 0.1],  # every ray passes beside the blocks: all three cameras
        [0.0, 0.0, -0.1],  # the underside: the rays go into the slab, no camera
    ])  # fmt: skip
    counts = point_camera_counts(occluded, points)
    assert counts.tolist() == [1, 3, 0]
    obs = SceneObs(*scene_obs(occluded, points, use_cache=False))
    assert obs.gt_counts.tolist() == [1, 3, 0]


def test_box_underside_with_cameras_only_above_is_out():
    above = scene([SLAB], views=4, elevation=45.0)
    top = np.array([[0.0, 0.0, 0.1], [0.3, -0.2, 0.1]])
    bottom = np.array([[0.0, 0.0, -0.1], [0.3, -0.2, -0.1]])
    assert point_camera_counts(above, top).tolist() == [4, 4]
    assert point_camera_counts(above, bottom).tolist() == [0, 0]


def test_points_outside_every_image_are_not_seen():
    narrow = scene([SLAB], views=4, elevation=45.0)
    # 5 units off to the side: behind or beside every camera's 45° field of view
    assert point_camera_counts(narrow, np.array([[5.0, 5.0, 0.1]])).tolist() == [0]


def test_observed_volume_in_front_of_and_just_behind_the_first_surface():
    # 128 px: the depth of the pixel a voxel centre falls in is within ~0.01 of the depth along
    # the exact ray through it (half a pixel is 0.01 wide 3 units away)
    above = scene([SLAB], views=4, elevation=45.0, size=128)
    counts, bb = volume_counts(above, voxel=0.025, margin=0.05)
    shape, bb2 = volume_grid(above, 0.025, 0.05)
    assert counts.shape == tuple(shape) and np.array_equal(bb, bb2)

    def at(p):  # the count of the voxel whose centre is p (DTU's index rule)
        i = np.around((np.asarray(p) - bb[0]) / 0.025).astype(int)
        return int(counts[tuple(i)])

    assert at([0.0, 0.0, 0.3]) == 4  # above the slab, in every image
    assert at([0.0, 0.0, 0.1]) == 4  # on the top face
    # behind the top face along a 45° ray: 0.025 / sin 45° ≈ 0.035 ≤ margin, 0.05 / sin 45° ≈
    # 0.071 > margin
    assert at([0.0, 0.0, 0.075]) == 4
    assert at([0.0, 0.0, 0.05]) == 0
    assert at([0.0, 0.0, -0.05]) == 0
    assert at([0.0, 0.0, -0.3]) == 0  # under the slab: the cameras above see only its top


def test_volume_counts_do_not_depend_on_the_chunk_of_centres():
    # chunked (bounded memory) against every centre at once, the plain form; 997 does not divide
    # the grid's centre count, so the last chunk is a partial one
    above = scene([SLAB], views=3, elevation=45.0)
    whole, bb = volume_counts(above, voxel=0.05, margin=0.05, chunk=1 << 30)
    chunked, bb2 = volume_counts(above, voxel=0.05, margin=0.05, chunk=997)
    assert whole.size % 997 != 0 and whole.max() > 0 and (whole == 0).any()
    assert np.array_equal(whole, chunked) and np.array_equal(bb, bb2)


def test_synthetic_obs_drops_unobserved_predictions_from_accuracy_and_unseen_gt():
    above = scene([SLAB], views=4, elevation=45.0)
    gt = np.array([[0.0, 0.0, 0.1], [0.2, 0.0, 0.1], [0.0, 0.0, -0.1]])  # last: the underside
    obs = SceneObs(*scene_obs(above, gt, use_cache=False))
    assert obs.gt_counts.tolist() == [4, 4, 0]
    pred = np.array([
        [0.0, 0.0, 0.11],   # observed, 0.01 from GT point 0
        [0.2, 0.0, 0.13],   # observed, 0.03 from GT point 1
        [0.0, 0.0, -0.4],   # under the slab: unobserved, dropped from accuracy
    ])  # fmt: skip
    rec = evaluate_points(pred, gt, protocol="synthetic-obs", obs=obs)
    assert rec["status"] == "ok" and rec["protocol"] == "synthetic-obs"
    assert rec["acc"] == pytest.approx((0.01 + 0.03) / 2)
    # completeness over the two seen GT points, against every (box-filtered) prediction
    assert rec["comp"] == pytest.approx((0.01 + 0.03) / 2)
    pts = rec["protocol_params"]["points"]
    assert pts == {"pred": 2, "gt": 2, "gt_total": 3, "gt_fraction": pytest.approx(2 / 3)}
    assert rec["protocol_params"]["k"] == 2 and rec["protocol_params"]["voxel"] == 0.02
    # the unmasked record counts the underside and the point under the slab
    plain = evaluate_points(pred, gt)
    assert plain["acc"] > rec["acc"] and plain["comp"] > rec["comp"]
    # k = 5 > the 4 cameras: nothing counts, a failed record naming the filter
    none = evaluate_points(pred, gt, protocol="synthetic-obs", obs=obs, k=5)
    assert none["status"] == "failed" and "filters" in none["reason"]


def test_synthetic_obs_rejects_missing_or_mismatched_observation_data():
    above = scene([SLAB], views=2, elevation=45.0)
    gt = np.array([[0.0, 0.0, 0.1]])
    obs = SceneObs(*scene_obs(above, gt, use_cache=False))
    with pytest.raises(ValueError, match="needs obs"):
        evaluate_points(gt, gt, protocol="synthetic-obs")
    with pytest.raises(ValueError, match="voxel"):
        evaluate_points(gt, gt, protocol="synthetic-obs", obs=obs, voxel=0.05)
    with pytest.raises(ValueError, match="camera counts for 1 GT"):
        evaluate_points(gt, np.zeros((2, 3)), protocol="synthetic-obs", obs=obs)
    with pytest.raises(ValueError, match="k must be"):
        evaluate_points(gt, gt, protocol="synthetic-obs", obs=obs, k=0)


def test_cache_is_reused_and_a_camera_change_rebuilds(tmp_path, monkeypatch):
    monkeypatch.setenv("SURFBENCH_CACHE", str(tmp_path))
    gt = np.array([[0.0, 0.0, 0.1], [0.0, 0.0, -0.1]])
    first = scene_obs(scene([SLAB], views=2, elevation=45.0), gt)

    def entries() -> list[str]:  # the cache entries, not their lock files (data.cache)
        return sorted(p.name for p in (tmp_path / "gt").glob("*.npz"))

    files = entries()
    assert len(files) == 2 and "-obspts-" in files[0] and "-obsvol-" in files[1]
    again = scene_obs(scene([SLAB], views=2, elevation=45.0), gt)
    assert again.key == first.key and np.array_equal(again.counts, first.counts)
    other = scene_obs(scene([SLAB], views=3, elevation=45.0), gt)  # one more camera
    assert other.key != first.key and len(entries()) == 4
    rule = scene_obs(scene([SLAB], views=2, elevation=45.0), gt, margin=0.1)  # another rule
    assert rule.key not in (first.key, other.key) and len(entries()) == 5
    # other points reuse the volume: one new file, the point counts
    scene_obs(scene([SLAB], views=2, elevation=45.0), gt[:1])
    assert len(entries()) == 6
