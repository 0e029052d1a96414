"""Camera rigs: OpenCV look-at, intrinsics, Fibonacci spread, distinct held-out poses, airborne."""

from __future__ import annotations

import math

import pytest
import torch

from data.dataset import pixel_rays
from synthetic.cameras import (
    AirborneRig,
    HemisphereRig,
    RingsRig,
    SphereRig,
    fibonacci_sphere,
    held_out_indices,
    intrinsics,
    look_at,
)


def test_look_at_gives_a_right_handed_opencv_frame():
    eye = torch.tensor([[3.0, 0.0, 0.0], [0.0, 0.0, 5.0]], dtype=torch.float64)  # 2nd: nadir
    c2w = look_at(eye, torch.zeros(2, 3, dtype=torch.float64))
    r = c2w[:, :3, :3]
    assert torch.allclose(r.transpose(1, 2) @ r, torch.eye(3, dtype=torch.float64).expand(2, 3, 3))
    assert torch.allclose(torch.linalg.det(r), torch.ones(2, dtype=torch.float64))
    assert torch.allclose(r[0, :, 2], torch.tensor([-1.0, 0, 0], dtype=torch.float64))  # forward
    assert torch.allclose(r[0, :, 1], torch.tensor([0, 0, -1.0], dtype=torch.float64))  # y down
    assert torch.allclose(r[1, :, 2], torch.tensor([0, 0, -1.0], dtype=torch.float64))


def test_intrinsics_from_the_field_of_view():
    k = intrinsics(64, 48, 90.0)
    assert torch.allclose(k, torch.tensor([[32.0, 0, 32], [0, 32, 24], [0, 0, 1]], dtype=k.dtype))
    with pytest.raises(ValueError):
        from synthetic.schema import build

        build(SphereRig, {"fov_deg": 0.0}, "cameras", "f.yaml")


def test_the_centre_pixel_ray_points_at_the_target():
    c2w = SphereRig(views=3, test_views=0).poses()[0]
    k = intrinsics(2, 2, 45.0)  # a 2x2 image: the principal point is the shared pixel corner
    for cam in c2w:
        _, d = pixel_rays(k, cam, 2, 2)
        centre = d.mean(dim=0)
        assert torch.allclose(centre / centre.norm(), -cam[:3, 3] / cam[:3, 3].norm(), atol=1e-9)


def test_fibonacci_points_are_unit_distinct_and_spread():
    p = fibonacci_sphere(50)
    assert torch.allclose(p.norm(dim=-1), torch.ones(50, dtype=p.dtype))
    dist = torch.cdist(p, p) + 10 * torch.eye(50, dtype=p.dtype)
    nearest = dist.min(dim=1).values
    # Even spread: on a sphere of 50 points the nearest neighbour is ~sqrt(4π/50) away.
    assert nearest.min() > 0.5 * math.sqrt(4 * math.pi / 50)
    cap = fibonacci_sphere(20, z_min=0.0)
    assert (cap[:, 2] >= 0).all() and abs(cap[:, 2].mean().item() - 0.5) < 0.05


def test_held_out_indices_are_evenly_spread():
    assert held_out_indices(56, 8) == [3, 10, 17, 24, 31, 38, 45, 52]
    assert held_out_indices(5, 0) == [] and held_out_indices(1, 1) == [0]


@pytest.mark.parametrize(
    "rig",
    [
        SphereRig(views=12, test_views=4),
        HemisphereRig(views=12, test_views=3, min_elevation_deg=10.0),
        RingsRig(views=12, test_views=4, elevations_deg=(10.0, 40.0)),
        AirborneRig(views=18, test_views=2),
    ],
)
def test_test_views_are_distinct_poses(rig):
    train, test = rig.poses()
    assert train.shape == (rig.views, 4, 4) and test.shape == (rig.test_views, 4, 4)
    eyes_t, eyes_v = train[:, :3, 3], test[:, :3, 3]
    same_place = torch.cdist(eyes_v, eyes_t) < 1e-6
    same_view = (test[:, None, :3, 2] * train[None, :, :3, 2]).sum(-1) > 1 - 1e-9
    assert not (same_place & same_view).any()


def test_hemisphere_and_rings_elevations():
    train, _ = HemisphereRig(views=30, test_views=0, min_elevation_deg=20.0).poses()
    elev = torch.asin(train[:, 2, 3] / 3.0) * 180 / math.pi
    assert elev.min() >= 20.0 - 1e-9
    train, _ = RingsRig(views=6, test_views=0, elevations_deg=(30.0,), radius=2.0).poses()
    assert torch.allclose(train[:, 2, 3], torch.full((6,), 1.0, dtype=train.dtype))
    with pytest.raises(ValueError, match="elevations_deg"):
        RingsRig(elevations_deg=())


def test_airborne_grid_has_nadir_and_oblique_views_at_the_flight_height():
    rig = AirborneRig(views=20, test_views=0, height=10.0, oblique_deg=30.0, area=(4.0, 4.0))
    c2w, _ = rig.poses()
    assert torch.allclose(c2w[:, 2, 3], torch.full((20,), 10.0, dtype=c2w.dtype))
    tilt = torch.rad2deg(torch.acos(-c2w[:, 2, 2]))  # angle of the forward axis from straight down
    assert torch.isclose(tilt, torch.zeros_like(tilt), atol=1e-6).sum() == 4  # one nadir per stop
    assert torch.isclose(tilt, torch.full_like(tilt, 30.0), atol=1e-6).sum() == 16
    assert c2w[:, :2, 3].abs().max() <= 4.0 + 1e-9
