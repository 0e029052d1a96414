"""Reading real captures (data/): downscaling with the pixel-centre convention, 8-bit images,
the NeuS layout with images/, what layout detection says, round-off skew, fingerprints."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from test_data_formats import make_dataset, strip_sidecar

from data import fingerprint, load_dataset, save_dataset
from data.cameras import SKEW_TOLERANCE_PX, pinhole_params, skew_shift_px
from data.dataset import Dataset
from data.downscale import downscale_dataset, resize_image, resize_mask, scaled_size
from data.errors import FormatError
from data.formats import detect_format
from data.formats.idr import load_K_Rt_from_P, projection_matrix

H, W = 16, 24


def one_view(image: np.ndarray, K: np.ndarray, masks: np.ndarray | None = None) -> Dataset:
    return Dataset(
        name="one", images=image[None], K=K[None], c2w=np.eye(4)[None], train_ids=[0],
        test_ids=[0], bbox=np.array([[-1.0, -1.0, 1.0], [1.0, 1.0, 3.0]]), masks=masks,
    )  # fmt: skip


def project(K: np.ndarray, X: np.ndarray) -> np.ndarray:
    x = K @ X
    return x[:2] / x[2]


# --- downscaling --------------------------------------------------------------------------------


def test_downscaled_intrinsics_put_a_projected_point_on_its_pixel():
    """A bright 4x4 block whose centre (18, 6) is where X projects. Downscaled by 4 the block is
    the one pixel (4, 1), centred at (4.5, 1.5), and the new K must project X there: with
    centres at u + 0.5, K' = diag(1/4, 1/4, 1) K. (Centres at integers would give
    (18 + 0.5) / 4 - 0.5 = 4.125.)"""
    K = np.array([[20.0, 0.0, 11.0], [0.0, 18.0, 7.0], [0.0, 0.0, 1.0]])
    X = np.array([0.7, -0.1, 2.0])  # 20 * 0.35 + 11 = 18, 18 * -0.05 + 7 = 6.1
    X[1] = (6.0 - 7.0) / 18.0 * X[2]
    assert np.allclose(project(K, X), [18.0, 6.0])
    image = np.zeros((H, W, 3), np.uint8)
    image[4:8, 16:20] = 200
    small = downscale_dataset(one_view(image, K), downscale=4)
    assert small.hw == (4, 6)
    lit = np.argwhere(small.images[0, ..., 0] > 0)
    assert lit.tolist() == [[1, 4]] and small.images[0, 1, 4, 0] == 200
    assert np.allclose(project(small.K[0], X), [4.5, 1.5], atol=1e-12)


def test_area_filter_on_images_and_half_cut_on_masks():
    # one 2x2 block of values 0, 1, 1, 1 has mean 0.75 (uint8: 191.25 rounds to 191)
    assert (
        resize_image(np.array([[0, 255], [255, 255]], np.uint8)[..., None].repeat(3, -1), (1, 1))[
            0, 0
        ].tolist()
        == [191] * 3
    )
    f = np.array([[0.0, 1.0], [1.0, 1.0]], np.float32)[..., None].repeat(3, -1)
    assert np.allclose(resize_image(f, (1, 1)), 0.75)
    # masks: the pixel is on the object when more than half its area is (2 of 4 is not)
    m = np.zeros((2, 6), bool)
    m[:, 0:2] = True  # 4 of 4
    m[0:2, 2], m[0, 3] = True, True  # 3 of 4
    m[0, 4], m[1, 4] = True, True  # 2 of 4
    assert resize_mask(m, (1, 3)).tolist() == [[True, True, False]]
    assert resize_mask(m[:, 4:], (1, 1)).tolist() == [[False]]


def test_scaled_size_and_max_side():
    assert scaled_size((1200, 1600), 4) == (300, 400)
    assert scaled_size((1200, 1600), 1, max_side=500) == (375, 500)
    assert scaled_size((1200, 1600), 4, max_side=1000) == (300, 400)  # the smaller wins
    assert scaled_size((10, 10), 3) == (3, 3)
    with pytest.raises(FormatError, match="downscale must be a number >= 1"):
        scaled_size((10, 10), 0.5)
    with pytest.raises(FormatError, match="max_side"):
        scaled_size((10, 10), 1, max_side=0)


def test_max_side_scales_each_axis_by_its_own_ratio():
    K = np.array([[20.0, 0.5, 11.0], [0.0, 18.0, 7.0], [0.0, 0.0, 1.0]])
    small = downscale_dataset(one_view(np.zeros((H, W, 3), np.float32), K), max_side=9)
    assert small.hw == (6, 9)  # 16 * 9/24 = 6
    sx, sy = 9 / 24, 6 / 16
    expect = np.array([[20 * sx, 0.5 * sx, 11 * sx], [0.0, 18 * sy, 7 * sy], [0, 0, 1]])
    assert np.allclose(small.K[0], expect, atol=1e-12)
    assert small.images.dtype == np.float32


def test_load_dataset_downscales_every_reader(tmp_path):
    ds = make_dataset()  # 10 x 12 views with masks, depth and normals
    for fmt in ("idr", "nerf", "colmap"):
        out = save_dataset(ds, tmp_path / fmt, fmt)
        back = load_dataset(out, downscale=2)
        assert back.hw == (5, 6) and back.images.dtype == np.uint8
        assert np.allclose(back.K[:, :2], ds.K[:, :2] / 2, atol=1e-9)
        assert back.masks.shape == (5, 5, 6)
        assert back.depth is None and back.normals is None  # no exact area average of depth
        assert back.gt_points is not None  # what is not per pixel stays
        assert back.source["downscale"] == 2 and back.source["read_hw"] == [10, 12]
        assert back.source["format"] == fmt


# --- the NeuS layout and layout detection -------------------------------------------------------


@pytest.fixture(scope="module")
def idr_export(tmp_path_factory) -> Path:
    return save_dataset(make_dataset(), tmp_path_factory.mktemp("idr") / "toy", "idr")


def test_neus_folder_with_images_instead_of_image(idr_export, tmp_path):
    foreign = strip_sidecar(idr_export, tmp_path)
    (foreign / "image").rename(foreign / "images")
    assert detect_format(foreign) == "idr"
    back = load_dataset(foreign)
    assert back.num_views == 5 and back.masks is not None


def test_neus_folder_that_also_holds_a_colmap_model_says_both(idr_export, tmp_path):
    foreign = strip_sidecar(idr_export, tmp_path)
    (foreign / "image").rename(foreign / "images")
    (foreign / "sparse" / "0").mkdir(parents=True)
    (foreign / "sparse" / "0" / "cameras.bin").write_bytes(b"")
    with pytest.raises(FormatError, match=r"several dataset layouts match: IDR/NeuS.*COLMAP"):
        detect_format(foreign)
    assert load_dataset(foreign, fmt="idr").num_views == 5  # the format named


def test_unknown_layout_says_what_was_found(tmp_path):
    (tmp_path / "cameras_sphere.npz").write_bytes(b"")
    (tmp_path / "pictures").mkdir()
    with pytest.raises(FormatError, match=r"found cameras_sphere\.npz, pictures/; expected"):
        detect_format(tmp_path)


def test_both_image_folders_is_an_error(idr_export, tmp_path):
    foreign = strip_sidecar(idr_export, tmp_path)
    shutil.copytree(foreign / "image", foreign / "images")
    with pytest.raises(FormatError, match="both image/ and images/"):
        load_dataset(foreign, fmt="idr")


def test_a_foreign_idr_folder_has_the_sphere_of_its_scale_mat(idr_export, tmp_path):
    back = load_dataset(strip_sidecar(idr_export, tmp_path))
    S = np.asarray(back.meta["idr_scale_mat"])
    assert np.allclose(back.sphere, [*S[:3, 3], S[0, 0]])
    assert np.allclose(back.bbox, [S[:3, 3] - S[0, 0], S[:3, 3] + S[0, 0]])
    assert load_dataset(idr_export).sphere is None  # surfbench.json's bbox is the region


# --- skew ---------------------------------------------------------------------------------------


def test_decomposed_projection_leaves_round_off_skew():
    """Why the tolerance exists: P -> K, R by RQ leaves |K[0, 1]| ~ 1e-14 on a plain K."""
    ds = make_dataset(8)
    skews = [load_K_Rt_from_P(projection_matrix(ds.K[i], ds.c2w[i]))[0][0, 1] for i in range(8)]
    assert max(abs(s) for s in skews) < 1e-9
    assert all(
        skew_shift_px(np.array([[10, s, 6], [0, 10, 5], [0, 0, 1]]), 10) < 1e-9 for s in skews
    )


def test_skew_tolerance_in_pixels():
    K = np.array([[2892.0, 6e-4, 800.0], [0.0, 2883.0, 600.0], [0.0, 0.0, 1.0]])  # DTU-like
    assert skew_shift_px(K, 1200) == pytest.approx(6e-4 * 600 / 2883)
    assert pinhole_params(K, 1200, 3, "X") == [2892.0, 2883.0, 800.0, 600.0]
    K[0, 1] = 2 * SKEW_TOLERANCE_PX * 2883 / 600
    with pytest.raises(FormatError, match=r"view 3: K has a skew K\[0, 1\] = 0\.0961"):
        pinhole_params(K, 1200, 3, "NeRF's transforms.json")


def test_idr_import_exports_to_nerf_and_colmap_despite_round_off_skew(tmp_path):
    ds = make_dataset(6)
    ds.K[:, 0, 1] = 1e-7  # a skew far below SKEW_TOLERANCE_PX, as a float32 P leaves
    back = load_dataset(save_dataset(ds, tmp_path / "idr", "idr"))
    assert np.abs(back.K[:, 0, 1]).max() > 0  # the round-off is still there
    for fmt in ("nerf", "colmap"):
        again = load_dataset(save_dataset(back, tmp_path / fmt, fmt))
        assert np.all(again.K[:, 0, 1] == 0.0)
        assert np.allclose(again.K, back.K, atol=1e-6)
        assert np.array_equal(again.images, back.images)  # 8-bit images written as they are


# --- fingerprints -------------------------------------------------------------------------------


def test_fingerprint_follows_cameras_and_sizes_not_times(idr_export, tmp_path):
    a = tmp_path / "a"
    shutil.copytree(idr_export, a)
    first = fingerprint(a)
    assert fingerprint(idr_export) == first  # a copy (other mtimes) keeps it
    os.utime(a / "image" / "000001.png", (1, 1))
    assert fingerprint(a) == first
    npz = dict(np.load(a / "cameras_sphere.npz"))
    npz["world_mat_0"][0, 3] += 1e-9  # a new calibration
    np.savez(a / "cameras_sphere.npz", **npz)
    second = fingerprint(a)
    assert second != first
    Image.fromarray(np.zeros((3, 3, 3), np.uint8)).save(a / "image" / "000001.png")
    assert fingerprint(a) not in (first, second)
    with pytest.raises(FormatError, match="not found"):
        fingerprint(tmp_path / "nothing")
