"""recon.section (`python -m recon.section`): cross-sections of a trained SDF against the
scene's exact one."""

from __future__ import annotations

import numpy as np
import pytest
import torch
import yaml

import synthetic
from recon.config import make_config
from recon.fields import Frame
from recon.model import SurfaceModel
from recon.section import load_trained_sdf, main, parse_plane, plane_points, section_values
from schema import to_dict


def test_parse_plane_reads_axis_and_value_and_rejects_the_rest():
    assert parse_plane("y=0.05") == (1, 0.05)
    assert parse_plane(" Z=-1").in_plane == (0, 1)
    for bad in ("w=0", "y", "y=abc"):
        with pytest.raises(ValueError, match="plane"):
            parse_plane(bad)


def test_plane_points_lie_on_the_plane_in_row_major_order():
    pts, u = plane_points(parse_plane("x=0.3"), -1.0, 1.0, 5)
    assert pts.shape == (25, 3) and np.all(pts[:, 0] == np.float32(0.3))
    # row i has the second in-plane axis (z) at u[i], column j the first (y) at u[j]
    assert pts[7, 1] == np.float32(u[2]) and pts[7, 2] == np.float32(u[1])


def _untrained_run(tmp_path, bbox, radius):
    """A run folder holding the geometric initialisation: the SDF is a sphere of `radius` in the
    MLP frame (a recon-train folder at step 0)."""
    cfg = make_config({"sdf.init_radius": radius})
    torch.manual_seed(0)
    model = SurfaceModel.from_config(cfg)
    (tmp_path / "config.yaml").write_text(yaml.safe_dump(to_dict(cfg), sort_keys=False))
    torch.save({"model": model.state_dict(), "step": 0}, tmp_path / "checkpoint.pt")
    return Frame.from_bbox(bbox, cfg.sdf.bbox_padding)


def test_the_initial_sphere_crosses_the_plane_at_its_world_radius(tmp_path):
    scene = synthetic.load_scene("sphere")
    bbox = np.asarray(scene.bbox, dtype=np.float64)
    frame = _untrained_run(tmp_path, bbox, 0.5)
    sdf, step = load_trained_sdf(tmp_path, bbox)
    assert step == 0
    n = 201
    pts, u = plane_points(parse_plane("z=0"), -1.0, 1.0, n)
    pts[:, :2] += np.asarray(frame.center[:2], np.float32)  # centre the grid on the frame
    values = section_values(sdf, pts, n)
    row = values[n // 2]  # the line through the centre
    inside = u[row < 0]
    world_radius = 0.5 * frame.scale
    # the geometric init is a sphere to within the initial MLP's noise; the grid step is 0.01
    assert abs(0.5 * (inside.max() - inside.min()) - world_radius) < 0.03
    gt = section_values(lambda p: scene.sdf(p.double()), pts, n)[n // 2]
    assert abs(0.5 * (np.ptp(u[gt < 0])) - 0.8) < 0.011  # the scene's sphere, radius 0.8


def test_cli_writes_the_figure_and_exits_2_on_a_folder_without_checkpoint(tmp_path, capsys):
    scene = synthetic.load_scene("sphere")
    run = tmp_path / "run"
    run.mkdir()
    _untrained_run(run, np.asarray(scene.bbox, dtype=np.float64), 0.5)
    out = tmp_path / "sec.png"
    args = ["--scene", "sphere", "--plane", "y=0", "--resolution", "40", "--out", str(out)]
    assert main([*args, str(run)]) == 0
    assert out.stat().st_size > 1000
    assert main([*args, str(tmp_path)]) == 2
    assert "not a recon-train output folder" in capsys.readouterr().err


def test_it_runs_as_a_module_of_the_tools_package():
    import os
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    env = {**os.environ, "PYTHONPATH": str(root)}
    cmd = [sys.executable, "-m", "recon.section", "--help"]
    r = subprocess.run(cmd, cwd=root, env=env, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith("usage: python -m recon.section")
