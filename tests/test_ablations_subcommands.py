"""`ablate run | plan | report | check | compare | propose-bars`: each the mode of `ablate
--matrix M` it names, over the same store (the stub trainer)."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from ablations.cli import SUBCOMMANDS, build_parser, main

MATRIX = """\
name: sub
variants:
  - {id: NG+P, overrides: {}}
  - {id: AG, overrides: {grad.mode: analytic}}
scenes: [sphere]
seeds: [0, 1]
metrics: [chamfer]
"""
STUB = ["--trainer", "test_ablations_stub:StubTrainer", "--no-progress"]


@pytest.fixture()
def ran(tmp_path):
    m = tmp_path / "m.yaml"
    m.write_text(MATRIX)
    out = tmp_path / "out"
    assert main(["run", "--matrix", str(m), "--out", str(out), *STUB]) == 0
    return m, out


def test_run_is_ablate_matrix(ran, capsys):
    m, out = ran
    assert (out / "results.sqlite").exists() and (out / "index.html").exists()
    # the same runs are finished for the old spelling: nothing left to run
    assert main(["--matrix", str(m), "--out", str(out), *STUB]) == 0
    assert "ran 0, skipped 4 finished" in capsys.readouterr().out


def test_plan_prints_the_plan_and_runs_nothing(tmp_path, capsys):
    m = tmp_path / "m.yaml"
    m.write_text(MATRIX)
    assert main(["plan", "--matrix", str(m), "--out", str(tmp_path / "o"), "--workers", "2",
                 *STUB]) == 0  # fmt: skip
    assert "4 runs selected, 0 finished, 4 to run" in capsys.readouterr().out
    assert not (tmp_path / "o" / "results.sqlite").exists()


def test_report_check_propose_and_compare_read_the_store(ran, tmp_path, capsys):
    m, out = ran
    page = out / "index.html"
    page.unlink()
    assert main(["report", "--matrix", str(m), "--out", str(out), *STUB]) == 0
    assert page.exists()
    stamp = page.stat().st_mtime_ns
    bars = tmp_path / "bars.yaml"
    assert main(["propose-bars", "--matrix", str(m), "--out", str(out), str(bars), *STUB]) == 0
    assert "variant:" in bars.read_text()
    assert main(["check", "--matrix", str(m), "--out", str(out), str(bars), *STUB]) == 0
    assert "fail 0" in capsys.readouterr().out and (out / "check.md").exists()
    other = tmp_path / "other"
    shutil.copytree(out, other)
    assert main(["compare", "--matrix", str(m), "--out", str(other), str(out), *STUB]) == 0
    assert (other / "baseline.md").exists()
    assert page.stat().st_mtime_ns == stamp  # check, compare and propose do not redraw


@pytest.mark.parametrize(("argv", "says"), [
    (["report", "--force"], "unrecognized arguments: --force"),
    (["check"], "the following arguments are required: FILE.yaml"),
])  # fmt: skip
def test_a_subcommand_takes_only_its_own_options(tmp_path, capsys, argv, says):
    with pytest.raises(SystemExit) as e:
        main([*argv, "--matrix", str(tmp_path / "m.yaml")])
    assert e.value.code == 2 and says in capsys.readouterr().err


def test_every_subcommand_is_in_the_docs():
    design = (Path(__file__).resolve().parents[1] / "docs" / "design.md").read_text()
    for command in SUBCOMMANDS:
        assert f"`ablate {command}" in design, command
        assert build_parser(command).prog == f"ablate {command}"
