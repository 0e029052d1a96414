"""Matrix files: expansion, narrowing, run ids, and validation errors that name the YAML path."""

from __future__ import annotations

from pathlib import Path

import pytest
from test_ablations_stub import StubTrainer

from ablations.cli import main
from ablations.matrix.model import MatrixError, bundled_matrices, resolve_matrix_path
from ablations.matrix.plan import build_plan
from recon.config import VARIANTS, make_config

MATRIX = """\
name: tiny
description: three variants on two scenes
base: {train.steps: 50}
variants:
  - {id: NG+P, label: full, overrides: {}}
  - {id: NG, overrides: {schedule.progressive: false}}
  - {id: AG, overrides: {grad.mode: analytic, schedule.progressive: false}}
reference: NG+P
scenes:
  - sphere
  - {name: bowl, overrides: {image.width: 32}}
seeds: [0, 1]
metrics: [chamfer, f1]
"""
STUB = "test_ablations_stub:StubTrainer"


def write(tmp_path: Path, text: str, name: str = "m.yaml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def test_expansion_is_variants_times_scenes_times_seeds(tmp_path):
    plan = build_plan(write(tmp_path, MATRIX), StubTrainer())
    assert len(plan.runs) == 3 * 2 * 2 == len(plan.selected)
    assert len({r.run_id for r in plan.runs}) == 12
    assert [r.variant for r in plan.runs[:6]] == ["NG+P", "NG+P", "NG", "NG", "AG", "AG"]
    assert {r.scene for r in plan.runs[:6]} == {"sphere"}  # scene-major order
    assert plan.runs[0].overrides == {"train.steps": 50}
    assert plan.runs[0].config["train"]["steps"] == 50 and plan.runs[1].config["seed"] == 1


@pytest.mark.parametrize(
    ("kwargs", "count"),
    [
        ({"only": ["AG"]}, 4),
        ({"only": ["AG", "NG"]}, 8),
        ({"scenes": ["bowl"]}, 6),
        ({"seeds": [1]}, 6),
        ({"only": ["NG+P"], "scenes": ["sphere"], "seeds": [0]}, 1),
    ],
)
def test_narrowing_selects_a_subset_but_keeps_the_whole_matrix(tmp_path, kwargs, count):
    plan = build_plan(write(tmp_path, MATRIX), StubTrainer(), **kwargs)
    assert len(plan.selected) == count
    assert len(plan.runs) == 12


def test_run_ids_are_stable_and_depend_on_config_scene_and_seed(tmp_path):
    a = build_plan(write(tmp_path, MATRIX), StubTrainer())
    b = build_plan(write(tmp_path, MATRIX), StubTrainer())
    assert [r.run_id for r in a.runs] == [r.run_id for r in b.runs]
    c = build_plan(write(tmp_path, MATRIX), StubTrainer(), sets=["train.steps=51"])
    assert not {r.run_id for r in a.runs} & {r.run_id for r in c.runs}
    assert c.runs[0].overrides == {"train.steps": "51"}
    assert c.runs[0].config["train"]["steps"] == 51


def test_scene_keys_and_labels(tmp_path):
    plan = build_plan(write(tmp_path, MATRIX), StubTrainer())
    sphere, bowl = plan.matrix.scenes
    assert sphere.key == "sphere" and sphere.label == "sphere"
    assert bowl.key.startswith("bowl-") and len(bowl.key) == len("bowl-") + 8
    assert bowl.label == "bowl" and bowl.overrides == {"image.width": 32}


def test_nested_overrides_flatten_to_dotted_keys(tmp_path):
    text = MATRIX.replace("{schedule.progressive: false}", "{schedule: {progressive: false}}")
    plan = build_plan(write(tmp_path, text), StubTrainer())
    assert plan.matrix.variant("NG").overrides == {"schedule.progressive": False}


def test_defaults_for_reference_tables_and_charts(tmp_path):
    plan = build_plan(write(tmp_path, MATRIX.replace("reference: NG+P\n", "")), StubTrainer())
    m = plan.matrix
    assert m.reference == "NG+P"
    assert [(t.name, t.kind, t.delta) for t in m.tables] == [
        ("main", "metrics", ("chamfer",)),
        ("cost", "cost", ()),
    ]
    assert m.charts.metric == "chamfer" and m.charts.plots == ("time", "params", "seeds", "curves")
    assert m.timeout_s is None and m.pictures.size == 256


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        ("variants:", "variant:", "variant: unknown key 'variant'. Did you mean 'variants'?"),
        (
            "{grad.mode: analytic,",
            "{grad.moed: analytic,",
            "variants[2].overrides: unknown config key 'grad.moed'. Did you mean 'grad.mode'",
        ),
        ("  - sphere", "  - sphre", "scenes[0]: unknown scene 'sphre'. Did you mean 'sphere'?"),
        (
            "{image.width: 32}",
            "{image.widht: 32}",
            "scenes[1].overrides: unknown config key 'image.widht'. Did you mean 'image.width'",
        ),
        (
            "[chamfer, f1]",
            "[chamfer, f11]",
            "metrics[1]: unknown metric 'f11'. Did you mean 'f1'?",
        ),
        ("{id: NG,", "{id: NG+P,", "variants[1].id: duplicate id 'NG+P' (also variants[0])"),
        ("reference: NG+P", "reference: NGP", "reference: no variant has the id 'NGP'."),
        (
            "{train.steps: 50}",
            "{train.steps: fifty}",
            "base: train.steps: expected an integer, got 'fifty'",
        ),
        ("{train.steps: 50}", "{seed: 3}", "base: 'seed' comes from the matrix's `seeds` list"),
        (
            "{schedule.progressive: false}}",
            "{}}",
            "variants[1]: 'NG' resolves to the same config as 'NG+P'",
        ),
        ("seeds: [0, 1]", "seeds: [0, zero]", "seeds: expected a non-empty list of integers"),
        ("seeds: [0, 1]", "seeds: [1, 1]", "seeds: duplicate seeds in [1, 1]"),
        ("seeds: [0, 1]\n", "", "seeds: missing (required)"),
        ("name: tiny", "name: my matrix", "name: 'my matrix' must be a word"),
        ("metrics:", "timeout_s: -1\nmetrics:", "timeout_s: expected a positive number"),
        (
            "metrics: [chamfer, f1]",
            "metrics: [chamfer, f1]\ntables: [{name: t, metrics: [f1], delta: [psnr]}]",
            "tables[0].delta: ['psnr']: expected a list of this table's metrics ('f1',)",
        ),
        (
            "metrics: [chamfer, f1]",
            "metrics: [chamfer, f1]\ncharts: {plots: [time, pie]}",
            "charts.plots[1]: unknown plot 'pie'",
        ),
        ("base: {train.steps: 50}", "base: [1, 2]", "base: expected a mapping, got list"),
        ("name: tiny", "name: [tiny", "not valid YAML"),
    ],
)
def test_validation_errors_name_the_yaml_path_and_file(tmp_path, old, new, message):
    assert old in MATRIX
    path = write(tmp_path, MATRIX.replace(old, new), "bad.yaml")
    with pytest.raises(MatrixError) as info:
        build_plan(path, StubTrainer())
    text = str(info.value)
    assert message in text
    assert all(line.startswith(f"{path}: ") for line in text.splitlines())


def test_every_problem_is_reported_at_once(tmp_path):
    text = MATRIX.replace("grad.mode:", "grad.moed:").replace("- sphere", "- sphre")
    with pytest.raises(MatrixError) as info:
        build_plan(write(tmp_path, text), StubTrainer())
    assert len(info.value.problems) == 2


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"only": ["XG"]}, "--only: no variant 'XG' in the matrix."),
        ({"scenes": ["bowls"]}, "--scenes: no scene 'bowls' in the matrix. Did you mean 'bowl'"),
        ({"seeds": [7]}, "--seeds: 7 is not in the matrix's seeds [0, 1]"),
        ({"sets": ["grad.mdoe=analytic"]}, "--set: unknown config key 'grad.mdoe'"),
        ({"sets": ["seed=1"]}, "--set: 'seed' comes from the matrix's `seeds`"),
        ({"sets": ["grad.mode"]}, "--set: override 'grad.mode' needs the form key=value"),
        ({"sets": ["grad.mode=analytic"]}, "'AG' resolves to the same config as 'NG' after --set"),
    ],
)
def test_bad_options_are_errors(tmp_path, kwargs, message):
    with pytest.raises(MatrixError, match=None) as info:
        build_plan(write(tmp_path, MATRIX), StubTrainer(), **kwargs)
    assert message in str(info.value)


def test_bundled_matrices_resolve_by_bare_name():
    assert bundled_matrices() == [
        "airborne",
        "budget",
        "capacity",
        "dtu",
        "paper",
        "quick",
        "smoke",
        "stress",
    ]
    assert resolve_matrix_path("paper") == resolve_matrix_path("paper.yaml")
    assert resolve_matrix_path("paper").parent.name == "matrices"
    with pytest.raises(
        MatrixError,
        match="bundled matrices: airborne, budget, capacity, dtu, paper, quick, smoke, stress",
    ):
        resolve_matrix_path("papr")


def test_paper_matrix_has_the_pinned_variants():
    plan = build_plan("paper", StubTrainer())
    m = plan.matrix
    core = [v for v in m.variants if v.method is None]
    assert {v.id: v.overrides for v in core} == {
        "NG+P": {},
        "NG": {"schedule.progressive": False},
        "AG+P": {"grad.mode": "analytic"},
        "AG": {"grad.mode": "analytic", "schedule.progressive": False},
        "NG+P-curv": {"loss.curvature_weight": 0},
        "NG+P-warmup": {"schedule.curvature_warmup": 0},
        "MS": {"prior.enabled": True, "sampling.mode": "proposal"},
        "MS-frozen": {
            "prior.enabled": True, "sampling.mode": "proposal", "prior.freeze_proposal": True,
        },
        "MS-nocc": {"prior.enabled": True, "sampling.mode": "proposal", "prior.nocc_weight": 0},
    }  # fmt: skip
    # the file's overrides are recon's VARIANTS (the pinned meanings of docs/design.md, "Variants")
    for v in core:
        assert make_config(v.overrides) == make_config(VARIANTS[v.id]), v.id
    # and two classical baselines as commands (docs/methods.md)
    methods = {v.id: v.method.run for v in m.variants if v.method is not None}
    assert set(methods) == {"tsdf-light", "poisson-light"}
    assert all("python -m classical" in run and "--mvs light" in run for run in methods.values())
    assert [s.name for s in m.scenes] == ["csg-object", "thin-rods", "bowl", "textureless-planes"]
    assert m.seeds == (0, 1, 2) and m.reference == "NG+P"
    assert len(plan.runs) == 11 * 4 * 3


@pytest.mark.parametrize(("name", "runs"), [("quick", 8), ("smoke", 2)])
def test_small_bundled_matrices(name, runs):
    from ablations.run.recon_trainer import ReconTrainer

    plan = build_plan(name, ReconTrainer())  # the bundled matrices are recon's
    assert len(plan.runs) == runs
    assert plan.runs[0].overrides["train.steps"] <= 300


def test_cli_bad_matrix_exits_2_with_the_path_and_no_traceback(tmp_path, capsys):
    path = write(tmp_path, MATRIX.replace("grad.mode:", "grad.moed:"), "bad.yaml")
    assert main(["--matrix", str(path), "--trainer", STUB, "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert f"ablate: error: {path}: variants[2].overrides: unknown config key 'grad.moed'" in err
    assert "Traceback" not in err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (
            ["--matrix", "nope"],
            "nope: no such matrix file; bundled matrices: airborne, budget, capacity, dtu, paper, "
            "quick, smoke, stress",
        ),
        (["--matrix", "smoke", "--trainer", "nosuchmodule:X"], "cannot import 'nosuchmodule'"),
        (
            ["--matrix", "smoke", "--trainer", "test_ablations_stub"],
            "expected the form module:attr",
        ),
        (["--matrix", "smoke", "--trainer", "test_ablations_stub:SCENES"], "does not implement"),
        (["--matrix", "smoke", "--trainer", STUB, "--workers", "0"], "at least 1"),
    ],
)
def test_cli_user_errors_exit_2(tmp_path, capsys, args, message):
    assert main([*args, "--out", str(tmp_path / "o"), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


def test_dry_run_prints_the_plan_and_writes_nothing(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["--matrix", str(write(tmp_path, MATRIX)), "--trainer", STUB,
                 "--out", str(out), "--dry-run", "--only", "AG"]) == 0  # fmt: skip
    text = capsys.readouterr().out
    lines = [ln for ln in text.splitlines() if " AG " in ln]
    assert len(lines) == 4 and all("50 steps" in ln for ln in lines)
    assert "4 runs selected, 0 finished, 4 to run" in text
    assert not out.exists()


def test_recon_run_ids_ignore_a_knob_at_its_neutral_value():
    from ablations.run.recon_trainer import ReconTrainer

    trainer = ReconTrainer()
    plain = build_plan("paper", trainer, seeds=[0])
    neutral = build_plan("paper", trainer, seeds=[0], sets=["color.grid_progressive=false"])
    changed = build_plan("paper", trainer, seeds=[0], sets=["color.grid_progressive=true"])
    assert [r.run_id for r in plain.runs] == [r.run_id for r in neutral.runs]

    def core(plan):  # the command variants' ids do not hash the core's config
        return {r.run_id for r in plan.runs if "method" not in r.config}

    assert core(plain) and not core(plain) & core(changed)
    assert plain.runs[0].config["color"]["grid_progressive"] is False  # the stored config is whole


# run ids of the paper matrix as the dataclass configs gave them (the committed report's runs
# are stored under them): one per variant on csg-object, seed 0
# the Neuralangelo runs' ids are those of reports/paper's store; the MegaSurf ones also hash the
# prior's version (version 2), so they differ from that store's version-1 runs on purpose
PINNED_RUN_IDS = {
    "NG+P": "712b3ea569736977", "NG": "f70293e2a3f6eeb0", "AG+P": "1c817723d68f7d50",
    "AG": "27779261c49ca0d1", "NG+P-curv": "52e512886060f446", "NG+P-warmup": "cf8449595f5a161a",
    "MS": "f1890b8ed21eda17", "MS-frozen": "b19cd695a936f008", "MS-nocc": "96ec34c1f746a9c0",
}  # fmt: skip


def test_recon_run_ids_are_the_ones_stores_hold(monkeypatch):
    import kernels
    from ablations.run.recon_trainer import ReconTrainer

    # the runs were made with the sampling defaults of before empty-space skipping, torch's
    # foreach AdamW and the PyTorch hash grid (the compiled one joins the run context)
    old = {"sampling.occupancy": False, "sampling.uniform_samples": 8,
           "sampling.importance_samples": 24, "optim.fused": False}  # fmt: skip
    monkeypatch.setenv("SURFBENCH_KERNELS", "off")
    monkeypatch.setattr(kernels, "_loaded", {})
    monkeypatch.setattr(kernels, "_failed", {})
    plan = build_plan("paper", ReconTrainer(), seeds=[0], sets=old)
    got = {r.variant: r.run_id for r in plan.runs if r.scene_key == "csg-object" and r.seed == 0}
    assert {v: got[v] for v in PINNED_RUN_IDS} == PINNED_RUN_IDS
    quick = build_plan("quick", ReconTrainer(), sets=old)  # a scene with overrides in the id
    assert [r.run_id for r in quick.runs[:2]] == ["2fb4ca9c7bfabda2", "5936e21eb157722f"]


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        ("metrics:", "timeout_s: .inf\nmetrics:", "timeout_s: expected a positive number"),
        ("metrics:", "timeout_s: .nan\nmetrics:", "timeout_s: expected a positive number"),
        ("seeds: [0, 1]", "seeds: [0, -1]", "seeds: expected a non-empty list of integers >= 0"),
        (
            "metrics: [chamfer, f1]",
            "metrics: [chamfer, f1]\npictures: {direction: [1, .nan, 0]}",
            "pictures.direction: expected three numbers, not all zero, got [1, nan, 0]",
        ),
        (
            "metrics: [chamfer, f1]",
            "metrics: [chamfer, f1]\npictures: {size: 8}",
            "pictures.size: expected an integer in [16, 2048], got 8",
        ),
        ("{id: NG,", "{id: NG, colour: red,", "variants[1].colour: unknown key 'colour'."),
    ],
)
def test_non_finite_and_negative_values_are_problems_with_their_path(tmp_path, old, new, message):
    path = write(tmp_path, MATRIX.replace(old, new), "bad.yaml")
    with pytest.raises(MatrixError) as info:
        build_plan(path, StubTrainer())
    assert message in str(info.value)


def test_a_file_with_many_problems_lists_each_once(tmp_path):
    text = MATRIX.replace("name: tiny", "name: my matrix").replace("[0, 1]", "[0, 0]")
    text = text.replace("[chamfer, f1]", "[chamfer, f11]") + "pictures: {size: 8}\nextra: 1\n"
    with pytest.raises(MatrixError) as info:
        build_plan(write(tmp_path, text, "bad.yaml"), StubTrainer())
    assert [p.split(":")[0] for p in info.value.problems] == [
        "name", "seeds", "metrics[1]", "pictures.size", "extra",
    ]  # fmt: skip
