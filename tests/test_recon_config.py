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
    # the MegaSurf variants differ from MS in exactly one field (docs/design.md, "Variants")
    ms = make_config(VARIANTS["MS"])
    assert ms.prior.enabled and ms.sampling.mode == "proposal"
    assert make_config(VARIANTS["MS-frozen"]) == ms.__class__(
        **{
            **ms.__dict__,
            "prior": ms.prior.__class__(**{**ms.prior.__dict__, "freeze_proposal": True}),
        }
    )
    assert make_config(VARIANTS["MS-nocc"]).prior.nocc_weight == 0.0


# The sampling defaults before empty-space skipping became the default, and torch's foreach
# AdamW before the fused one: the runs of the stores pinned below were made with them.
OLD_SAMPLING = {"sampling.occupancy": False, "sampling.uniform_samples": 8,
                "sampling.importance_samples": 24, "optim.fused": False}  # fmt: skip

# config_hash of these configs (with OLD_SAMPLING) as the dataclass config computed them before
# the config moved to pydantic: the run ids and checkpoints of existing stores depend on them, so
# they must not move
PINNED_HASHES = [
    ({}, (), "2cf93506f3e2645a"),
    ({"color.grid_progressive": False}, (), "2cf93506f3e2645a"),  # a knob at its neutral value
    ({"prior.mvs_method": "light", "prior.mvs_patch": 5}, (), "2cf93506f3e2645a"),
    ({"color.grid_progressive": True}, (), "28973ed7d41c4c8f"),
    (VARIANTS["MS"], (), "871310b9b7a95ca7"),
    ({**VARIANTS["MS"], "prior.mvs_method": "light"}, (), "871310b9b7a95ca7"),
    ({**VARIANTS["MS"], "prior.mvs_patch": 7, "prior.proposal_samples": [32, 16]}, (),
     "cb2af0f3ed57bff4"),
    ({"loss.eikonal_weight": 1, "train.time_limit_s": 30, "optim.grad_clip": 1}, (),
     "37ebf7df04a7abda"),  # ints for floats are stored as floats
    ({"train.steps": "300", "optim.lr_mlp": "1e-3", "grad.mode": "analytic"}, (),
     "08ed30c4f6d132dc"),  # override strings
    ({**VARIANTS["AG"], "seed": 2}, ("sphere", [16, 16], [0, 1, 2]), "4cc2c60c3d8fdb57"),
    ({**VARIANTS["MS-nocc"], "seed": 2}, ("sphere", [16, 16], [0, 1, 2]), "3cf12e253d285076"),
]  # fmt: skip


@pytest.mark.parametrize(("overrides", "extra", "expected"), PINNED_HASHES)
def test_config_hash_is_the_one_runs_were_stored_under(overrides, extra, expected):
    from schema import config_hash

    assert config_hash(make_config({**OLD_SAMPLING, **overrides}), *extra) == expected


def test_the_default_sampling_is_a_new_config():
    from schema import config_hash

    assert config_hash(make_config()) != config_hash(make_config(OLD_SAMPLING))
    # the fused AdamW sums in another order: a new identity; foreach is the neutral value
    assert config_hash(make_config()) != config_hash(make_config({"optim.fused": False}))


@pytest.mark.parametrize(
    ("override", "match"),
    [
        ("optim.lr_mlp=.nan", "optim.lr_mlp must be a finite number, got nan"),
        ("optim.lr_mlp=-1", "optim.lr_mlp must be >= 0, got -1"),
        ("optim.lr_encoding=.inf", "optim.lr_encoding must be a finite number, got inf"),
        ("render.inv_s_lr=-0.1", "render.inv_s_lr must be >= 0"),
        ("prior.lr_proposal=.nan", "prior.lr_proposal must be a finite number"),
        ("loss.eikonal_weight=-0.1", "loss.eikonal_weight must be >= 0, got -0.1"),
        ("loss.curvature_weight=.inf", "loss.curvature_weight must be a finite number"),
        ("prior.nocc_weight=-1", "prior.nocc_weight must be >= 0"),
        ("sdf.init_radius=.inf", "sdf.init_radius must be a finite number, got inf"),
        ("sdf.init_radius=0", "sdf.init_radius must be > 0, got 0"),
        ("prior.epsilon=-0.01", "prior.epsilon must be > 0"),
        ("optim.grad_clip=0", "optim.grad_clip must be > 0, got 0"),
        ("train.time_limit_s=.nan", "train.time_limit_s must be a finite number"),
        ("train.error_sampling=1.5", "train.error_sampling must be in [0, 1], got 1.5"),
        ("train.rays_per_batch=0", "train.rays_per_batch must be >= 1, got 0"),
        ("train.steps=-1", "train.steps must be >= 1, got -1"),
        ("encoding.levels=0", "encoding.levels must be >= 1"),
        ("eval.geometry_points=0", "eval.geometry_points must be >= 1"),
        ("prior.proposal_samples=[64, 1]", r"prior.proposal_samples[1] must be >= 2, got 1"),
        ("prior.proposal_samples=[]", "prior.proposal_samples needs at least 1 item"),
        ("prior.mvs_patch=4", "prior.mvs_patch must be odd"),
        ("prior.mvs_patch=1", "prior.mvs_patch must be >= 3"),
        ("seed=-1", "seed must be >= 0"),
        ("device=gpu", "device: 'gpu' is not one of ['auto', 'cpu', 'cuda']"),
        ("train.steps=true", "train.steps: expected an integer, got True"),
    ],
)
def test_nan_inf_and_negative_values_are_rejected_where_they_make_no_sense(override, match):
    with pytest.raises(ConfigError) as e:
        make_config([override])
    assert match in str(e.value)


def test_cross_field_rules_keep_their_messages():
    with pytest.raises(ConfigError, match="prior.enabled needs sampling.mode=proposal"):
        make_config({"prior.enabled": True})
    with pytest.raises(ConfigError, match=r"^sampling.uniform_samples \+ sampling.importance"):
        make_config({"sampling.uniform_samples": 1, "sampling.importance_samples": 0})
    with pytest.raises(ConfigError, match="^encoding.finest_resolution must be >= encoding.base"):
        make_config({"encoding.finest_resolution": 8})


def test_zero_is_a_valid_learning_rate_and_weight():
    cfg = make_config({"optim.lr_mlp": 0, "loss.curvature_weight": 0})
    assert cfg.optim.lr_mlp == 0.0 and isinstance(cfg.optim.lr_mlp, float)


def test_a_run_of_no_steps_is_refused():
    """0 steps would train nothing and still report an "ok" run with a chamfer."""
    with pytest.raises(ConfigError, match="train.steps"):
        make_config({"train.steps": 0})


@pytest.mark.parametrize(
    "key", ["encoding.log2_table_size", "color.grid_log2_table_size", "prior.proposal_log2_table"]
)
def test_the_table_sizes_the_schema_takes_are_the_hash_grids(key):
    """The schema's range is the component's (recon.levels.LARGEST_LOG2_TABLE), so a size the
    config accepts never fails later inside HashGrid."""
    from recon.encoding import HashGrid
    from recon.levels import LARGEST_LOG2_TABLE

    make_config({key: LARGEST_LOG2_TABLE})
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        make_config({key: LARGEST_LOG2_TABLE + 1})
    with pytest.raises(ValueError, match="log2_table_size"):
        HashGrid(2, 2, LARGEST_LOG2_TABLE + 1, 4, 8)
