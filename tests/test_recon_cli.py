from __future__ import annotations

import json

import pytest
from test_recon_train import TINY

from recon.cli import main

SCENE = ["--scene", "sphere", "--scene-set", "image.width=16", "--scene-set", "image.height=16",
         "--scene-set", "cameras.views=6", "--scene-set", "cameras.test_views=1",
         "--scene-set", "gt.mesh_resolution=48"]  # fmt: skip


def _sets(overrides: dict) -> list[str]:
    out = []
    for k, v in overrides.items():
        out += ["--set", f"{k}={v}"]
    return out


def test_a_tiny_run_writes_its_files(tmp_path, capsys):
    tiny = {**TINY, "train.steps": 2, "eval.render_test_views": False}
    tiny.pop("device")
    rc = main([*SCENE, *_sets(tiny), "--device", "cpu", "--out", str(tmp_path), "--quiet"])
    assert rc == 0
    for name in ("mesh.ply", "metrics.json", "config.yaml", "log.jsonl"):
        assert (tmp_path / name).is_file()
    m = json.loads((tmp_path / "metrics.json").read_text())
    assert m["status"] == "ok" and m["cost"]["device"] == "cpu" and m["cost"]["steps"] == 2
    assert "recon-train: ok" in capsys.readouterr().out


@pytest.mark.parametrize(
    "args, match",
    [
        (["--set", "grad.mdoe=analytic"], "grad.mode"),
        (["--set", "train.steps=abc"], "expected an integer"),
        (["--set", "novalue"], "key=value"),
        (["--scene-set", "image.widht=8"], "image"),
    ],
)
def test_user_errors_exit_2_with_one_line(tmp_path, capsys, args, match):
    rc = main(["--scene", "sphere", *args, "--out", str(tmp_path)])
    err = capsys.readouterr().err
    assert rc == 2 and match in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1


def test_unknown_scene_and_missing_files_exit_2(tmp_path, capsys):
    assert main(["--scene", "sphear", "--out", str(tmp_path)]) == 2
    assert "sphear" in capsys.readouterr().err
    assert main(["--scene-file", str(tmp_path / "nope.yaml"), "--out", str(tmp_path)]) == 2
    assert "nope.yaml" in capsys.readouterr().err
    assert main(["--data", str(tmp_path / "nodata"), "--out", str(tmp_path)]) == 2
    assert "nodata" in capsys.readouterr().err
