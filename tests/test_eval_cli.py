from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
import trimesh

from eval.cli import main
from eval.geometry import RECORD_KEYS


@pytest.fixture
def meshes(tmp_path):
    pred, gt = tmp_path / "pred.ply", tmp_path / "gt.ply"
    trimesh.creation.icosphere(subdivisions=2, radius=1.01).export(pred)
    trimesh.creation.icosphere(subdivisions=2).export(gt)
    return pred, gt


def strict_json(text: str) -> dict:
    def reject(name):
        raise AssertionError(f"non-standard JSON constant {name}")

    return json.loads(text, parse_constant=reject)


def test_prints_one_json_object_with_the_keys(meshes, capsys):
    pred, gt = meshes
    assert main(["--mesh", str(pred), "--gt", str(gt), "--points", "2000"]) == 0
    out = capsys.readouterr().out.strip().splitlines()
    assert len(out) == 1
    rec = strict_json(out[0])
    assert tuple(rec) == RECORD_KEYS
    assert rec["protocol"] == "synthetic" and rec["status"] == "ok"
    assert rec["protocol_params"]["n_points"] == 2000


def test_tau_protocol_and_params_are_passed_on(meshes, capsys):
    pred, gt = meshes
    argv = ["--mesh", str(pred), "--gt", str(gt), "--protocol", "tnt", "--tau", "0.02", "0.01"]
    argv += ["--points", "2000", "--seed", "3", "--param", "crop=[[-2,-2,-2],[2,2,2]]"]
    assert main(argv + ["--percentiles"]) == 0
    rec = strict_json(capsys.readouterr().out)
    assert rec["protocol"] == "tnt" and rec["tau"] == 0.02
    assert set(rec["f1_at"]) == {"0.01", "0.02"}
    assert rec["protocol_params"]["crop"] == [[-2, -2, -2], [2, 2, 2]]
    assert rec["protocol_params"]["seed"] == 3 and "acc_p95" in rec


def test_missing_file_exits_2_naming_the_path(meshes, tmp_path, capsys):
    _, gt = meshes
    missing = tmp_path / "missing_mesh.ply"
    assert main(["--mesh", str(missing), "--gt", str(gt)]) == 2
    err = capsys.readouterr().err.strip()
    assert str(missing) in err and len(err.splitlines()) == 1


def test_unreadable_file_exits_2(meshes, tmp_path, capsys):
    pred, _ = meshes
    junk = tmp_path / "junk.ply"
    junk.write_bytes(b"\x00garbage")
    assert main(["--mesh", str(pred), "--gt", str(junk)]) == 2
    assert "junk.ply" in capsys.readouterr().err


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--protocol", "dtuu"], "invalid choice"),
        (["--param", "max_dst=3", "--protocol", "dtu"], "did you mean 'max_dist'"),
        (["--param", "nonsense"], "KEY=VALUE"),
        (["--protocol", "dtu", "--points", "10"], "n_points does not apply"),
        (["--tau", "-1"], "taus"),
        (["--points", "many"], "invalid int"),
    ],
)
def test_bad_values_exit_2_with_a_message(meshes, capsys, extra, message):
    pred, gt = meshes
    assert main(["--mesh", str(pred), "--gt", str(gt), *extra]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1


def test_degenerate_mesh_prints_a_failed_record(meshes, tmp_path, capsys):
    _, gt = meshes
    cloud = tmp_path / "cloud.ply"
    trimesh.PointCloud(np.random.default_rng(0).random((10, 3))).export(cloud)
    assert main(["--mesh", str(cloud), "--gt", str(gt), "--points", "100"]) == 0
    rec = strict_json(capsys.readouterr().out)
    assert rec["status"] == "failed" and "no faces" in rec["reason"]
    assert rec["acc"] is None and rec["f1"] == 0.0


def test_module_entry_point_exits_2_without_traceback(tmp_path):
    missing = tmp_path / "nope.ply"
    proc = subprocess.run(
        [sys.executable, "-m", "eval.cli", "--mesh", str(missing), "--gt", str(missing)],
        capture_output=True, text=True, check=False,
    )  # fmt: skip
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr and "nope.ply" in proc.stderr


def test_a_closed_stdout_exits_2_with_one_line(meshes):
    pred, gt = meshes
    cmd = [sys.executable, "-m", "eval.cli", "--mesh", str(pred), "--gt", str(gt)]
    proc = subprocess.Popen(
        [*cmd, "--points", "500"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    proc.stdout.close()  # the reader is gone before the record is written (`| head -c 0`)
    err = proc.stderr.read()
    assert proc.wait() == 2
    assert err.strip() == "recon-eval: error: stdout was closed" and "Traceback" not in err


def test_a_bug_inside_the_evaluation_shows_its_traceback(meshes, monkeypatch):
    import eval.cli

    def broken(*args, **kwargs):
        raise ValueError("a bug in a metric")

    monkeypatch.setattr(eval.cli, "evaluate_mesh", broken)
    pred, gt = meshes
    with pytest.raises(ValueError, match="a bug in a metric"):
        main(["--mesh", str(pred), "--gt", str(gt), "--points", "100"])


def test_unusable_ground_truth_exits_2(meshes, tmp_path, capsys):
    pred, _ = meshes
    flat = tmp_path / "flat.ply"  # one triangle of zero area: no surface to compare with
    trimesh.Trimesh([[0, 0, 0], [1, 0, 0], [2, 0, 0]], [[0, 1, 2]], process=False).export(flat)
    assert main(["--mesh", str(pred), "--gt", str(flat)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("recon-eval: error: ground-truth mesh is unusable: mesh has zero")
    assert len(err.splitlines()) == 1
