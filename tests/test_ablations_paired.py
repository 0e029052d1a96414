"""The paired-seeds table against hand-computed Markdown: per-seed relative differences, their
mean ± std, seeds better (ties are not), pooling over scenes, and runs that are missing or
not ok."""

from __future__ import annotations

import pytest
from test_ablations_tables import r

from ablations.matrix.model import parse_matrix
from ablations.report.paired import paired_blocks, pairs
from ablations.report.tables import to_markdown

MATRIX = """\
name: t
variants:
  - {id: A, label: A full}
  - {id: B}
  - {id: C}
reference: A
scenes: [s1, s2]
seeds: [0, 1, 2]
metrics: [chamfer, f1]
"""


RESULTS = [
    r("A", "s1", 0, "ok", 0.010, 0.8),
    r("A", "s1", 1, "ok", 0.012, 0.7),
    r("A", "s1", 2, "ok", 0.020, 0.6),
    r("B", "s1", 0, "ok", 0.009, 0.8),
    r("B", "s1", 1, "ok", 0.0126, 0.75),
    r("B", "s1", 2, "ok", 0.018, 0.5),
    r("C", "s1", 0, "ok", 0.011, 0.9),
    r("C", "s1", 1, "failed"),
    r("C", "s1", 2, None),
    r("A", "s2", 0, "ok", 0.020, 0.5),
    r("B", "s2", 0, "ok", 0.013, 0.6),
    r("C", "s2", 0, None),
]

# By hand. s1, B chamfer: −10 %, +5 %, −10 % → mean −5.0, std sqrt((25 + 100 + 25) / 2) = 8.66;
# better on seeds 0 and 2: 2/3. B f1: 0 (a tie, not better), +7.14 %, −16.67 % → mean −3.17,
# std sqrt((3.17² + 10.32² + 13.49²) / 2) = 12.22; 1/3. C (seed 0 only; seed 1 failed):
# chamfer +10.0, 0/1; f1 +12.5, 1/1. s2, B: chamfer −35 %, f1 +20 %. Pooled B chamfer: −10, +5,
# −10, −35 → −12.5 ± sqrt((2.5² + 17.5² + 2.5² + 22.5²) / 3) = 16.58, 3/4; f1: 0, +7.14,
# −16.67, +20 → +2.62 ± 15.29, 2/4.
EXPECTED_MD = """\
## Table: paired

note

### All scenes (pairs of 2 scenes pooled): against A

| Variant | Δ Chamfer (%) ↓ | Chamfer: seeds better ↑ | Δ F1 (%) ↑ | F1: seeds better ↑ | fail |
|:---|---:|---:|---:|---:|---:|
| B | **-12.5 ± 16.6** | **3/4** | +2.6 ± 15.3 | 2/4 | 0/4 |
| C | +10.0 | 0/1 | **+12.5** | **1/1** | 1/2 |

### s1: against A

| Variant | Δ Chamfer (%) ↓ | Chamfer: seeds better ↑ | Δ F1 (%) ↑ | F1: seeds better ↑ | fail |
|:---|---:|---:|---:|---:|---:|
| B | **-5.0 ± 8.7** | **2/3** | -3.2 ± 12.2 | 1/3 | 0/3 |
| C | +10.0 | 0/1 | **+12.5** | **1/1** | 1/2 |

### s2: against A

| Variant | Δ Chamfer (%) ↓ | Chamfer: seeds better ↑ | Δ F1 (%) ↑ | F1: seeds better ↑ | fail |
|:---|---:|---:|---:|---:|---:|
| B | **-35.0** | **1/1** | **+20.0** | **1/1** | 0/1 |
| C | — | — | — | — | 0/0 |
"""


@pytest.fixture()
def matrix(tmp_path):
    p = tmp_path / "t.yaml"
    p.write_text(MATRIX)
    return parse_matrix(p)


def test_markdown_matches_the_hand_computed_table(matrix):
    blocks = paired_blocks(RESULTS, matrix, ["chamfer", "f1"])
    assert to_markdown(blocks, "Table: paired", "note") == EXPECTED_MD


def test_cells_carry_the_numbers(matrix):
    blocks = paired_blocks(RESULTS, matrix, ["chamfer", "f1"])
    delta, better = blocks[1].rows[0].stats[:2]
    assert delta.mean == pytest.approx(-5.0) and delta.std == pytest.approx(75**0.5)
    assert delta.n == 3 and better.mean == pytest.approx(2 / 3) and better.n == 3
    f1 = blocks[0].rows[0].stats[2]
    assert f1.mean == pytest.approx((0 + 50 / 7 - 50 / 3 + 20) / 4)


def test_pairs_keep_only_seeds_where_both_ran_ok(matrix):
    assert pairs(RESULTS, "C", "A", "s1", "chamfer") == [(0, 0.011, 0.010)]
    assert pairs(RESULTS, "C", "A", "s2", "chamfer") == []
    assert pairs(RESULTS, "B", "A", "s1", "psnr") == []  # not recorded: no pairs


def test_a_single_scene_has_no_pooled_block_and_no_metric_no_table(matrix):
    one = [x for x in RESULTS if x.scene_key == "s2"]
    assert [b.scope for b in paired_blocks(one, matrix, ["chamfer"])] == ["s2"]
    assert paired_blocks(RESULTS, matrix, []) == []
