"""The per-part tables (ablations/report/part_tables.py) from known results, against hand-written
Markdown; runs without parts add nothing; the CSV is long format."""

from __future__ import annotations

import pytest

from ablations.matrix.model import parse_matrix
from ablations.report.part_tables import part_blocks, parts_csv
from ablations.report.tables import Result, to_markdown

MATRIX = """\
name: t
variants:
  - {id: A, label: A full}
  - {id: B}
reference: A
scenes: [s1, s2]
seeds: [0, 1]
metrics: [chamfer]
"""


@pytest.fixture
def matrix(tmp_path):
    p = tmp_path / "t.yaml"
    p.write_text(MATRIX)
    return parse_matrix(p)


def r(variant, scene, seed, status, parts):
    return Result(variant, scene, seed, status, {"chamfer": 0.01, "parts": parts}, {})


def p(box, dent):
    return {"box": {"comp": box[0], "f1": box[1]}, "dent": {"comp": dent[0], "f1": dent[1]}}


# s1: A has two seeds (box 0.004, 0.006; dent 0.05, 0.07), B one ok seed and one failure.
# s2 has no per-part figures (imported data): no block.
RESULTS = [
    r("A", "s1", 0, "ok", p((0.004, 0.9), (0.05, 0.1))),
    r("A", "s1", 1, "ok", p((0.006, 0.8), (0.07, 0.2))),
    r("B", "s1", 0, "ok", p((0.003, 0.95), (0.08, 0.0))),
    r("B", "s1", 1, "failed", None),
    r("A", "s2", 0, "ok", None),
    r("B", "s2", 0, "ok", None),
]

# By hand: A box comp 0.005 ± sqrt(2 · 0.001² / 1) = 0.0014, dent 0.06 ± 0.0141; f1 box
# 0.85 ± 0.0707, dent 0.15 ± 0.0707. B: one value each, no ±. Best: comp B box, A dent;
# f1 B box, A dent.
EXPECTED = """\
## Table: parts

note

### s1: completeness per part (mean GT → prediction distance)

| Variant | box ↓ | dent ↓ | fail |
|:---|---:|---:|---:|
| A full | 0.0050 ± 0.0014 | **0.0600 ± 0.0141** | 0/2 |
| B | **0.0030** | 0.0800 | 1/2 |

### s1: F1 at 0.01 per part

| Variant | box ↑ | dent ↑ | fail |
|:---|---:|---:|---:|
| A full | 0.850 ± 0.071 | **0.150 ± 0.071** | 0/2 |
| B | **0.950** | 0.000 | 1/2 |
"""


def test_part_tables_match_the_hand_computed_markdown(matrix):
    blocks = part_blocks(RESULTS, matrix)
    assert [b.scope for b in blocks] == ["s1", "s1"]
    assert to_markdown(blocks, "Table: parts", "note") == EXPECTED


def test_no_parts_no_blocks(matrix):
    assert part_blocks([r("A", "s1", 0, "ok", None)], matrix) == []
    assert part_blocks([], matrix) == []


def test_parts_csv_is_long_format(matrix):
    lines = parts_csv(part_blocks(RESULTS, matrix)).splitlines()
    assert lines[0] == "scope,figure,variant,part,mean,std,n,runs,fails"
    assert len(lines) == 1 + 2 * 2 * 2  # figures x variants x parts
    assert lines[1].startswith("s1,comp,A,box,0.005,") and lines[1].endswith(",2,2,0")
    assert "s1,f1,B,dent,0.0,,1,2,1" in lines
