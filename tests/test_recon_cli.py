from __future__ import annotations

import json
from types import SimpleNamespace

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
        (["--set", "train.steps=0"], "train.steps"),
        (["--set", "encoding.log2_table_size=40"], "log2_table_size"),
        ([*SCENE[2:], "--scene-set", "cameras.views=1"], "at least 2"),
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


def test_help_lists_every_config_key_with_its_type_default_and_help():
    from recon.cli import build_parser
    from recon.config import Config
    from schema import all_keys, field_help

    text = build_parser().format_help()
    for key in all_keys(Config):
        assert f"\n  {key}  (" in text, key
    assert "optim.lr_mlp  (float >= 0; default 0.002)" in text
    assert "grad.mode  (`numerical` or `analytic`; default numerical)" in text
    assert "train.time_limit_s  (float > 0 or null; default null)" in text
    assert field_help(Config)["sdf.init_radius"].split()[0] in text.split("sdf.init_radius")[1]


class _Result:
    status, reason, mesh_path, log_path = "ok", "", None, None
    metrics = {"chamfer": 0.01, "cost": {"train_s": 1.0, "steps": 2}}


@pytest.fixture
def fake_run(monkeypatch):
    """recon-train without rendering or training: records the config train() got."""
    import recon.train
    import synthetic

    seen = {}

    def train(cfg, dataset, out_dir, progress=True):
        seen.update(cfg=cfg, out=out_dir)
        return _Result()

    # a stand-in dataset: the CLI reads only its training views before `train`
    monkeypatch.setattr(synthetic, "render", lambda scene: SimpleNamespace(train_ids=[0, 1]))
    monkeypatch.setattr(recon.train, "train", train)
    return seen


def test_set_takes_several_items_after_one_flag(tmp_path, fake_run, capsys):
    rc = main([*SCENE, "--set", "grad.mode=analytic", "train.steps=7", "--out", str(tmp_path)])
    assert rc == 0 and fake_run["cfg"].grad.mode == "analytic" and fake_run["cfg"].train.steps == 7
    assert "recon-train: ok; chamfer=0.01" in capsys.readouterr().out


@pytest.mark.parametrize(
    "args, match",
    [
        (["--set", "optim.lr_mlp=nan"], "optim.lr_mlp: expected a number, got 'nan'"),
        (["--set", "optim.lr_mlp=.nan"], "optim.lr_mlp must be a finite number, got nan"),
        (["--set", "optim.lr_mlp=-1"], "optim.lr_mlp must be >= 0, got -1"),
        (["--scene-set", "objects[0].radius=.inf"], "objects[0].radius: inf must be a finite"),
        (["--scene-set", "image.width"], "needs the form key=value"),
        (["--bogus"], "unrecognized arguments: --bogus"),
    ],
)
def test_bad_values_exit_2_before_anything_runs(tmp_path, fake_run, capsys, args, match):
    assert main([*SCENE, *args, "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert match in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert "cfg" not in fake_run


def test_an_out_that_cannot_be_a_folder_exits_2(tmp_path, fake_run, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    for out, match in ((blocker, "exists and is not a folder"), (blocker / "sub", "cannot create")):
        assert main([*SCENE, "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert f"recon-train: error: --out {out}" in err and match in err
        assert len(err.strip().splitlines()) == 1
    assert "cfg" not in fake_run and blocker.read_text() == "x"


def test_a_checkpoint_of_another_config_exits_2(tmp_path, monkeypatch, capsys, fake_run):
    import recon.train
    from recon.checkpoint import CheckpointMismatch

    def train(*args, **kwargs):
        raise CheckpointMismatch("out/checkpoint.pt was written by another config")

    monkeypatch.setattr(recon.train, "train", train)
    assert main([*SCENE, "--out", str(tmp_path)]) == 2
    assert "another config" in capsys.readouterr().err


@pytest.mark.parametrize("error", [ValueError("a bug"), OSError("a bug"), KeyError("a bug")])
def test_a_bug_inside_training_shows_its_traceback(tmp_path, monkeypatch, fake_run, error):
    import recon.train

    def train(*args, **kwargs):
        raise error

    monkeypatch.setattr(recon.train, "train", train)
    with pytest.raises(type(error), match="a bug"):
        main([*SCENE, "--out", str(tmp_path)])


def test_a_closed_stdout_exits_2_with_one_line(tmp_path, monkeypatch, fake_run, capsys):
    import sys

    class ClosedPipe:
        def write(self, text):
            raise BrokenPipeError(32, "Broken pipe")

        def flush(self):
            raise BrokenPipeError(32, "Broken pipe")

    monkeypatch.setattr(sys, "stdout", ClosedPipe())
    assert main([*SCENE, "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "recon-train: error: stdout was closed" in err and len(err.strip().splitlines()) == 1


@pytest.mark.skipif("__import__('torch').cuda.is_available()")
def test_cuda_without_cuda_exits_2(tmp_path, fake_run, capsys):
    assert main([*SCENE, "--device", "cuda", "--out", str(tmp_path)]) == 2
    assert "device=cuda but torch.cuda.is_available() is False" in capsys.readouterr().err
