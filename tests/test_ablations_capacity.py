"""The capacity table and chart from hand-made results: which model is the smallest within 5 %
of the best chamfer, the table's text, its CSV, the matrix checks of `kind: capacity`, and the
two-panel params chart; and the bundled capacity matrix itself."""

from __future__ import annotations

import io

import pandas as pd
import pytest
from PIL import Image

from ablations.matrix.model import MatrixError, TableSpec, parse_matrix
from ablations.report.capacity import capacity_blocks, capacity_csv, capacity_entries
from ablations.report.charts import make_charts
from ablations.report.tables import Result, to_markdown

MATRIX = """\
name: cap
variants:
  - {id: a, label: small}
  - {id: b, label: mid}
  - {id: c, label: big}
scenes: [s1, s2]
seeds: [0, 1]
metrics: [chamfer, f1]
tables:
  - {name: capacity, kind: capacity}
"""

PARAMS = {"a": 100, "b": 1000, "c": 10000}
# s1: a 0.022 (10 % worse than b: out), b 0.020 (best), c 0.0206 (3 % worse: in) -> b.
# s2: a 0.0301 (4.51 % worse than c: in), b 0.0291 (1.04 %), c 0.0288 (best) -> a.
CHAMFER = {
    ("s1", "a"): (0.0210, 0.0230), ("s1", "b"): (0.0200, 0.0200), ("s1", "c"): (0.0205, 0.0207),
    ("s2", "a"): (0.0300, 0.0302), ("s2", "b"): (0.0290, 0.0292), ("s2", "c"): (0.0287, 0.0289),
}  # fmt: skip


def _results():
    out = []
    for (scene, v), values in CHAMFER.items():
        for seed, ch in enumerate(values):
            cost = {"params": PARAMS[v], "train_s": 10.0 + seed, "peak_mem_mb": 100.0 * (1 + seed)}
            out.append(Result(v, scene, seed, "ok", {"chamfer": ch, "f1": 0.5}, cost))
    return out


@pytest.fixture
def matrix(tmp_path):
    path = tmp_path / "m.yaml"
    path.write_text(MATRIX)
    return parse_matrix(path)


def test_the_capacity_table_defaults(matrix):
    (spec,) = matrix.tables
    assert spec.kind == "capacity" and spec.within_pct == 5.0 and spec.delta == ()
    assert spec.metrics == ("chamfer", "params", "train_s", "peak_mem_mb")


def test_smallest_within_five_percent_by_hand(matrix):
    spec = matrix.tables[0]
    s1 = capacity_entries(_results(), matrix, spec, "s1")
    assert [e.variant for e in s1] == ["a", "b", "c"]  # fewest parameters first
    assert [e.counts for e in s1] == [False, True, True]
    assert [round(e.worse_pct, 2) for e in s1] == [10.0, 0.0, 3.0]
    s2 = capacity_entries(_results(), matrix, spec, "s2")
    assert [e.counts for e in s2] == [True, True, True]
    assert s2[0].worse_pct == pytest.approx((0.0301 - 0.0288) / 0.0288 * 100)  # 4.51 %


EXPECTED_HEAD = """\
### Per scene: the smallest model within 5 % of the best chamfer

| Variant | Chamfer ↓ | vs best (%) ↓ | Params ↓ | Mem (MB) ↓ | fail |
|:---|---:|---:|---:|---:|---:|
| s1: mid (best: mid) | 0.0200 ± 0.0000 | +0.0 | 1e+03 ± 0 | 150 ± 71 | 0/2 |
| s2: small (best: big) | 0.0301 ± 0.0001 | +4.5 | 100 ± 0 | 150 ± 71 | 0/2 |
"""

EXPECTED_S1 = """\
### s1: every variant, fewest parameters first

| Variant | Chamfer ↓ | vs best (%) ↓ | Params ↓ | Mem (MB) ↓ | fail |
|:---|---:|---:|---:|---:|---:|
| small | 0.0220 ± 0.0014 | +10.0 | **100 ± 0** | **150 ± 71** | 0/2 |
| mid (smallest within 5 %) | **0.0200 ± 0.0000** | **+0.0** | 1e+03 ± 0 | **150 ± 71** | 0/2 |
| big (within 5 %) | 0.0206 ± 0.0001 | +3.0 | 1e+04 ± 0 | **150 ± 71** | 0/2 |
"""


def test_capacity_markdown_by_hand(matrix):
    # chamfer mean ± std by hand: s1 small (0.021, 0.023): 0.022 ± 0.0014; memory (100, 200):
    # 150 ± 70.7; vs best (0.0301 − 0.0288) / 0.0288 = +4.5 %
    spec = TableSpec("capacity", "capacity", ("chamfer", "params", "peak_mem_mb"), ())
    blocks = capacity_blocks(_results(), matrix, spec)
    assert [b.scope for b in blocks] == ["all", "s1", "s2"]
    md = to_markdown(blocks, "Table: capacity", "note")
    assert EXPECTED_HEAD in md and EXPECTED_S1 in md


def test_capacity_csv(matrix):
    df = pd.read_csv(io.StringIO(capacity_csv(_results(), matrix, matrix.tables[0])))
    assert len(df) == 6 and list(df.columns[:6]) == [
        "scope", "variant", "label", "worse_pct", "counts", "smallest",
    ]  # fmt: skip
    chosen = df[df["smallest"]]
    assert list(zip(chosen["scope"], chosen["variant"])) == [("s1", "b"), ("s2", "a")]
    assert df.loc[(df.scope == "s1") & (df.variant == "a"), "chamfer_mean"].item() == (
        pytest.approx(0.022)
    )


def test_runs_that_are_not_ok_or_lack_params_stay_out(matrix):
    rs = [r for r in _results() if not (r.scene_key == "s1" and r.variant == "b")]
    rs.append(Result("b", "s1", 0, "failed", {}, {}))
    rs.append(Result("b", "s1", 1, "ok", {"chamfer": 0.001}, {}))  # no params: not sized
    entries = capacity_entries(rs, matrix, matrix.tables[0], "s1")
    assert [e.variant for e in entries] == ["a", "c"]
    assert entries[0].counts is False and entries[1].worse_pct == 0.0  # c is the best now


@pytest.mark.parametrize(
    ("table", "message"),
    [
        ("{name: t, kind: capacity, metrics: [chamfer, train_s]}", "needs params"),
        ("{name: t, kind: capacity, metrics: [params, chamfer]}", "an accuracy metric"),
        ("{name: t, kind: capacity, delta: [chamfer]}", "no Δ columns"),
        ("{name: t, kind: capacity, within_pct: 0}", "within_pct: 0 must be > 0"),
    ],
)
def test_bad_capacity_tables_are_reported(tmp_path, table, message):
    path = tmp_path / "m.yaml"
    path.write_text(MATRIX.replace("{name: capacity, kind: capacity}", table))
    with pytest.raises(MatrixError, match=message):
        parse_matrix(path)


def test_the_params_chart_has_both_panels(matrix, tmp_path):
    charts = make_charts([(r, None) for r in _results()], matrix, tmp_path)
    params = [c for c in charts if c.kind == "params"]
    assert [c.scene for c in params] == ["s1", "s2"]
    assert "training time" in params[0].caption and "Pareto" in params[0].caption
    with Image.open(tmp_path / f"{params[0].stem}.png") as im:
        assert im.size == (1260, 480)  # two 630 px panels side by side


def test_the_bundled_capacity_matrix():
    from ablations.matrix.model import resolve_matrix_path
    from recon.config import make_config
    from recon.model import SurfaceModel, count_params

    m = parse_matrix(resolve_matrix_path("capacity"))
    assert [s.name for s in m.scenes] == [
        "csg-object", "thin-rods", "bowl", "textureless-planes", "bunny", "city-block",
    ]  # fmt: skip
    assert m.seeds == (0, 1) and m.reference == "default"
    assert m.variant("auto").overrides == {"model.size": "auto"}
    sizes = {
        v.id: count_params(SurfaceModel.from_config(make_config(v.overrides)))
        for v in m.variants
        if v.id != "auto"
    }
    assert sizes["default"] == 870_907 and list(sizes.values()) == sorted(sizes.values())
    assert 80 < sizes["xl"] / sizes["xs"] < 120  # about 100x


def test_the_report_writes_the_capacity_table(matrix, tmp_path):
    from types import SimpleNamespace

    from ablations.report.build import _tables
    from ablations.report.tables import to_html

    page = _tables(SimpleNamespace(matrix=matrix), _results(), tmp_path)[0]  # then time_to
    assert page.files == tuple(f"tables/capacity.{ext}" for ext in ("md", "tex", "csv"))
    md = (tmp_path / "tables" / "capacity.md").read_text()
    assert md.startswith("## Table: capacity") and "| s1: mid (best: mid) |" in md
    assert "smallest within 5 \\%" in (tmp_path / "tables" / "capacity.tex").read_text()
    assert "<strong>0.0200 ± 0.0000</strong>" in to_html(page.blocks[1])
