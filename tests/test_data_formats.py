"""Dataset export/import (data.formats): round trips, foreign datasets, malformed input."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pycolmap
import pytest
import trimesh
from PIL import Image

from data.dataset import Dataset
from data.formats import (
    FormatError,
    detect_format,
    load_dataset,
    load_K_Rt_from_P,
    read_points3D,
    save_dataset,
)
from data.formats.colmap import write_colmap
from data.formats.common import bbox_from_cameras, bbox_from_points, every_nth_split
from data.formats.idr import projection_matrix, scale_mat_for_bbox

FORMATS = ["idr", "nerf", "colmap"]
H, W, N = 10, 12, 5


def look_at(eye: np.ndarray) -> np.ndarray:
    """OpenCV c2w of a camera at `eye` looking at the origin, world z up (y down in the image)."""
    z = -eye / np.linalg.norm(eye)
    x = np.cross(z, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    c2w = np.eye(4)
    c2w[:3, :3] = np.stack([x, np.cross(z, x), z], axis=1)
    c2w[:3, 3] = eye
    return c2w


def make_dataset(n: int = N, masks: bool = True) -> Dataset:
    rng = np.random.default_rng(0)
    angles = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False) + 0.3
    eyes = np.stack([3 * np.cos(angles), 3 * np.sin(angles), rng.uniform(-1, 1, n)], axis=1)
    K = np.tile(np.eye(3), (n, 1, 1))
    K[:, 0, 0], K[:, 1, 1] = rng.uniform(9, 15, n), rng.uniform(9, 15, n)
    K[:, 0, 2], K[:, 1, 2] = rng.uniform(5, 7, n), rng.uniform(4, 6, n)
    K[n - 1] = K[
        max(n - 2, 0)
    ]  # two views share a camera (COLMAP writes one camera per distinct K)
    mesh = trimesh.creation.icosphere(subdivisions=1, radius=0.7)
    mesh.vertices = mesh.vertices + rng.normal(0, 1e-3, mesh.vertices.shape)  # not float32-exact
    return Dataset(
        name="toy",
        images=rng.random((n, H, W, 3), dtype=np.float32),
        K=K,
        c2w=np.stack([look_at(e) for e in eyes]),
        train_ids=list(range(1, n)),
        test_ids=[0],
        bbox=np.array([[-0.8, -0.7, -0.6], [0.8, 0.9, 0.6]]),
        masks=rng.random((n, H, W)) > 0.5 if masks else None,
        depth=np.where(rng.random((n, H, W)) > 0.3, rng.random((n, H, W)), np.inf).astype(
            np.float32
        ),
        normals=rng.normal(size=(n, H, W, 3)).astype(np.float32),
        gt_mesh=mesh,
        gt_points=rng.normal(size=(50, 3)),
        meta={"scene": "toy", "seed": np.int64(3), "res": (H, W), "fn": print},
    )


def max_abs(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(np.asarray(a) - np.asarray(b))))


@pytest.fixture(scope="module")
def ds() -> Dataset:
    return make_dataset()


@pytest.fixture(scope="module")
def exports(ds, tmp_path_factory) -> dict[str, Path]:
    """One export per format, shared by the module's tests (they only read it or copy it)."""
    outs = {}
    for fmt in FORMATS:
        out = tmp_path_factory.mktemp(fmt) / "toy_export"
        assert save_dataset(ds, out, fmt) == out
        outs[fmt] = out
    return outs


@pytest.fixture(params=FORMATS)
def exported(request, exports) -> tuple[str, Path]:
    return request.param, exports[request.param]


# --- round trips --------------------------------------------------------------------------------


def test_round_trip_cameras_images_split(ds, exported):
    fmt, out = exported
    assert detect_format(out) == fmt
    back = load_dataset(out)
    assert back.num_views == N and back.hw == (H, W)
    assert max_abs(back.K, ds.K) < 1e-6
    assert max_abs(back.c2w, ds.c2w) < 1e-6
    assert back.images.dtype == np.uint8  # read from disk: 8 bit, as the files
    assert max_abs(back.float_images(), ds.images) <= 0.5 / 255 + 1e-6
    assert np.array_equal(back.masks, ds.masks)
    assert (back.train_ids, back.test_ids, back.name) == (ds.train_ids, ds.test_ids, ds.name)
    assert np.array_equal(back.bbox, ds.bbox)
    # JSON-serialisable meta survives (numpy scalar -> int, tuple -> list); the function does not
    assert back.meta == {"scene": "toy", "seed": 3, "res": [H, W]}


def test_round_trip_ground_truth_is_exact(ds, exported):
    _, out = exported
    back = load_dataset(out)
    assert np.array_equal(back.gt_mesh.vertices, ds.gt_mesh.vertices)
    assert np.array_equal(back.gt_mesh.faces, ds.gt_mesh.faces)
    assert np.array_equal(back.gt_points, ds.gt_points)
    assert np.array_equal(back.depth, ds.depth)  # inf on background survives
    assert np.array_equal(back.normals, ds.normals)
    assert back.ray_depth is None and back.gt_sdf is None


@pytest.mark.parametrize("fmt", FORMATS)
def test_round_trip_without_masks_or_gt(fmt, tmp_path):
    ds = make_dataset(masks=False)
    ds.gt_mesh = ds.gt_points = ds.depth = ds.normals = None
    back = load_dataset(save_dataset(ds, tmp_path / "d", fmt))
    assert back.masks is None and back.gt_mesh is None and back.depth is None
    assert not (tmp_path / "d" / "gt").exists()
    assert max_abs(back.c2w, ds.c2w) < 1e-6


def test_single_view_round_trip(tmp_path):
    ds = make_dataset(n=1)
    ds.train_ids, ds.test_ids = [0], []
    back = load_dataset(save_dataset(ds, tmp_path / "one", "colmap"))
    assert back.num_views == 1 and back.train_ids == [0] and back.test_ids == []
    assert max_abs(back.K, ds.K) < 1e-6


def test_colmap_one_camera_per_distinct_intrinsics(exports):
    out = exports["colmap"]
    rec = pycolmap.Reconstruction(out / "sparse" / "0")
    assert rec.num_cameras() == N - 1 and rec.num_images() == N
    assert all(c.model_name == "PINHOLE" for c in rec.cameras.values())
    assert read_points3D(out)[0].shape == (0, 3)  # no GT points posing as SfM points


def test_nerf_file_uses_opengl_axes(ds, exports):
    out = exports["nerf"]
    doc = json.loads((out / "transforms.json").read_text())
    gl = np.array(doc["frames"][0]["transform_matrix"])
    # y and z camera axes flip sign, x axis and position are unchanged
    assert np.allclose(gl[:3, 0], ds.c2w[0, :3, 0]) and np.allclose(
        gl[:3, 1:3], -ds.c2w[0, :3, 1:3]
    )
    assert np.allclose(gl[:3, 3], ds.c2w[0, :3, 3])
    assert doc["test_filenames"] == ["images/000000.png"]


def test_reexport_replaces_previous_export(ds, tmp_path):
    out = tmp_path / "d"
    save_dataset(ds, out, "nerf")
    save_dataset(ds, out, "idr")
    assert detect_format(out) == "idr" and not (out / "transforms.json").exists()


# --- foreign datasets (no surfbench.json) -------------------------------------------------------


def strip_sidecar(out: Path, tmp_path: Path) -> Path:
    foreign = tmp_path / "scan42"
    shutil.copytree(out, foreign)
    (foreign / "surfbench.json").unlink()
    shutil.rmtree(foreign / "gt")
    return foreign


def test_foreign_import_derives_split_and_bbox(ds, exported, tmp_path):
    fmt, out = exported
    back = load_dataset(strip_sidecar(out, tmp_path))
    assert back.name == "scan42" and back.meta["source_format"] == fmt
    assert back.test_ids == [0] and back.train_ids == [1, 2, 3, 4]  # every 8th view held out
    assert max_abs(back.c2w, ds.c2w) < 1e-6 and back.gt_mesh is None
    if fmt == "idr":  # box of scale_mat · [-1, 1]^3: centre ± half the bbox diagonal
        r = 0.5 * np.linalg.norm(ds.bbox[1] - ds.bbox[0])
        expected = ds.bbox.mean(0) + np.array([[-r], [r]])
    elif fmt == "nerf":  # the aabb key of transforms.json
        expected = ds.bbox
    else:  # no 3D points: from the cameras
        expected = bbox_from_cameras(ds.c2w)
    assert max_abs(back.bbox, expected) < 1e-12
    assert np.array_equal(back.masks, ds.masks)


def test_foreign_idr_without_masks_folder(exports, tmp_path):
    out = exports["idr"]
    foreign = strip_sidecar(out, tmp_path)
    shutil.rmtree(foreign / "mask")
    assert load_dataset(foreign).masks is None


def test_foreign_colmap_bbox_from_points(ds, tmp_path):
    rng = np.random.default_rng(1)
    pts = np.concatenate([rng.uniform(-1, 1, (200, 3)), [[50.0, 50.0, 50.0]]])  # one outlier
    write_dir = tmp_path / "colmap"
    write_dir.mkdir()
    write_colmap(ds, write_dir, points=pts)
    back = load_dataset(write_dir)
    lo, hi = np.percentile(pts, [1, 99], axis=0)
    assert max_abs(back.bbox, [lo - 0.05 * (hi - lo), hi + 0.05 * (hi - lo)]) < 1e-12
    assert back.bbox.max() < 2.0  # the outlier is ignored
    assert max_abs(read_points3D(write_dir / "sparse" / "0")[0], pts) < 1e-12


def test_colmap_text_model_and_model_folder_path(ds, exports, tmp_path):
    out = exports["colmap"]
    foreign = strip_sidecar(out, tmp_path)
    rec = pycolmap.Reconstruction(foreign / "sparse" / "0")
    for f in (foreign / "sparse" / "0").iterdir():
        f.unlink()
    rec.write_text(foreign / "sparse" / "0")
    back = load_dataset(foreign / "sparse" / "0")  # a path to the model folder itself
    assert max_abs(back.c2w, ds.c2w) < 1e-6 and back.num_views == N


def test_blender_layout_rgba_and_camera_angle(tmp_path):
    rgba = np.zeros((2, 4, 4), dtype=np.uint8)
    rgba[:, :2] = 255  # alpha: top half opaque white-red
    for split in ("train", "test"):
        (tmp_path / split).mkdir()
        img = np.dstack([np.full((4, 4), 255), np.zeros((4, 4)), np.zeros((4, 4)), rgba[0]])
        Image.fromarray(img.astype(np.uint8), mode="RGBA").save(tmp_path / split / "r_0.png")
        pose = np.eye(4)
        pose[:3, 3] = [0.0, 0.0, 4.0]  # OpenGL camera at z = 4 looking down -z at the origin
        doc = {
            "camera_angle_x": 2 * math.atan(0.5),
            "frames": [{"file_path": f"./{split}/r_0", "transform_matrix": pose.tolist()}],
        }
        (tmp_path / f"transforms_{split}.json").write_text(json.dumps(doc))
    back = load_dataset(tmp_path)
    assert back.train_ids == [0] and back.test_ids == [1]
    assert max_abs(back.K[0], [[4, 0, 2], [0, 4, 2], [0, 0, 1]]) < 1e-12  # f = 0.5·4/tan(atan .5)
    assert max_abs(back.c2w[0, :3, :3], np.diag([1.0, -1.0, -1.0])) == 0.0
    assert np.array_equal(back.masks[0, :, 0], [True, True, False, False])
    assert max_abs(back.image(0)[3, 0], [1.0, 1.0, 1.0]) == 0.0  # transparent -> white


# --- malformed input ----------------------------------------------------------------------------


def test_idr_missing_camera_key_names_file_and_key(exports, tmp_path):
    out = exports["idr"]
    bad = strip_sidecar(out, tmp_path)
    cams = dict(np.load(bad / "cameras_sphere.npz"))
    del cams["world_mat_3"]
    np.savez(bad / "cameras_sphere.npz", **cams)
    with pytest.raises(FormatError, match=r"cameras_sphere\.npz.*'world_mat_3'"):
        load_dataset(bad)


def test_idr_corrupt_camera_file(exports, tmp_path):
    out = exports["idr"]
    bad = strip_sidecar(out, tmp_path)
    (bad / "cameras_sphere.npz").write_bytes(b"not a zip")
    with pytest.raises(FormatError, match=r"cameras_sphere\.npz"):
        load_dataset(bad)


def test_empty_folder_and_missing_path(tmp_path):
    with pytest.raises(FormatError, match="unknown dataset layout") as e:
        load_dataset(tmp_path)
    assert str(tmp_path) in str(e.value)
    with pytest.raises(FormatError, match="not found"):
        load_dataset(tmp_path / "nope")


def test_unknown_layout(tmp_path):
    (tmp_path / "images").mkdir()
    (tmp_path / "notes.txt").write_text("hello")
    with pytest.raises(FormatError, match="unknown dataset layout"):
        detect_format(tmp_path)


@pytest.mark.parametrize("content", ['{"fl_x": 10}', '{"frames": []}', "[1, 2]", "{not json"])
def test_transforms_without_frames(tmp_path, content):
    (tmp_path / "transforms.json").write_text(content)
    with pytest.raises(FormatError, match=r"transforms\.json"):
        load_dataset(tmp_path)


def test_nerf_size_mismatch_names_file(exports, tmp_path):
    bad = strip_sidecar(exports["nerf"], tmp_path)
    doc = json.loads((bad / "transforms.json").read_text())
    doc["w"] = 2 * W  # e.g. intrinsics of full-size images next to downscaled files
    (bad / "transforms.json").write_text(json.dumps(doc))
    with pytest.raises(FormatError, match=r"transforms\.json.*w = 24"):
        load_dataset(bad)


def test_blender_missing_test_split(tmp_path):
    (tmp_path / "transforms_train.json").write_text('{"frames": [{"file_path": "a"}]}')
    with pytest.raises(FormatError, match=r"transforms_test\.json"):
        load_dataset(tmp_path)


def test_colmap_distorted_camera_is_refused(ds, tmp_path):
    write_colmap(ds, tmp_path)
    rec = pycolmap.Reconstruction(tmp_path / "sparse" / "0")
    rec.cameras[1].model, rec.cameras[1].params = "SIMPLE_RADIAL", [10.0, 6.0, 5.0, 0.1]
    rec.write(tmp_path / "sparse" / "0")
    with pytest.raises(FormatError, match="SIMPLE_RADIAL.*image_undistorter"):
        load_dataset(tmp_path)


def test_colmap_missing_image_names_file(ds, tmp_path):
    write_colmap(ds, tmp_path)
    (tmp_path / "images" / "000002.png").unlink()
    with pytest.raises(FormatError, match="000002.png"):
        load_dataset(tmp_path)


def test_sidecar_mismatch_and_bad_export_arguments(ds, exports, tmp_path):
    out = exports["nerf"]
    bad = tmp_path / "bad"
    shutil.copytree(out, bad)
    doc = json.loads((bad / "surfbench.json").read_text())
    doc["num_views"] = 7
    (bad / "surfbench.json").write_text(json.dumps(doc))
    with pytest.raises(FormatError, match=r"surfbench\.json.*7 views"):
        load_dataset(bad)
    with pytest.raises(FormatError, match="unknown format 'ply'"):
        save_dataset(ds, tmp_path / "x", "ply")  # type: ignore[arg-type]
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "thesis.tex").write_text("keep me")
    with pytest.raises(FormatError, match="refusing to overwrite"):
        save_dataset(ds, tmp_path / "mine", "idr")
    assert (tmp_path / "mine" / "thesis.tex").read_text() == "keep me"


@pytest.mark.parametrize("fmt", ["nerf", "colmap"])
def test_skewed_intrinsics_are_refused(fmt, tmp_path):
    ds = make_dataset()
    ds.K[2, 0, 1] = 0.5
    with pytest.raises(FormatError, match="skew"):
        save_dataset(ds, tmp_path / "d", fmt)
    assert not (tmp_path / "d").exists()  # nothing half-written
    back = load_dataset(save_dataset(ds, tmp_path / "i", "idr"))  # IDR's P holds any K
    assert max_abs(back.K, ds.K) < 1e-6


# --- the IDR projection decomposition -----------------------------------------------------------


def test_load_K_Rt_from_P_exact_values():
    K = np.array([[100.0, 0.0, 32.0], [0.0, 120.0, 24.0], [0.0, 0.0, 1.0]])
    R = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # w2c: 90° about z
    C = np.array([1.0, 2.0, 3.0])
    P = K @ np.hstack([R, (-R @ C)[:, None]])
    # K·R = [[0, -100, 32], [120, 0, 24], [0, 0, 1]]; t = -R·C = [2, -1, -3]; K·t = [104, -192, -3]
    assert np.array_equal(P, [[0, -100, 32, 104], [120, 0, 24, -192], [0, 0, 1, -3]])
    for scale in (1.0, -2.0):  # P is defined up to scale, negative included
        K_out, c2w = load_K_Rt_from_P(scale * P)
        assert max_abs(K_out, K) < 1e-12
        assert max_abs(c2w[:3, :3], R.T) < 1e-12 and max_abs(c2w[:3, 3], C) < 1e-12
        assert np.array_equal(c2w[3], [0, 0, 0, 1])


def test_decomposition_matches_neus_normalised_frame(ds):
    # NeuS decomposes P·S in the unit-sphere frame; S applied back gives our world-frame pose
    S = scale_mat_for_bbox(ds.bbox)
    P = projection_matrix(ds.K[1], ds.c2w[1])
    K_n, c2w_n = load_K_Rt_from_P(P @ S)
    assert max_abs(K_n, ds.K[1]) < 1e-9
    assert max_abs(c2w_n[:3, :3], ds.c2w[1, :3, :3]) < 1e-9
    assert max_abs(S[:3, :3] @ c2w_n[:3, 3] + S[:3, 3], ds.c2w[1, :3, 3]) < 1e-9


def test_load_K_Rt_from_P_singular():
    with pytest.raises(FormatError, match="singular"):
        load_K_Rt_from_P(np.zeros((3, 4)))


# --- derived split / bbox helpers ---------------------------------------------------------------


def test_every_nth_split_edges():
    assert every_nth_split(1) == ([0], [0])
    assert every_nth_split(9) == ([1, 2, 3, 4, 5, 6, 7], [0, 8])
    with pytest.raises(FormatError):
        every_nth_split(0)


def test_bbox_helpers_by_hand():
    # cameras at distance 2 on ±x and ±y, looking at the origin: centre 0, half-size 1
    c2w = np.stack([look_at(np.array(e)) for e in ([2.0, 0, 0], [-2.0, 0, 0], [0, 2.0, 0])])
    assert max_abs(bbox_from_cameras(c2w), [[-1, -1, -1], [1, 1, 1]]) < 1e-12
    pts = np.array([[0.0, 0.0, 0.0], [10.0, 10.0, 10.0]])
    box = bbox_from_points(pts, lo=0, hi=100, margin=0.1)
    assert np.array_equal(box, [[-1.0, -1.0, -1.0], [11.0, 11.0, 11.0]])
    with pytest.raises(FormatError, match="non-empty"):
        bbox_from_points(np.zeros((0, 3)))


def test_the_data_layer_is_the_one_place_for_datasets():
    """synthetic renders scenes; reading and writing datasets is data's alone (no re-exports)."""
    import data
    import synthetic

    assert not hasattr(synthetic, "load_dataset") and not hasattr(synthetic, "save_dataset")
    assert not hasattr(synthetic, "Dataset")
    ds = make_dataset()
    assert data.Dataset is Dataset and ds.num_views == N
