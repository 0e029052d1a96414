"""Stress axes in a matrix: the expansion into levels, the clean-level check, and the
breaking-point and failure-rate rules on hand-made results and on a stub store."""

from __future__ import annotations

import textwrap
from pathlib import Path
from typing import Any

import pytest

from ablations.matrix.model import MatrixError, parse_matrix
from ablations.report.stress import (
    BOOTSTRAP,
    AxisResult,
    Level,
    breaking_point,
    failure,
    failure_counts,
    format_level,
)
from ablations.report.tables import Result
from ablations.run.runner import run_matrix
from ablations.run.trainer import RunOutcome, RunSpec
from tests.test_ablations_stub import StubTrainer

MATRIX = """\
name: s
variants:
  - {id: A, overrides: {}}
  - {id: B, overrides: {grad.mode: analytic}}
scenes: [{name: sphere, overrides: {image.width: 32}}]
seeds: [0, 1, 2]
metrics: [chamfer, f1, psnr]
stress:
  views: [16, 8, 4]
  lights.variation.exposure_std: [0.0, 0.5]
"""


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "m.yaml"
    p.write_text(textwrap.dedent(text))
    return p


def test_each_level_is_one_scene_entry_from_the_clean_one(tmp_path):
    m = parse_matrix(_write(tmp_path, MATRIX))
    assert [a.key for a in m.stress] == ["stress.views", "lights.variation.exposure_std"]
    assert len(m.scenes) == 1 + 2 + 1 and len(m.clean_scenes()) == 1
    clean = m.clean_scenes()[0]
    stressed = [s for s in m.scenes if s.stress is not None]
    assert [s.overrides for s in stressed] == [
        {"image.width": 32, "stress.views": 8},
        {"image.width": 32, "stress.views": 4},
        {"image.width": 32, "lights.variation.exposure_std": 0.5},
    ]
    assert all(s.stress.clean == clean.key for s in stressed)
    assert [s.stress.level for s in stressed] == [8, 4, 0.5]
    assert stressed[0].label == "sphere views=8"
    assert len({s.key for s in m.scenes}) == 4  # each level is its own scene identity


@pytest.mark.parametrize(
    "axes, says",
    [
        ("stress: {views: [16]}", "at least 2"),
        ("stress: {views: [16, 16]}", "repeat"),
        ("stress: {'bad key!': [1, 2]}", "dotted scene key"),
        ("stress: {views: [16, [1]]}", "a finite number, a name or null"),
        ("stress: {views: [16, 8], stress.views: [16, 4]}", "given twice"),
        ("stress: {views: [16, .nan]}", "a finite number"),
    ],
)
def test_malformed_axes_are_matrix_errors(tmp_path, axes, says):
    text = MATRIX.split("stress:")[0] + axes + "\n"
    with pytest.raises(MatrixError, match=says):
        parse_matrix(_write(tmp_path, text))


def test_stress_axes_on_a_dataset_entry_are_refused(tmp_path):
    (tmp_path / "d").mkdir()
    text = MATRIX.replace(
        "scenes: [{name: sphere, overrides: {image.width: 32}}]", "scenes: [{name: scan, data: d}]"
    )
    with pytest.raises(MatrixError, match="stress axes apply to bundled scenes"):
        parse_matrix(_write(tmp_path, text))


def test_the_cli_says_a_bad_level_in_one_line_and_exits_2(tmp_path, capsys):
    from ablations.cli import main

    text = MATRIX.replace("stress:\n  views: [16, 8, 4]", "stress:\n  views: [48, 1]")
    text = text.replace(
        "scenes: [{name: sphere, overrides: {image.width: 32}}]", "scenes: [{name: csg-object}]"
    )
    code = main(
        ["--matrix", str(_write(tmp_path, text)), "--out", str(tmp_path / "o"), "--dry-run"]
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert any("stress.views level 1" in line for line in err)


def test_the_first_level_must_be_the_clean_value(tmp_path, capsys):
    from ablations.cli import main

    text = MATRIX.replace("views: [16, 8, 4]", "views: [24, 12]")
    text = text.replace("{name: sphere, overrides: {image.width: 32}}", "{name: csg-object}")
    code = main(
        ["--matrix", str(_write(tmp_path, text)), "--out", str(tmp_path / "o"), "--dry-run"]
    )
    err = capsys.readouterr().err
    assert code == 2 and "start the levels with 48" in err


# ---- the rules on hand-made results -------------------------------------------------------


def _r(seed: int, chamfer: float | None, status: str = "ok") -> Result:
    metrics = {} if chamfer is None else {"chamfer": chamfer}
    return Result("A", "k", seed, status, metrics, {})


def _levels(*per_level: dict[int, Any]) -> list[Level]:
    """Each level as {seed: chamfer | (chamfer, status)}."""
    out = []
    for i, runs in enumerate(per_level):
        made = {}
        for seed, v in runs.items():
            made[seed] = _r(seed, *v) if isinstance(v, tuple) else _r(seed, v)
        out.append(Level(i, made))
    return out


def test_a_level_breaks_when_its_mean_exceeds_twice_the_clean_mean():
    # clean mean 0.01; level 1 mean 0.019 (holds), level 2 mean 0.021 (breaks)
    lv = _levels({0: 0.01, 1: 0.01}, {0: 0.018, 1: 0.020}, {0: 0.020, 1: 0.022}, {0: 1, 1: 1})
    b = breaking_point(lv)
    assert b.index == 2 and b.seeds == 2 and b.last_run == 3


def test_the_f1_walk_breaks_where_the_mean_f1_halves():
    def lv(i, f1s):
        return Level(i, {sd: Result("A", "k", sd, "ok", {"chamfer": 0.01, "f1": f}, {})
                         for sd, f in f1s.items()})  # fmt: skip

    # clean mean 0.6, half 0.3: level 1 mean 0.375 holds, level 2 mean 0.275 breaks
    levels = [lv(0, {0: 0.6, 1: 0.6}), lv(1, {0: 0.4, 1: 0.35}), lv(2, {0: 0.25, 1: 0.3})]
    assert breaking_point(levels, metric="f1").index == 2
    assert breaking_point(levels).index is None  # the chamfer never moved


def test_a_failed_run_breaks_its_level_whatever_the_mean():
    lv = _levels({0: 0.01, 1: 0.01}, {0: 0.011, 1: (None, "diverged")}, {0: 0.01, 1: 0.01})
    assert breaking_point(lv).index == 1
    lv = _levels({0: 0.01, 1: 0.01}, {0: 0.011, 1: (None, "ok")})  # ok but no surface
    assert breaking_point(lv).index == 1


def test_a_method_that_holds_reads_holds_to_the_last_level():
    lv = _levels({0: 0.01, 1: 0.01, 2: 0.01}, {0: 0.012, 1: 0.013, 2: 0.011})
    b = breaking_point(lv)
    assert b.index is None and b.low == b.high == 2 and b.holds_fraction == 1.0
    axis = _axis(2)
    assert AxisResult("A", None, axis, lv, b, failure_counts(lv)).cell() == "holds to 24"


def test_an_unrun_level_ends_the_search_and_the_cell_says_so():
    lv = _levels({0: 0.01}, {0: 0.012}, {})
    b = breaking_point(lv)
    assert b.index is None and b.last_run == 1
    cell = AxisResult("A", None, _axis(3), lv, b, failure_counts(lv)).cell()
    assert cell == "holds to 24 (later levels not run)"


def test_an_axis_with_no_stressed_level_run_says_so():
    lv = _levels({0: 0.01, 1: 0.01}, {}, {})
    b = breaking_point(lv)
    assert AxisResult("A", None, _axis(3), lv, b, failure_counts(lv)).cell() == (
        "no stressed level run"
    )


def _axis(n: int):
    from ablations.matrix.model import StressAxis

    return StressAxis("views", "stress.views", (48, 24, 12, 6)[:n])


def test_the_interval_is_the_bootstrap_of_the_seeds_by_hand():
    # seed 0 breaks at level 1 (5× its clean), seeds 1 and 2 hold: the mean over all three
    # (clean 0.01; level 1: (0.05 + 0.01 + 0.01) / 3 = 0.0233 > 0.02) breaks at level 1.
    # A resample breaks at 1 unless it lacks seed 0 (then it holds): P(no seed 0) = (2/3)^3 =
    # 0.296, and a resample with seed 0 once among three has mean (0.05+0.02)/3 = 0.0233: breaks.
    lv = _levels({0: 0.01, 1: 0.01, 2: 0.01}, {0: 0.05, 1: 0.01, 2: 0.01})
    b = breaking_point(lv)
    assert b.index == 1
    assert b.holds_fraction == pytest.approx((2 / 3) ** 3, abs=3 / BOOTSTRAP**0.5)
    assert (b.low, b.high) == (1, 2)  # 2 = len(levels): holds
    cell = AxisResult("A", None, _axis(2), lv, b, failure_counts(lv)).cell()
    assert cell == "24 [24–holds]"
    assert breaking_point(lv, rng_seed=0) == b  # the resamples are seeded


def test_no_clean_run_is_broken_before_any_stress():
    lv = _levels({0: (None, "failed")}, {0: 0.01})
    b = breaking_point(lv)
    assert b.index == 0
    assert AxisResult("A", None, _axis(2), lv, b, []).cell() == "no clean run ok"


def test_the_failure_rule():
    assert failure(_r(0, 0.04), 0.01) is None
    assert failure(_r(0, 0.051), 0.01) == "chamfer > 5× clean"
    assert failure(_r(0, None), 0.01) == "no surface"
    assert failure(_r(0, None, "timeout"), 0.01) == "timeout"
    lv = _levels({0: 0.01, 1: 0.01}, {0: 0.06, 1: 0.02}, {0: (None, "diverged"), 1: 0.2})
    assert failure_counts(lv) == [(0, 2), (1, 2), (2, 2)]


def test_format_level():
    from ablations.matrix.model import StressAxis

    ax = StressAxis("pose_rot_deg", "stress.pose_rot_deg", (0.0, 0.5, 2.0))
    assert [format_level(ax, i) for i in range(4)] == ["0", "0.5", "2", "holds"]


# ---- a stub store, end to end --------------------------------------------------------------


class StressStub(StubTrainer):
    """The stub, with a scene `stress.views` and `stress.pose_rot_deg`: chamfer grows as views
    go and pose noise comes; variant B (analytic) breaks at 2° and diverges at 4° and at 4
    views."""

    def validate_scene(self, scene: str, overrides: dict[str, Any]) -> None:
        rest = {k: v for k, v in overrides.items() if not k.startswith("stress.")}
        super().validate_scene(scene, rest)
        for k, v in overrides.items():
            if k == "stress.views" and v < 2:
                raise ValueError("stress.views: expected at least 2")

    def scene_value(self, scene: str, overrides: dict[str, Any], key: str) -> Any:
        return {"stress.views": 16, "stress.pose_rot_deg": 0.0}[key]

    def run(self, spec: RunSpec, out_dir: Path) -> RunOutcome:
        views = spec.scene_overrides.get("stress.views", 16)
        rot = spec.scene_overrides.get("stress.pose_rot_deg", 0.0)
        b = spec.variant == "B"
        if b and (rot >= 4 or views <= 4):
            return RunOutcome("diverged", "loss is NaN", log=None)
        out = super().run(spec, out_dir)
        grow = (16 / views) ** 0.4 * (1 + (3.0 if b else 0.3) * rot / 2)
        m = {**out.metrics, "chamfer": out.metrics["chamfer"] * grow}
        return RunOutcome(out.status, out.reason, m, mesh=out.mesh, log=out.log)


STUB_MATRIX = """\
name: stub-stress
variants:
  - {id: A, overrides: {}}
  - {id: B, overrides: {grad.mode: analytic}}
scenes: [{name: sphere}]
seeds: [0, 1]
metrics: [chamfer, f1, psnr]
stress:
  views: [16, 8, 4]
  pose_rot_deg: [0.0, 2.0, 4.0]
"""


@pytest.fixture(scope="module")
def stub_report(tmp_path_factory):
    root = tmp_path_factory.mktemp("stress")
    path = root / "m.yaml"
    path.write_text(STUB_MATRIX)
    s = run_matrix(path, root / "out", trainer=StressStub(), progress=False)
    return s, root / "out"


def test_the_stub_matrix_runs_every_level(stub_report):
    s, out = stub_report
    assert s.ran == len(s.plan) == 2 * 2 * (1 + 2 + 2)  # variants × seeds × (clean + levels)
    assert s.counts == {"ok": 16, "diverged": 4}


def test_the_report_puts_where_it_breaks_first(stub_report):
    _, out = stub_report
    text = (out / "index.md").read_text()
    assert "Where it breaks" in text.split("##")[1]
    assert "Where F1 halves" in text.split("##")[2]
    table = text.split("Where it breaks")[1].split("\n\n")[2]
    rows = {line.split("|")[1].strip(): line for line in table.splitlines()[2:]}
    # A: chamfer × 1.32 at 8 views, × 1.74 at 4: holds; pose × 1.3 then × 1.6: holds
    # B: × 4 at 2° (breaks), diverged at 4°
    assert "holds to 4" in rows["A"].split("|")[2] and "holds to 4" in rows["A"].split("|")[3]
    assert rows["B"].split("|")[3].strip() == "2"
    assert rows["B"].split("|")[2].strip() == "4"
    assert (out / "tables" / "stress.csv").is_file() and (out / "index.html").is_file()
    # pictures at the breaking level: B's surface at 2°, and why there is none at 4 views
    assert (out / "pictures" / "stress").is_dir()
    assert "![B on sphere, pose_rot_deg = 2 (breaks there)" in text
    assert (
        "B on sphere, views = 4: no surface to show, 2 of 2 runs failed (diverged: loss is NaN)"
        in text
    )


def test_the_report_gives_failure_rates_per_level(stub_report):
    import pandas as pd

    _, out = stub_report
    df = pd.read_csv(out / "tables" / "stress.csv")
    b4 = df[(df.variant == "B") & (df.stress_axis == "pose_rot_deg") & (df.level_index == 2)]
    assert sorted(b4.seed) == [0, 1] and set(b4.status) == {"diverged"}
    assert set(b4.failure) == {"diverged"}
    a = df[df.variant == "A"]
    assert a.failure.isna().all()  # A never fails
    text = (out / "index.md").read_text().split("Failure rate")[1]
    assert "| B | 0/2 | 0/2 | 2/2 |" in text


# ---- hold bars (tests/thresholds/stress.yaml's kind) ----------------------------------------

HOLDS = """\
matrix: stub-stress
holds:
  - {variant: A, scene: sphere, axis: views, to: 4}
  - {variant: B, axis: pose_rot_deg, to: 2.0}
  - {variant: A, axis: pose_rot_deg, to: 4.0, note: A holds to the end}
"""


def _check(stub_report, text: str, tmp_path: Path):
    s0, out = stub_report
    bars = tmp_path / "holds.yaml"
    bars.write_text(text)
    return run_matrix(
        s0.matrix_path,
        out,
        trainer=StressStub(),
        progress=False,
        report_only=True,
        report=False,
        check=bars,
    )


def test_hold_bars_pass_and_fail_by_the_breaking_rule(stub_report, tmp_path):
    s = _check(stub_report, HOLDS, tmp_path)
    got = {(b.where, b.subject): (b.verdict, b.reason) for b in s.bars}
    assert got == {
        ("holds[0]", "A"): ("pass", ""),
        ("holds[1]", "B"): ("fail", "breaks at 2"),
        ("holds[2]", "A"): ("pass", ""),
    }
    assert s.exit_code == 1
    text = (s.check_report).read_text()
    assert "| FAIL | B on sphere holds pose_rot_deg to 2 or beyond | 0 |" in text


@pytest.mark.parametrize(
    "bad, says",
    [
        ("holds:\n  - {variant: A, axis: view, to: 4}\n", "unknown stress axis 'view'"),
        ("holds:\n  - {variant: A, axis: views, to: 5}\n", "is not a stressed level of views"),
        ("holds:\n  - {variant: Z, axis: views, to: 4}\n", "unknown variant 'Z'"),
        ("holds:\n  - {variant: A, axis: views, upto: 4}\n", "unknown key 'upto'"),
    ],
)
def test_a_bad_hold_bar_is_a_file_error(stub_report, tmp_path, bad, says):
    from ablations.gates.check import CheckFileError

    with pytest.raises(CheckFileError, match=says):
        _check(stub_report, bad, tmp_path)


def test_proposed_holds_bars_read_back_and_pass(stub_report, tmp_path):
    s0, out = stub_report
    path = tmp_path / "proposed.yaml"
    run_matrix(s0.matrix_path, out, trainer=StressStub(), progress=False, report_only=True,
               report=False, propose=path)  # fmt: skip
    text = path.read_text()
    # A holds both axes to the end; B holds views to 8 (it diverges at 4) and nothing of pose
    # (it breaks at the first stressed level, 2)
    assert '{variant: "A", scene: "sphere", axis: "views", to: 4}' in text
    assert '{variant: "A", scene: "sphere", axis: "pose_rot_deg", to: 4.0}' in text
    assert '{variant: "B", scene: "sphere", axis: "views", to: 8}' in text
    assert "no bar: some resample breaks at the first stressed level" in text
    s = _check(stub_report, text, tmp_path)
    assert {b.verdict for b in s.bars} == {"pass"} and len(s.bars) == 3
