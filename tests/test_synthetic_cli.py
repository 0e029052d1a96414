"""`synth list` and `synth render`: output, files, exit code 2 with one line on bad input."""

from __future__ import annotations

import pytest
import yaml

import data
import synthetic
from synthetic.cli import main

TINY = ["image.width=16", "image.height=16", "cameras.views=4", "cameras.test_views=1"]
TINY += ["gt.mesh_resolution=32", "gt.points=100"]


@pytest.fixture(autouse=True)
def _cache(tmp_path_factory, monkeypatch):
    monkeypatch.setenv("SURFBENCH_CACHE", str(tmp_path_factory.getbasetemp() / "cache"))


def test_list_prints_one_scene_a_line(capsys):
    assert main(["list"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    names = [line.split()[0] for line in lines]
    assert len(lines) >= 8 and names == synthetic.scene_names()
    assert all(len(line.split(maxsplit=1)) == 2 for line in lines)


def test_render_writes_a_dataset(tmp_path, capsys):
    out = tmp_path / "ds"
    assert main(["render", "--scene", "sphere", "--out", str(out), "--set", *TINY]) == 0
    summary = capsys.readouterr().out.strip()
    assert "4 train + 1 test views, 16x16" in summary and summary.endswith(" s")
    assert (out / "surfbench.json").is_file() and any(out.rglob("*.png"))
    back = data.load_dataset(out)
    assert back.num_views == 5 and back.test_ids == [4]


def test_render_a_user_scene_file_through_a_stub_writer(tmp_path, capsys, monkeypatch):
    written = {}

    def fake_save(ds, out_dir, fmt="idr"):
        written.update(ds=ds, out=out_dir, fmt=fmt)
        return out_dir

    monkeypatch.setattr(data, "save_dataset", fake_save)
    scene = {
        "name": "mine",
        "description": "a user scene",
        "cameras": {"rig": "rings", "views": 3, "test_views": 1, "elevations_deg": [20.0]},
        "materials": {"m": {"type": "noise", "color": [0.5, 0.5, 0.5]}},
        "objects": [{"type": "capsule", "a": [0, 0, -0.5], "b": [0, 0, 0.5], "radius": 0.2}],
    }
    scene["objects"][0]["material"] = "m"
    path = tmp_path / "mine.yaml"
    path.write_text(yaml.safe_dump(scene))
    args = ["render", "--scene-file", str(path), "--out", str(tmp_path / "o"), "--format", "nerf"]
    assert main([*args, "--set", *TINY[:2], "gt.mesh_resolution=16"]) == 0
    assert written["fmt"] == "nerf" and written["ds"].name == "mine"
    assert written["ds"].images.shape == (4, 16, 16, 3)
    assert "mine: 3 train + 1 test views" in capsys.readouterr().out


@pytest.mark.parametrize(
    "argv, fragment",
    [
        (["render", "--scene", "nope", "--out", "x"], "unknown scene 'nope'"),
        (["render", "--scene", "sphere", "--out", "x", "--set", "image.widht=3"], "width"),
        (["render", "--scene", "sphere", "--out", "x", "--set", "cameras.views"], "key=value"),
        (["render", "--scene", "sphere"], "--out"),
        (["render", "--scene", "sphere", "--out", "x", "--format", "obj"], "invalid choice"),
        (["render", "--scene-file", "/no/such.yaml", "--out", "x"], "does not exist"),
        (["explode"], "invalid choice"),
        ([], "required"),
    ],
)
def test_bad_input_exits_2_with_one_line(argv, fragment, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("synth: error:") and fragment in err
    assert len(err.splitlines()) == 1 and "Traceback" not in err


def _one_line_error(capsys, fragment: str) -> None:
    err = capsys.readouterr().err.strip()
    assert err.startswith("synth: error:") and fragment in err, err
    assert len(err.splitlines()) == 1 and "Traceback" not in err


@pytest.mark.parametrize(
    "extra, fragment",
    [
        (["--device", "gpu7"], "--device 'gpu7': not a torch device"),
        (["--set", "objects[0].radius=.nan"], "objects[0].radius: nan must be a finite number"),
        (["--set", "cameras.fov_deg=-5"], "cameras.fov_deg: -5 must be in [1, 170]"),
        (["--set", "render.hit_eps=0"], "render.hit_eps: 0 must be in (0, 0.1)"),
    ],
)
def test_bad_values_exit_2_before_rendering(tmp_path, capsys, monkeypatch, extra, fragment):
    monkeypatch.setattr(synthetic, "render", None)  # never reached
    assert main(["render", "--scene", "sphere", "--out", str(tmp_path / "o"), *extra]) == 2
    _one_line_error(capsys, fragment)


@pytest.mark.skipif("__import__('torch').cuda.is_available()")
def test_cuda_without_cuda_exits_2(tmp_path, capsys):
    assert main(["render", "--scene", "sphere", "--out", str(tmp_path), "--device", "cuda"]) == 2
    _one_line_error(capsys, "CUDA is not available here")


def test_an_out_that_cannot_be_written_exits_2(tmp_path, capsys, monkeypatch):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    monkeypatch.setattr(synthetic, "render", None)  # never reached
    assert main(["render", "--scene", "sphere", "--out", str(blocker / "ds")]) == 2
    _one_line_error(capsys, "cannot create the folder")
    assert main(["render", "--scene", "sphere", "--out", str(blocker)]) == 2
    _one_line_error(capsys, "exists and is not a folder")
    assert blocker.read_text() == "x"


def test_a_bug_while_rendering_shows_its_traceback(tmp_path, monkeypatch):
    def render(scene, device=None):
        raise ValueError("a bug in the renderer")

    monkeypatch.setattr(synthetic, "render", render)
    with pytest.raises(ValueError, match="a bug in the renderer"):
        main(["render", "--scene", "sphere", "--out", str(tmp_path / "o")])


def test_a_closed_stdout_exits_2_with_one_line():
    import subprocess
    import sys

    proc = subprocess.Popen(
        [sys.executable, "-m", "synthetic.cli", "list"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    proc.stdout.close()  # `synth list | head -c 0`
    err = proc.stderr.read()
    assert proc.wait() == 2
    assert err.strip() == "synth: error: stdout was closed before the list"
