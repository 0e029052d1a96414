"""A deterministic stub trainer for the ablation-harness tests, and tests of the stub itself.

Other test modules import it (`from test_ablations_stub import StubTrainer`); subprocess tests
select it with `ablate --trainer test_ablations_stub:StubTrainer` and PYTHONPATH=tests. Its
metrics depend only on the variant overrides and the seed:
chamfer = 0.01 · (1 + 0.5·analytic + 0.3·(not progressive) + 0.2·(curvature 0) + 0.1·(warmup 0))
· (1 + 0.05·seed). `stub.fail` raises, `stub.diverge` diverges, `stub.sleep_s` (plus the env var
SURFBENCH_STUB_SLEEP) sleeps, `stub.alloc_mb` holds that much memory during the run;
SURFBENCH_STUB_CALLS names a file that logs "start/done <run id>". Like recon, a run with
`prior.enabled` has the prior's version (STUB_PRIOR_VERSION) in its context (`Trainer.context`),
and a matrix's dataset entries are taken (`validate_data`: an IDR folder) and ignored by `run`.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path
from typing import Annotated, Any, Literal

import trimesh
from pydantic import Field

from ablations.run.trainer import RunOutcome, RunSpec, Trainer
from schema import Neutral, StrictModel, apply_overrides, to_dict

SCENES = ["sphere", "csg-object", "thin-rods", "bowl", "textureless-planes"]
STUB_PRIOR_VERSION = 1  # what recon.prior.cache.PRIOR_VERSION is to ReconTrainer


class GradCfg(StrictModel):
    mode: Literal["numerical", "analytic"] = Field("numerical", description="gradient mode")
    taps: int = Field(4, description="numerical taps")


class ScheduleCfg(StrictModel):
    progressive: bool = Field(True, description="coarse-to-fine levels")
    curvature_warmup: int = Field(500, description="curvature warm-up steps")
    start_levels: int = Field(4, description="levels active at step 0")
    level_every: int = Field(150, description="steps per new level")
    lr_warmup: int = Field(50, description="learning-rate warm-up steps")


class EncodingCfg(StrictModel):
    levels: int = Field(8, description="hash levels")
    log2_table_size: int = Field(15, description="log2 of the table size")
    finest_resolution: int = Field(256, description="finest grid resolution")


class ColorCfg(StrictModel):
    grid_levels: int = Field(8, description="colour grid levels")
    grid_log2_table_size: int = Field(15, description="log2 of the colour table size")
    grid_finest_resolution: int = Field(256, description="finest colour grid resolution")


class RenderCfg(StrictModel):
    anneal_end: int = Field(500, description="NeuS cosine anneal steps")


class SdfCfg(StrictModel):
    init_radius: float = Field(0.2, description="initial sphere radius")


class LossCfg(StrictModel):
    curvature_weight: float = Field(5e-4, description="curvature loss weight")


class TrainCfg(StrictModel):
    steps: int = Field(100, description="training steps")
    rays_per_batch: int = Field(512, description="rays per step")
    log_every: int = Field(25, description="log every k steps")


class SamplingCfg(StrictModel):
    mode: str = Field("grid", description="sampler")
    march_steps: int = Field(128, description="grid lookups per ray")
    importance_samples: int = Field(24, description="importance samples per ray")
    grid_resolution: int = Field(64, description="cached SDF grid resolution")


class PriorCfg(StrictModel):
    enabled: bool = Field(False, description="MegaSurf's prior")
    freeze_proposal: bool = Field(False, description="frozen proposal in stage 2")
    nocc_weight: float = Field(1.0, description="weight of L_nocc")


class ExtractCfg(StrictModel):
    resolution: int = Field(32, description="marching cubes resolution")


class EvalCfg(StrictModel):
    geometry_points: int = Field(
        1_000_000, description="points per surface for the geometry metrics"
    )
    parts_points: int = Field(200_000, description="points per surface for the per-part metrics")


class BehaviourCfg(StrictModel):
    fail: bool = Field(False, description="raise inside run()")
    diverge: bool = Field(False, description="return status diverged")
    sleep_s: float = Field(0.0, description="sleep inside run()")
    alloc_mb: int = Field(0, description="hold this many MB (touched) during run()")
    no_surface: bool = Field(
        False, description="metrics of a run that formed no surface (F1 0, at the clamp)"
    )


class StubConfig(StrictModel):
    seed: int = Field(0, description="seed")
    grad: GradCfg = Field(GradCfg(), description="gradients")
    schedule: ScheduleCfg = Field(ScheduleCfg(), description="schedules")
    encoding: EncodingCfg = Field(EncodingCfg(), description="hash encoding")
    color: ColorCfg = Field(ColorCfg(), description="colour network")
    render: RenderCfg = Field(RenderCfg(), description="volume rendering")
    sdf: SdfCfg = Field(SdfCfg(), description="SDF network")
    loss: LossCfg = Field(LossCfg(), description="losses")
    train: TrainCfg = Field(TrainCfg(), description="training")
    sampling: SamplingCfg = Field(SamplingCfg(), description="samples along rays")
    extract: ExtractCfg = Field(ExtractCfg(), description="extraction")
    eval: EvalCfg = Field(EvalCfg(), description="evaluation")
    prior: Annotated[PriorCfg, Neutral(PriorCfg())] = Field(PriorCfg(), description="MegaSurf")
    stub: BehaviourCfg = Field(BehaviourCfg(), description="stub behaviour")


class ImageCfg(StrictModel):
    width: int = Field(64, description="width")
    height: int = Field(64, description="height")


class CameraCfg(StrictModel):
    views: int = Field(16, description="views")
    test_views: int = Field(2, description="held-out views")


class GtCfg(StrictModel):
    mesh_resolution: int = Field(512, description="GT marching cubes resolution")
    points: int = Field(100000, description="GT surface points")


class SceneCfg(StrictModel):
    seed: int = Field(0, description="scene seed")
    image: ImageCfg = Field(ImageCfg(), description="image")
    cameras: CameraCfg = Field(CameraCfg(), description="cameras")
    gt: GtCfg = Field(GtCfg(), description="ground truth")


def stub_chamfer(cfg: StubConfig) -> float:
    """The stub's chamfer distance (see the module docstring)."""
    penalty = (
        0.5 * (cfg.grad.mode == "analytic")
        + 0.3 * (not cfg.schedule.progressive)
        + 0.2 * (cfg.loss.curvature_weight == 0)
        + 0.1 * (cfg.schedule.curvature_warmup == 0)
    )
    return 0.01 * (1.0 + penalty) * (1.0 + 0.05 * cfg.seed)


def _log_call(event: str, run_id: str) -> None:
    path = os.environ.get("SURFBENCH_STUB_CALLS")
    if path:
        with open(path, "a") as f:  # one short O_APPEND write per line: safe across processes
            f.write(f"{event} {run_id}\n")


class StubTrainer:
    """Implements ablations.run.trainer.Trainer without training anything."""

    def known_scenes(self) -> list[str]:
        return list(SCENES)

    def validate_config(self, overrides: dict[str, Any]) -> None:
        apply_overrides(StubConfig(), overrides)

    def validate_scene(self, scene: str, overrides: dict[str, Any]) -> None:
        apply_overrides(SceneCfg(), overrides)

    def validate_data(self, data: dict[str, Any]) -> None:
        if not (Path(data["path"]) / "cameras_sphere.npz").is_file():
            raise ValueError(f"{data['path']}: the stub reads IDR folders (cameras_sphere.npz)")

    def resolve(self, overrides: dict[str, Any]) -> dict[str, Any]:
        return to_dict(apply_overrides(StubConfig(), overrides))

    def context(self, resolved: dict[str, Any]) -> dict[str, Any]:
        return {"prior_version": STUB_PRIOR_VERSION} if resolved["prior"]["enabled"] else {}

    def run(self, spec: RunSpec, out_dir: Path) -> RunOutcome:
        cfg = apply_overrides(StubConfig(), {**spec.overrides, "seed": spec.seed})
        _log_call("start", spec.run_id)
        held = bytearray(cfg.stub.alloc_mb * 2**20)
        held[::4096] = b"x" * len(held[::4096])  # touch every page: it counts as resident
        time.sleep(cfg.stub.sleep_s + float(os.environ.get("SURFBENCH_STUB_SLEEP", "0")))
        del held
        if cfg.stub.fail:
            raise RuntimeError(f"stub failure on {spec.variant}")
        if spec.gt_path is not None and not spec.gt_path.exists():
            spec.gt_path.parent.mkdir(parents=True, exist_ok=True)
            tmp = spec.gt_path.with_suffix(f".tmp{os.getpid()}.ply")
            trimesh.creation.icosphere(subdivisions=3, radius=0.5).export(tmp)
            os.replace(tmp, spec.gt_path)
        chamfer = stub_chamfer(cfg)
        _write_log(out_dir / "log.jsonl", cfg.train.steps, chamfer)
        if cfg.stub.diverge:
            _log_call("done", spec.run_id)
            return RunOutcome("diverged", "loss is NaN at step 3", log="log.jsonl")
        mesh = trimesh.creation.icosphere(subdivisions=2, radius=0.5 + chamfer)
        mesh.export(out_dir / "mesh.ply")
        metrics = _metrics(cfg, chamfer)
        (out_dir / "metrics.json").write_text(json.dumps(metrics))
        _log_call("done", spec.run_id)
        return RunOutcome("ok", "", metrics, mesh="mesh.ply", log="log.jsonl")


def _metrics(cfg: StubConfig, chamfer: float) -> dict[str, Any]:
    analytic = cfg.grad.mode == "analytic"
    train_s = 1.0 + 0.5 * analytic
    cost = {
        "train_s": train_s, "extract_s": 0.1, "steps": cfg.train.steps,
        "steps_per_s": cfg.train.steps / train_s, "params": 12345, "device": "cpu",
        "peak_mem_mb": 100.0 + 50.0 * analytic,
    }  # fmt: skip
    if cfg.stub.no_surface:  # every distance beyond the synthetic protocol's clamp
        return {"acc": 0.4, "comp": 0.6, "chamfer": 0.5, "acc_clamped": 0.1, "comp_clamped": 0.1,
                "chamfer_clamped": 0.1, "f1": 0.0, "normal_consistency": 0.0, "psnr": 12.0,
                "protocol": "synthetic", "protocol_params": {"clamp_dist": 0.1},
                "status": "ok", "reason": "", "cost": cost}  # fmt: skip
    return {
        "acc": chamfer * 0.9, "comp": chamfer * 1.1, "chamfer": chamfer, "f1": 1.0 - 10 * chamfer,
        "normal_consistency": 1.0 - 5 * chamfer, "psnr": 30.0 - 100 * chamfer, "ssim": 0.9,
        "tau": 0.01, "protocol": "synthetic", "protocol_params": {"clamp_dist": 0.1},
        "status": "ok", "reason": "", "cost": cost,
        "parts": {"objects[0]:sphere": {"comp": chamfer * 1.1, "acc": chamfer * 0.9,
                                        "f1": 1.0 - 10 * chamfer, "share_comp": 1.0,
                                        "share_acc": 1.0}},
    }  # fmt: skip


def _write_log(path: Path, steps: int, chamfer: float) -> None:
    with path.open("w") as f:
        for k in range(5):
            step = steps * k // 4
            loss = 0.1 / (1 + k) + chamfer
            f.write(json.dumps({"step": step, "losses": {"total": loss}, "psnr": 20 + k}) + "\n")


def test_stub_implements_the_protocol():
    assert isinstance(StubTrainer(), Trainer)


def test_stub_chamfer_depends_on_variant_and_seed():
    base = StubConfig()
    ag = apply_overrides(base, {"grad.mode": "analytic", "schedule.progressive": False})
    assert stub_chamfer(base) == 0.01
    assert abs(stub_chamfer(ag) - 0.018) < 1e-12
    assert abs(stub_chamfer(apply_overrides(base, {"seed": 2})) - 0.011) < 1e-12
