"""Real captures in recon: the mesh's silhouette IoU, extraction inside IDR's sphere, held-out
views at another scale, and recon-train / python -m recon.prior on a dataset read from disk
(8-bit images, round-off skew, masks noted, threads recorded, no empty --out on a failure)."""

from __future__ import annotations

import json
import math
import shutil

import numpy as np
import pytest
import torch
import trimesh
from test_recon_train import TINY

import synthetic
from data import load_dataset, save_dataset
from data.dataset import Dataset
from eval.run_figures import mask_figures, silhouettes
from recon.extract import extract_mesh
from recon.fields import Frame
from recon.heldout import held_out_set


def _camera_looking_up_z(f: float = 10.0, c: float = 10.0) -> tuple[np.ndarray, np.ndarray]:
    """K of a 20 x 20 image and a c2w at (0, 0, -3) looking along +z (OpenCV axes)."""
    K = np.array([[f, 0.0, c], [0.0, f, c], [0.0, 0.0, 1.0]])
    c2w = np.eye(4)
    c2w[2, 3] = -3.0
    return K, c2w


def test_silhouette_iou_of_a_cube_against_half_its_square():
    """The cube [-1, 1]^3 seen from z = -3 with f = 10: its front face (distance 2) spans
    10 * 1/2 = 5 px each side of the centre, so the silhouette is exactly pixels 5..14 in u and v
    (100 px; the back face projects inside it). A mask of its upper half (50 px) has IoU 0.5;
    a second view whose mask is the silhouette itself has IoU 1, so the mean is 0.75."""
    K, c2w = _camera_looking_up_z()
    cube = trimesh.creation.box(extents=(2.0, 2.0, 2.0))
    masks = np.zeros((2, 20, 20), bool)
    masks[0, 5:10, 5:15] = True
    masks[1, 5:15, 5:15] = True
    ds = Dataset(
        "cube", np.zeros((2, 20, 20, 3), np.float32), np.stack([K, K]), np.stack([c2w, c2w]),
        [0], [0, 1], np.array([[-1.0, -1.0, -1.0], [1.0, 1.0, 1.0]]), masks=masks,
    )  # fmt: skip
    sil = silhouettes(cube, ds, [0])[0]
    assert sil.sum() == 100 and sil[5:15, 5:15].all()
    assert mask_figures(cube, ds, [0, 1]) == {"mask_iou": 0.75}
    assert mask_figures(cube, ds, [0]) == {"mask_iou": 0.5}
    assert mask_figures(trimesh.Trimesh(), ds, [0]) == {}  # no faces: no figure


def test_extraction_keeps_what_lies_inside_the_sphere():
    """A ball of radius 0.3 on a plane z = -0.5 that fills the box: inside the sphere of radius
    0.8 only the disc of radius sqrt(0.8^2 - 0.5^2) of the plane remains (area 0.39 pi) with
    the ball (0.36 pi), instead of the plane's 4 across the whole box."""

    def ball_on_table(x: torch.Tensor) -> torch.Tensor:
        return torch.minimum(x.norm(dim=-1) - 0.3, x[:, 2] + 0.5)

    plain = extract_mesh(ball_on_table, Frame((0.0, 0.0, 0.0), 1.0), 96, keep_largest=False)
    inside = Frame((0.0, 0.0, 0.0), 1.0, (0.0, 0.0, 0.0, 0.8))
    clipped = extract_mesh(ball_on_table, inside, 96, keep_largest=False)
    assert plain.area == pytest.approx(4.0 + 0.36 * math.pi, rel=0.02)
    assert clipped.area == pytest.approx(0.39 * math.pi + 0.36 * math.pi, rel=0.03)
    assert np.linalg.norm(clipped.vertices, axis=1).max() < 0.8 + 2 * 2 / 95


def test_frame_of_a_dataset_holds_its_sphere():
    ds = Dataset(
        "s", np.zeros((1, 2, 2, 3), np.float32), np.eye(3)[None], np.eye(4)[None], [0], [0],
        np.array([[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]]), sphere=np.array([0.5, 0.5, 0.5, 1.0]),
    )  # fmt: skip
    frame = Frame.for_dataset(ds, 0.0)
    assert frame.center == (0.5, 0.5, 0.5) and frame.scale == 1.0  # grown to the sphere's cube
    assert frame.sphere == (0.0, 0.0, 0.0, 1.0)
    ds.sphere = None
    assert Frame.for_dataset(ds, 0.0) == Frame.from_bbox(ds.bbox, 0.0)


def test_held_out_set_at_half_the_training_scale():
    rng = np.random.default_rng(0)
    images = rng.integers(0, 256, (3, 8, 12, 3), dtype=np.uint8)
    K = np.tile(np.array([[10.0, 0, 6], [0, 10, 4], [0, 0, 1]]), (3, 1, 1))
    ds = Dataset(
        "h", images, K, np.tile(np.eye(4), (3, 1, 1)), [0], [1, 2],
        np.array([[-1.0] * 3, [1.0] * 3]), masks=images[..., 0] > 127,
    )  # fmt: skip
    same = held_out_set(ds, [2], 1.0)
    assert same.num_views == 1 and np.array_equal(same.images[0], images[2])
    half = held_out_set(ds, [1, 2], 2.0)
    assert half.hw == (4, 6) and np.allclose(half.K[0], [[5, 0, 3], [0, 5, 2], [0, 0, 1]])
    block = images[1, 0:2, 0:2].astype(np.float64).mean(axis=(0, 1))
    assert np.array_equal(half.images[0, 0, 0], np.round(block).astype(np.uint8))


# --- the whole path on a dataset folder ---------------------------------------------------------


@pytest.fixture(scope="module")
def foreign_idr(tmp_path_factory):
    """A rendered scene exported as IDR without surfbench.json: read as a foreign NeuS folder
    (8-bit images, round-off skew from the P decomposition, the scale_mat's sphere)."""
    scene = synthetic.load_scene(
        "csg-object",
        {"image.width": 64, "image.height": 64, "cameras.views": 14, "cameras.test_views": 2},
    )
    out = save_dataset(synthetic.render(scene), tmp_path_factory.mktemp("idr") / "scan7", "idr")
    (out / "surfbench.json").unlink()
    shutil.rmtree(out / "gt")
    return out


def _fast(extra: dict | None = None) -> list[str]:
    tiny = {**TINY, "curve.enabled": False, "eval.test_views": 1, **(extra or {})}
    tiny.pop("device")
    return ["--set", *(f"{k}={v}" for k, v in tiny.items())]


def test_recon_train_on_a_neus_folder(foreign_idr, tmp_path, capsys, caplog):
    from recon.cli import main

    out = tmp_path / "run"
    args = ["--data", str(foreign_idr), "--downscale", "2", *_fast({"eval.downscale": 2})]
    args += ["--threads", "1"]
    assert main([*args, "--device", "cpu", "--out", str(out), "--quiet"]) == 0
    m = json.loads((out / "metrics.json").read_text())
    assert m["status"] == "ok" and m["cost"]["threads"] == 1
    assert m["masks"] == "unused" and 0.0 <= m["mask_iou"] <= 1.0
    assert m["data"]["downscale"] == 2.0 and m["data"]["hw"] == [32, 32]
    assert m["data"]["read_hw"] == [64, 64] and m["data"]["format"] == "idr"
    assert m["chamfer"] is None  # a foreign folder has no GT mesh
    said = [r for r in caplog.records if "has masks, but loss.mask_weight is 0" in r.message]
    assert len(said) == 1 and said[0].levelname == "WARNING"  # once, on stderr by default
    summary = capsys.readouterr().out.strip().splitlines()[-1]
    assert "; ;" not in summary and "masks unused" in summary and "mask_iou=" in summary


def test_a_rendered_scene_records_its_unused_masks_without_a_warning(tmp_path, capsys, caplog):
    """A rendered scene's masks are exact and its background is the sky model: the run records
    masks: unused, and says nothing (a matrix would print it for every run)."""
    from recon.cli import main

    scene = ["--scene", "sphere", "--scene-set", "image.width=16", "--scene-set", "image.height=16"]
    out = tmp_path / "run"
    assert (
        main([*scene, *_fast(), "--threads", "1", "--device", "cpu", "--out", str(out), "--quiet"])
        == 0
    )
    assert json.loads((out / "metrics.json").read_text())["masks"] == "unused"
    assert not [r for r in caplog.records if "has masks, but" in r.message]


def test_a_real_skew_stops_megasurf_naming_the_view_and_leaves_no_folder(
    tmp_path, capsys, monkeypatch
):
    from recon.cli import main

    monkeypatch.setenv("SURFBENCH_CACHE", str(tmp_path / "cache"))  # not the user's cache

    scene = synthetic.load_scene("sphere", {"image.width": 16, "image.height": 16})
    ds = synthetic.render(scene)
    ds.K[3, 0, 1] = 0.5  # a real skew: IDR's P holds it, COLMAP's PINHOLE cannot
    data = save_dataset(ds, tmp_path / "skewed", "idr")
    out = tmp_path / "run"
    ms = ["--set", "prior.enabled=true", "sampling.mode=proposal", "--quiet"]
    assert main(["--data", str(data), *ms, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "view 3: K has a skew K[0, 1] = 0.5" in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_recon_prior_on_an_idr_import_despite_round_off_skew(foreign_idr, tmp_path, capsys):
    from recon.prior.__main__ import main

    back = load_dataset(foreign_idr)
    assert np.abs(back.K[:, 0, 1]).max() > 0  # the decomposition's round-off
    out = tmp_path / "stats.json"
    rc = main(["--data", str(foreign_idr), "--no-cache", "--quiet", "--out", str(out)])
    assert rc == 0
    stats = json.loads(out.read_text())
    # 16 views, every 8th held out (a foreign folder), every 2nd of the 14 others a reference
    assert stats["views"] == 7 and 0 < stats["coverage_mask"] <= 1
    assert "I2026" not in capsys.readouterr().err  # COLMAP's glog kept quiet


def test_data_options_apply_to_data_only(tmp_path, capsys):
    from recon.cli import main

    assert main(["--scene", "sphere", "--downscale", "2", "--out", str(tmp_path)]) == 2
    assert "--downscale: for --data only" in capsys.readouterr().err
    assert main(["--scene", "sphere", "--threads", "0", "--out", str(tmp_path)]) == 2
    assert "expected a number >= 1" in capsys.readouterr().err


def test_recon_prior_takes_a_scene_file(tmp_path, capsys):
    from recon.prior.__main__ import main
    from synthetic.library import scene_path

    scene = tmp_path / "ball.yaml"
    scene.write_text(scene_path("sphere").read_text())
    sets = ["--scene-set", "image.width=32", "--scene-set", "image.height=32",
            "--scene-set", "cameras.views=6"]  # fmt: skip
    assert main(["--scene-file", str(scene), *sets, "--no-cache", "--quiet"]) == 0
    stats = json.loads(capsys.readouterr().out)
    assert stats["scene"] == str(scene) and stats["views"] == 3 and "coverage" in stats
