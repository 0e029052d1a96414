from __future__ import annotations

import pytest

from recon.config import VARIANTS, Config, make_config
from schema import ConfigError, all_keys, field_help, from_dict, to_dict

PINNED = [
    "seed", "encoding.levels", "encoding.features", "encoding.log2_table_size",
    "encoding.base_resolution", "encoding.finest_resolution", "encoding.impl", "grad.mode",
    "grad.taps", "grad.eps_cells", "schedule.progressive", "schedule.start_levels",
    "schedule.level_every", "schedule.curvature_warmup", "loss.eikonal_weight",
    "loss.curvature_weight", "train.steps", "train.rays_per_batch", "train.time_limit_s",
    "extract.resolution", "extract.largest_component",
]  # fmt: skip


def test_every_field_has_help_and_the_pinned_keys_exist():
    helps = field_help(Config)
    assert [k for k, v in helps.items() if not v.strip()] == []
    assert set(PINNED) <= set(all_keys(Config))


def test_defaults_are_ngp():
    cfg = make_config()
    assert cfg.grad.mode == "numerical" and cfg.grad.taps == 4 and cfg.grad.eps_cells == 1.0
    assert cfg.schedule.progressive and cfg.schedule.curvature_warmup > 0
    assert cfg.loss.curvature_weight > 0 and cfg.render.density == "neus"
    assert cfg.sampling.mode in ("grid", "neus")


def test_overrides_and_round_trip():
    cfg = make_config(["grad.mode=analytic", "train.time_limit_s=30", "grad.taps=6"])
    assert cfg.grad.mode == "analytic" and cfg.train.time_limit_s == 30.0 and cfg.grad.taps == 6
    assert make_config({"train.time_limit_s": None}).train.time_limit_s is None
    assert from_dict(Config, to_dict(cfg)) == cfg


@pytest.mark.parametrize(
    "override, match",
    [
        ("grad.mdoe=analytic", r"unknown config key 'grad\.mdoe'.*grad\.mode"),
        ("schedule.progresive=false", r"schedule\.progressive"),
        ("grad.taps=5", "grad.taps must be 4 or 6"),
        ("train.steps=many", "expected an integer"),
        ("schedule.progressive=maybe", "true or false"),
        ("grad.eps_cells=0", "grad.eps_cells must be > 0"),
        ("encoding.finest_resolution=4", "finest_resolution"),
        ("schedule.level_every=0", "level_every"),
    ],
)
def test_bad_overrides_name_the_key(override, match):
    with pytest.raises(ConfigError, match=match):
        make_config([override])


def test_variants_build():
    assert set(VARIANTS) == {
        "NG+P", "NG", "AG+P", "AG", "NG+P-curv", "NG+P-warmup", "MS", "MS-frozen", "MS-nocc",
    }  # fmt: skip
    assert make_config(VARIANTS["AG"]).grad.mode == "analytic"
    assert not make_config(VARIANTS["AG"]).schedule.progressive
    assert make_config(VARIANTS["NG+P-curv"]).loss.curvature_weight == 0.0
    assert make_config(VARIANTS["NG+P-warmup"]).schedule.curvature_warmup == 0
    # the MegaSurf variants differ from MS in exactly one field (DESIGN.md)
    ms = make_config(VARIANTS["MS"])
    assert ms.prior.enabled and ms.sampling.mode == "proposal"
    assert make_config(VARIANTS["MS-frozen"]) == ms.__class__(
        **{
            **ms.__dict__,
            "prior": ms.prior.__class__(**{**ms.prior.__dict__, "freeze_proposal": True}),
        }
    )
    assert make_config(VARIANTS["MS-nocc"]).prior.nocc_weight == 0.0
