"""A deterministic stub trainer for the ablation-harness tests, and tests of the stub itself.

Other test modules import it (`from test_ablations_stub import StubTrainer`); subprocess tests
select it with `ablate --trainer test_ablations_stub:StubTrainer` and PYTHONPATH=tests. Its
metrics depend only on the variant overrides and the seed:
chamfer = 0.01 · (1 + 0.5·analytic + 0.3·(not progressive) + 0.2·(curvature 0) + 0.1·(warmup 0))
· (1 + 0.05·seed). `stub.fail` raises, `stub.diverge` diverges, `stub.sleep_s` (plus the env var
SURFBENCH_STUB_SLEEP) sleeps, `stub.alloc_mb` holds that much memory during the run;
SURFBENCH_STUB_CALLS names a file that logs "start/done <run id>". Like recon, a run with
`prior.enabled` has the prior's version (STUB_PRIOR_VERSION) in its context (`Trainer.context`).
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import trimesh

from ablations.trainer import RunOutcome, RunSpec, Trainer
from recon.configtools import apply_overrides, knob, to_dict

SCENES = ["sphere", "csg-object", "thin-rods", "bowl", "textureless-planes"]
STUB_PRIOR_VERSION = 1  # what recon.prior.cache.PRIOR_VERSION is to ReconTrainer


@dataclass(frozen=True)
class GradCfg:
    mode: Literal["numerical", "analytic"] = knob("numerical", "gradient mode")
    taps: int = knob(4, "numerical taps")


@dataclass(frozen=True)
class ScheduleCfg:
    progressive: bool = knob(True, "coarse-to-fine levels")
    curvature_warmup: int = knob(500, "curvature warm-up steps")
    start_levels: int = knob(4, "levels active at step 0")
    level_every: int = knob(150, "steps per new level")
    lr_warmup: int = knob(50, "learning-rate warm-up steps")


@dataclass(frozen=True)
class EncodingCfg:
    levels: int = knob(8, "hash levels")
    log2_table_size: int = knob(15, "log2 of the table size")
    finest_resolution: int = knob(256, "finest grid resolution")


@dataclass(frozen=True)
class ColorCfg:
    grid_levels: int = knob(8, "colour grid levels")
    grid_log2_table_size: int = knob(15, "log2 of the colour table size")
    grid_finest_resolution: int = knob(256, "finest colour grid resolution")


@dataclass(frozen=True)
class RenderCfg:
    anneal_end: int = knob(500, "NeuS cosine anneal steps")


@dataclass(frozen=True)
class SdfCfg:
    init_radius: float = knob(0.2, "initial sphere radius")


@dataclass(frozen=True)
class LossCfg:
    curvature_weight: float = knob(5e-4, "curvature loss weight")


@dataclass(frozen=True)
class TrainCfg:
    steps: int = knob(100, "training steps")
    rays_per_batch: int = knob(512, "rays per step")
    log_every: int = knob(25, "log every k steps")


@dataclass(frozen=True)
class SamplingCfg:
    mode: str = knob("grid", "sampler")
    march_steps: int = knob(128, "grid lookups per ray")
    importance_samples: int = knob(24, "importance samples per ray")
    grid_resolution: int = knob(64, "cached SDF grid resolution")


@dataclass(frozen=True)
class PriorCfg:
    enabled: bool = knob(False, "MegaSurf's prior")
    freeze_proposal: bool = knob(False, "frozen proposal in stage 2")
    nocc_weight: float = knob(1.0, "weight of L_nocc")


@dataclass(frozen=True)
class ExtractCfg:
    resolution: int = knob(32, "marching cubes resolution")


@dataclass(frozen=True)
class EvalCfg:
    geometry_points: int = knob(1_000_000, "points per surface for the geometry metrics")
    parts_points: int = knob(200_000, "points per surface for the per-part metrics")


@dataclass(frozen=True)
class BehaviourCfg:
    fail: bool = knob(False, "raise inside run()")
    diverge: bool = knob(False, "return status diverged")
    sleep_s: float = knob(0.0, "sleep inside run()")
    alloc_mb: int = knob(0, "hold this many MB (touched) during run()")
    no_surface: bool = knob(False, "metrics of a run that formed no surface (F1 0, the clamp)")


@dataclass(frozen=True)
class StubConfig:
    seed: int = knob(0, "seed")
    grad: GradCfg = knob(GradCfg(), "gradients")
    schedule: ScheduleCfg = knob(ScheduleCfg(), "schedules")
    encoding: EncodingCfg = knob(EncodingCfg(), "hash encoding")
    color: ColorCfg = knob(ColorCfg(), "colour network")
    render: RenderCfg = knob(RenderCfg(), "volume rendering")
    sdf: SdfCfg = knob(SdfCfg(), "SDF network")
    loss: LossCfg = knob(LossCfg(), "losses")
    train: TrainCfg = knob(TrainCfg(), "training")
    sampling: SamplingCfg = knob(SamplingCfg(), "samples along rays")
    extract: ExtractCfg = knob(ExtractCfg(), "extraction")
    eval: EvalCfg = knob(EvalCfg(), "evaluation")
    prior: PriorCfg = knob(PriorCfg(), "MegaSurf", neutral=PriorCfg())
    stub: BehaviourCfg = knob(BehaviourCfg(), "stub behaviour")


@dataclass(frozen=True)
class ImageCfg:
    width: int = knob(64, "width")
    height: int = knob(64, "height")


@dataclass(frozen=True)
class CameraCfg:
    views: int = knob(16, "views")
    test_views: int = knob(2, "held-out views")


@dataclass(frozen=True)
class GtCfg:
    mesh_resolution: int = knob(512, "GT marching cubes resolution")
    points: int = knob(100000, "GT surface points")


@dataclass(frozen=True)
class SceneCfg:
    seed: int = knob(0, "scene seed")
    image: ImageCfg = knob(ImageCfg(), "image")
    cameras: CameraCfg = knob(CameraCfg(), "cameras")
    gt: GtCfg = knob(GtCfg(), "ground truth")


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
    """Implements ablations.trainer.Trainer without training anything."""

    def known_scenes(self) -> list[str]:
        return list(SCENES)

    def validate_config(self, overrides: dict[str, Any]) -> None:
        apply_overrides(StubConfig(), overrides)

    def validate_scene(self, scene: str, overrides: dict[str, Any]) -> None:
        apply_overrides(SceneCfg(), overrides)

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
        return {"acc": 0.1, "comp": 0.1, "chamfer": 0.1, "f1": 0.0, "normal_consistency": 0.0,
                "psnr": 12.0, "protocol": "synthetic", "protocol_params": {"clamp_dist": 0.1},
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
