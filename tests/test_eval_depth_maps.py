"""eval.depth_maps: confident depth against the exact one, and coverage without it, by hand."""

from __future__ import annotations

import numpy as np
import pytest

from eval.depth_maps import confident_coverage, depth_accuracy

INF, NAN = np.inf, np.nan
# one view of 2 x 3 pixels; inf: the pixel sees no surface
EXACT = np.array([[[1.0, 2.0, INF], [4.0, INF, 6.0]]])
DEPTH = np.array([[[1.005, 2.5, 3.0], [4.0, 9.0, NAN]]])
CONFIDENT = np.array([[[True, True, True], [True, False, False]]])
LABELS = np.array([[[0, 1, -1], [0, -1, 2]]])  # -1: no surface, no part


def test_depth_accuracy_by_hand():
    out = depth_accuracy(DEPTH, CONFIDENT, EXACT, np.isfinite(EXACT), taus=(0.01, 1.0))
    # foreground: 4 pixels, 3 of them confident, with errors 0.005, 0.5 and 0
    assert out["coverage"] == 0.75
    assert out["outside_foreground"] == 1  # (0, 2): confident where no surface is
    assert out["abs_err_median"] == pytest.approx(0.005)
    assert out["abs_err_mean"] == pytest.approx(0.505 / 3)
    assert out["within_0.01"] == pytest.approx(2 / 3) and out["within_1"] == 1.0
    assert "parts" not in out


def test_depth_accuracy_per_part_by_hand():
    fg = np.isfinite(EXACT)
    out = depth_accuracy(DEPTH, CONFIDENT, EXACT, fg, (0.01,), LABELS, ("a", "b", "c", "d"))
    parts = out["parts"]
    assert list(parts) == ["a", "b", "c"]  # d has no pixel
    assert parts["a"] == pytest.approx(
        {"pixels": 2, "coverage": 1.0, "abs_err_median": 0.0025, "within_0.01": 1.0}
    )
    assert parts["b"] == pytest.approx(
        {"pixels": 1, "coverage": 1.0, "abs_err_median": 0.5, "within_0.01": 0.0}
    )
    # c's one pixel is not confident: no error to speak of
    assert parts["c"] == {"pixels": 1, "coverage": 0.0, "abs_err_median": None, "within_0.01": None}


def test_nothing_confident_gives_none_errors_and_zero_coverage():
    none = np.zeros_like(CONFIDENT)
    out = depth_accuracy(DEPTH, none, EXACT, np.isfinite(EXACT), taus=(0.01,))
    assert out == {
        "coverage": 0.0,
        "outside_foreground": 0,
        "abs_err_median": None,
        "abs_err_mean": None,
        "within_0.01": None,
    }


def test_confident_coverage_by_hand():
    masks = np.array([[[True, False, False], [True, True, False]]])
    # 4 of 6 pixels confident; 2 of the 3 mask pixels; (0, 1) and (0, 2) confident off the mask
    out = confident_coverage(CONFIDENT, masks)
    assert out == {"coverage_all": pytest.approx(4 / 6), "coverage_mask": 2 / 3, "outside_mask": 2}
    assert confident_coverage(CONFIDENT) == {"coverage_all": pytest.approx(4 / 6)}
    assert confident_coverage(np.zeros((0, 2, 3), bool)) == {"coverage_all": None}
