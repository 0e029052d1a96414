"""Tables from a tiny set of known results, checked against hand-written Markdown; stats, Δ,
bold, failure counts, LaTeX, CSV, and the chart helpers (Pareto front, log reading)."""

from __future__ import annotations

import json
import math

import pytest

from ablations.matrix.model import TableSpec, parse_matrix
from ablations.report.charts import pareto_front, read_curve
from ablations.report.tables import (
    Result,
    build_blocks,
    mean_std,
    metric_value,
    to_csv,
    to_latex,
    to_markdown,
)

MATRIX = """\
name: t
variants:
  - {id: A, label: A full}
  - {id: B}
reference: A
scenes: [s1, s2]
seeds: [0, 1, 2]
metrics: [chamfer, f1]
"""


def r(variant, scene, seed, status, chamfer=None, f1=None):
    metrics = {} if chamfer is None else {"chamfer": chamfer, "f1": f1}
    return Result(variant, scene, seed, status, metrics, {"train_s": 1.0})


# s1: A = (0.0100, 0.90), (0.0120, 0.80); B = (0.0090, 0.95) and one failure.
# s2: A = (0.0200, 0.70), (0.0220, 0.72); B = two failures. Seed 2 never ran anywhere.
RESULTS = [
    r("A", "s1", 0, "ok", 0.0100, 0.90),
    r("A", "s1", 1, "ok", 0.0120, 0.80),
    r("A", "s1", 2, None),
    r("B", "s1", 0, "ok", 0.0090, 0.95),
    r("B", "s1", 1, "failed"),
    r("B", "s1", 2, None),
    r("A", "s2", 0, "ok", 0.0200, 0.70),
    r("A", "s2", 1, "ok", 0.0220, 0.72),
    r("A", "s2", 2, None),
    r("B", "s2", 0, "diverged", math.nan, math.nan),
    r("B", "s2", 1, "timeout"),
    r("B", "s2", 2, None),
]

# By hand: s1 A chamfer mean 0.011, std sqrt((0.001² + 0.001²) / 1) = 0.0014142; f1 0.85 ±
# 0.0707. B 0.009 (one value: no ±), Δ = (0.009 − 0.011) / 0.011 = −18.18 %. s2 A 0.021 ±
# 0.0014142, f1 0.71 ± 0.0141. All scenes: A (0.011 + 0.021) / 2 = 0.016 ± (0.0014 + 0.0014) / 2;
# f1 (0.85 + 0.71) / 2 = 0.78 ± (0.0707 + 0.0141) / 2 = 0.0424. B has no s2 value: no average.
EXPECTED_MD = """\
## Table: main

note

### All scenes (mean over 2 scenes)

| Variant | Chamfer ↓ | F1 ↑ | Δ Chamfer | fail |
|:---|---:|---:|---:|---:|
| A full | **0.0160 ± 0.0014** | **0.780 ± 0.042** | ref | 0/4 |
| B | — | — | — | 3/4 |

### s1

| Variant | Chamfer ↓ | F1 ↑ | Δ Chamfer | fail |
|:---|---:|---:|---:|---:|
| A full | 0.0110 ± 0.0014 | 0.850 ± 0.071 | ref | 0/2 |
| B | **0.0090** | **0.950** | -18.2% | 1/2 |

### s2

| Variant | Chamfer ↓ | F1 ↑ | Δ Chamfer | fail |
|:---|---:|---:|---:|---:|
| A full | **0.0210 ± 0.0014** | **0.710 ± 0.014** | ref | 0/2 |
| B | — | — | — | 2/2 |
"""


@pytest.fixture()
def matrix(tmp_path):
    p = tmp_path / "t.yaml"
    p.write_text(MATRIX)
    return parse_matrix(p)


def test_markdown_matches_the_hand_computed_table(matrix):
    blocks = build_blocks(RESULTS, matrix, matrix.tables[0])
    assert to_markdown(blocks, "Table: main", "note") == EXPECTED_MD


def test_cells_carry_the_numbers(matrix):
    blocks = build_blocks(RESULTS, matrix, matrix.tables[0])
    a = blocks[0].rows[0].stats[0]
    assert a.mean == pytest.approx(0.016) and a.std == pytest.approx(math.sqrt(2) * 0.001)
    assert a.n == 4
    assert blocks[1].rows[1].deltas[0] == pytest.approx(-200 / 11)


def test_ties_are_all_bold_and_direction_matters(matrix):
    res = [r("A", "s1", 0, "ok", 0.01000, 0.5), r("B", "s1", 0, "ok", 0.01001, 0.5)]
    spec = TableSpec("t", "metrics", ("chamfer", "f1"), ())
    (block,) = build_blocks(res, matrix, spec)
    assert block.best == (frozenset({0, 1}), frozenset({0, 1}))  # equal as displayed (.4f)
    res = [r("A", "s1", 0, "ok", 0.02, 0.4), r("B", "s1", 0, "ok", 0.01, 0.6)]
    (block,) = build_blocks(res, matrix, spec)
    assert block.best == (frozenset({1}), frozenset({1}))


def test_no_results_give_an_empty_table(matrix):
    assert build_blocks([], matrix, matrix.tables[0]) == []
    assert to_csv([]) == ""


def test_latex_escapes_and_bolds(matrix):
    blocks = build_blocks(RESULTS, matrix, matrix.tables[0])
    tex = to_latex(blocks, "t: main")
    assert r"B & \textbf{0.0090} & \textbf{0.950} & -18.2\% & 1/2 \\" in tex
    assert r"Variant & Chamfer $\downarrow$ & F1 $\uparrow$ & $\Delta$ Chamfer & fail \\" in tex
    assert r"A full & 0.0110 $\pm$ 0.0014 & 0.850 $\pm$ 0.071 & ref & 0/2 \\" in tex
    assert tex.count(r"\begin{tabular}") == 3 and "—" not in tex


def test_csv_is_long_format_with_full_precision(matrix):
    lines = to_csv(build_blocks(RESULTS, matrix, matrix.tables[0])).splitlines()
    assert lines[0] == (
        "scope,variant,label,runs,fails,chamfer_mean,chamfer_std,chamfer_n,"
        "f1_mean,f1_std,f1_n,delta_chamfer_pct"
    )
    assert len(lines) == 1 + 3 * 2
    s1_b = lines[4].split(",")
    assert s1_b[:6] == ["s1", "B", "B", "2", "1", "0.009"] and s1_b[6] == ""
    assert float(s1_b[-1]) == pytest.approx(-200 / 11)


def test_cost_values_come_from_the_cost_json():
    res = Result("A", "s", 0, "ok", {"chamfer": 0.1, "psnr": math.inf}, {"train_s": 12})
    assert metric_value(res, "train_s") == 12.0
    assert metric_value(res, "chamfer") == 0.1
    assert metric_value(res, "psnr") is None  # not finite
    assert metric_value(res, "f1") is None


def test_prior_cost_is_blank_for_runs_without_a_prior(matrix):
    spec = TableSpec("cost", "cost", ("train_s", "prior_s"), ())
    results = [
        Result("A", "s1", 0, "ok", {"chamfer": 0.1}, {"train_s": 10.0}),
        Result("B", "s1", 0, "ok", {"chamfer": 0.1}, {"train_s": 12.0, "prior_s": 150.0}),
    ]
    md = to_markdown(build_blocks(results, matrix, spec), "Table: cost", "")
    row_a = next(ln for ln in md.splitlines() if ln.startswith("| A full"))
    row_b = next(ln for ln in md.splitlines() if ln.startswith("| B"))
    assert "150.0" in row_b and "150.0" not in row_a and "—" in row_a


@pytest.mark.parametrize(
    ("values", "mean", "std", "n"),
    [([], None, None, 0), ([2.0], 2.0, None, 1), ([1.0, 3.0], 2.0, math.sqrt(2), 2)],
)
def test_mean_std(values, mean, std, n):
    s = mean_std(values)
    assert (s.mean, s.n) == (mean, n)
    assert s.std == (pytest.approx(std) if std is not None else None)


@pytest.mark.parametrize(
    ("xs", "ys", "front"),
    [
        ([1, 2, 3], [3, 1, 2], [0, 1]),
        ([1, 2, 3], [3, 2, 1], [0, 1, 2]),
        ([1, 1], [2, 2], [0, 1]),  # identical points do not dominate each other
        ([2, 1], [1, 1], [1]),
        ([5], [5], [0]),
        ([], [], []),
    ],
)
def test_pareto_front(xs, ys, front):
    assert pareto_front(xs, ys) == front


def test_read_curve_skips_bad_lines_and_sums_losses(tmp_path):
    p = tmp_path / "log.jsonl"
    lines = [
        json.dumps({"step": 0, "losses": {"rgb": 0.5, "eik": 0.25}, "psnr": 10}),
        "not json",
        json.dumps({"step": 10, "loss": 0.1}),
        json.dumps({"nostep": 1}),
        '{"step": 20, "losses": {"total": 0.05, "rgb": 0.04}, "psnr": 20',  # cut by a kill
    ]
    p.write_text("\n".join(lines))
    c = read_curve(p)
    assert c["step"] == [0.0, 10.0] and c["loss"] == [0.75, 0.1]
    assert c["psnr"][0] == 10.0 and math.isnan(c["psnr"][1])
    assert read_curve(tmp_path / "missing.jsonl") == {"step": [], "loss": [], "psnr": []}
