"""`python -m bench prior_mvs`: its scene overrides and its hypothesis count (the bench itself
takes minutes; its figures are in docs/findings.md)."""

from __future__ import annotations

import numpy as np
import pytest
from test_recon_prior import _plane_dataset

import kernels
from bench import prior_mvs
from recon.prior import patchmatch as pm
from recon.prior.patchmatch import MVSConfig


def test_a_bad_scene_override_exits_2_with_one_line(capsys):
    with pytest.raises(SystemExit) as err:
        prior_mvs.run(["--scene-set", "cameras.bogus=3"])
    assert err.value.code == 2
    out = capsys.readouterr().err.strip().splitlines()
    assert len(out) == 1 and "cameras.bogus" in out[0]


@pytest.mark.skipif(kernels.load("patchmatch") is None, reason="no compiled kernel")
def test_the_count_includes_the_compiled_growth_rounds(monkeypatch):
    """The kernel's rounds are counted (not only plane_cost calls), and they evaluate fewer
    hypotheses than the twin's rounds, which test planarity for every candidate."""
    ds = _plane_dataset()
    points = np.array(
        [[x, y, 0.0] for x in np.linspace(-0.5, 0.5, 5) for y in np.linspace(-0.5, 0.5, 5)]
    )
    _, on_kernel = prior_mvs._build(ds, points, MVSConfig(), [0])
    monkeypatch.setattr(pm, "compiled_grows", lambda *a: False)
    _, on_twin = prior_mvs._build(ds, points, MVSConfig(), [0])
    assert 0.3 * on_twin < on_kernel < on_twin
