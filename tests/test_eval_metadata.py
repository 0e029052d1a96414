"""One list of metric keys (eval.metadata) and dotted names for nested records."""

from __future__ import annotations

import math

import pytest

from eval import geometry
from eval.metadata import (
    GEOMETRY_KEYS,
    METRICS,
    RECORD_KEYS,
    metric_info,
    metric_value,
)


def test_every_key_list_derives_from_the_metadata():
    from eval.run_figures import GEOMETRY_KEYS as run_keys

    assert geometry.RECORD_KEYS is RECORD_KEYS and run_keys is GEOMETRY_KEYS
    assert RECORD_KEYS[: len(GEOMETRY_KEYS)] == GEOMETRY_KEYS
    assert {"chamfer_clamped", "acc_clamped", "comp_clamped"} <= set(GEOMETRY_KEYS)
    scalar = [k for k in GEOMETRY_KEYS if k not in ("tau", "f1_at")]
    assert all(k in METRICS and f"visible.{k}" in METRICS for k in scalar)
    assert "visible.gt_fraction" in METRICS


def test_clamped_keys_carry_the_clamp_in_their_metadata():
    info = metric_info("chamfer_clamped")
    assert not info.higher_is_better and "clamp_dist" in info.note
    assert "unclamped" in metric_info("chamfer").note
    vis = metric_info("visible.f1")
    assert vis.higher_is_better and vis.label == "F1 (vis)"


def test_metric_value_resolves_dotted_names_and_rejects_non_numbers():
    rec = {"chamfer": 0.02, "f1": True, "acc": math.inf, "visible": {"chamfer": 0.015}}
    assert metric_value(rec, "chamfer") == 0.02
    assert metric_value(rec, "visible.chamfer") == 0.015
    assert metric_value(rec, "visible.acc") is None  # absent
    assert metric_value({"visible": None}, "visible.chamfer") is None  # imported data
    assert metric_value(rec, "f1") is None and metric_value(rec, "acc") is None
    assert metric_value(None, "chamfer") is None
    assert metric_value({"a.b": 1.0}, "a.b") == 1.0  # only nested-record prefixes split


def test_tables_read_dotted_names_through_the_helper():
    from ablations.report.tables import metric_value as table_value

    class Result:
        metrics = {"visible": {"chamfer": 0.01}}
        cost = {"train_s": 3.0}

    assert table_value(Result(), "visible.chamfer") == 0.01
    assert table_value(Result(), "train_s") == 3.0
    with pytest.raises(KeyError, match="unknown metric"):
        metric_info("visible.nope")
