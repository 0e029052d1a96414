"""`train(cfg, dataset, out_dir)`: the one training loop, then extraction and evaluation.

Writes into out_dir: checkpoint.pt (every k steps and at the end; a killed run resumes from it when
train() is called again with the same config), log.jsonl (one object per log step, and one per
curve point), config.yaml, mesh.ply (world units) and metrics.json (docs/design.md, "Files other
tools rely on"). A non-finite loss or an SDF without a zero crossing in the box ends the run with
status "diverged": train() returns, it never raises for that.
"""

from __future__ import annotations

import json
import logging
import math
import resource
import time
from collections.abc import Callable
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Any, Literal

import numpy as np
import torch
import yaml
from torch import nn
from torch.profiler import record_function
from tqdm import tqdm

import kernels
from data.dataset import Dataset
from eval import run_figures
from recon import capacity, heldout
from recon.checkpoint import load_checkpoint, save_checkpoint
from recon.config import Config
from recon.curve import CurveTracker, curve_point, gt_subsample
from recon.encoding import encoding_impl
from recon.extract import NoSurface, extract_mesh
from recon.fields import Frame
from recon.losses import psnr_from_mse
from recon.model import SurfaceModel, count_params
from recon.objective import Objective, StepLoss
from recon.placement import SDFGrid
from recon.prior import MVSPrior, load_or_build_prior, mvs_config, prior_record
from recon.rays import RayBank, RayBatch
from recon.schedule import StepState, step_state
from schema import config_hash, to_dict

__all__ = ["PriorTransform", "TrainResult", "train", "resolve_device", "make_optimizer", "run_hash"]
__all__ += ["kernel_context", "check_views"]

PriorTransform = Callable[[MVSPrior, Dataset], MVSPrior]
log = logging.getLogger(__name__)


@dataclass(frozen=True)
class TrainResult:
    status: Literal["ok", "diverged", "failed"]
    reason: str
    metrics: dict
    mesh_path: Path | None
    log_path: Path


class Diverged(RuntimeError):
    """Raised inside the loop, caught by train(): the run ends with status 'diverged'."""


def resolve_device(name: str) -> torch.device:
    """'auto' = CUDA when present, else CPU; 'cuda' without CUDA is a user error."""
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name == "cuda" and not torch.cuda.is_available():
        raise ValueError("device=cuda but torch.cuda.is_available() is False; use device=cpu")
    return torch.device(name)


# the layout of checkpoint.pt; a checkpoint of another layout is not resumed from
CHECKPOINT_FORMAT = 2


def kernel_context() -> dict[str, str]:
    """{"kernels": "compiled"} where the compiled kernels run, else {}: they render the synthetic
    scenes and run the hash grid, the softplus and the MLPs, each summing in another order than
    its PyTorch twin, so a run on them is not the run the PyTorch paths make (docs/encoding.md,
    "Run identity"); without them, runs keep the identities they had before the kernels."""
    return {"kernels": "compiled"} if kernels.load("hashgrid") is not None else {}


def check_views(dataset: Dataset) -> None:
    """Raises ValueError (user error) for a dataset with fewer than 2 training views: one view
    fixes no depth, any surface along its rays fits it."""
    n = len(dataset.train_ids)
    if n < 2:
        raise ValueError(
            f"dataset {dataset.name!r} has {n} training view{'s' if n != 1 else ''}: a "
            "reconstruction needs at least 2"
        )


def run_hash(cfg: Config, dataset: Dataset) -> str:
    """The hash a checkpoint is tied to: the resolved config, the dataset's identity, the
    checkpoint layout and whether the compiled kernels run (a run killed on them is not resumed
    without them)."""
    ident = [dataset.name, list(dataset.hw), list(dataset.train_ids)]
    ident += [f"{k}-{v}" for k, v in kernel_context().items()]
    return config_hash(cfg, *ident, f"checkpoint-format-{CHECKPOINT_FORMAT}")


def make_optimizer(model: SurfaceModel, cfg: Config) -> torch.optim.AdamW:
    """AdamW with separate groups (hash tables / MLPs / background / sharpness); each keeps its
    base lr."""
    oc = cfg.optim
    tables = ("sdf_net.encoding.table", "color_net.grid.table")
    named = dict(model.named_parameters())
    table = [p for n, p in named.items() if n in tables]
    bg = list(model.background.parameters())
    props = list(getattr(model.sampler, "networks", nn.ModuleList()).parameters())
    own_group = {id(p) for p in bg + props} | {id(model.log_inv_s)}
    mlps = [p for n, p in named.items() if n not in tables and id(p) not in own_group]
    groups = [
        {"params": table, "lr": oc.lr_encoding, "weight_decay": oc.weight_decay_encoding},
        {"params": mlps, "lr": oc.lr_mlp, "weight_decay": oc.weight_decay},
        {"params": bg, "lr": oc.lr_background, "weight_decay": 0.0},
        {"params": [model.log_inv_s], "lr": cfg.render.inv_s_lr, "weight_decay": 0.0},
    ]
    if props:  # MegaSurf's proposal networks (sampling.mode=proposal)
        groups.append({"params": props, "lr": cfg.prior.lr_proposal, "weight_decay": 0.0})
    for g in groups:
        g["base_lr"] = g["lr"]
    # fused: one kernel over all parameters, 7x faster than foreach on the hash tables' 860k
    # entries (about 3 ms a step on 2 cores; docs/encoding.md, "The step around the kernel")
    impl = {"fused": True} if oc.fused else {"foreach": True}
    return torch.optim.AdamW(groups, betas=(0.9, 0.99), eps=1e-15, **impl)


@dataclass
class _Run:
    """Everything that changes while training (and goes into the checkpoint)."""

    model: SurfaceModel
    opt: torch.optim.AdamW
    gen: torch.Generator
    bank: RayBank
    step: int = 0
    train_s: float = 0.0
    prior_eps: float = 0.0  # MegaSurf's epsilon buffer in the MLP frame
    prior_s: float | None = None  # seconds the MVS prior took to build (None: no prior)
    prior_record: dict[str, Any] | None = None  # metrics.json `prior` (None: no prior)
    hit_frac: float = 1.0  # running share of drawn rays that reach occupied space (occupancy)
    hit_ema: Any = 1.0  # the same on the device (a tensor where rays stay in place), read at syncs
    objective: Objective | None = None
    curve: CurveTracker | None = None  # geometry against time (None: curve.enabled is false)
    curve_gt: np.ndarray | None = None  # [M, 3] the fixed GT subset the curve is scored on


def _render_and_loss(cfg: Config, run: _Run, batch: RayBatch, state: StepState) -> StepLoss:
    """Render the batch (plus uniform box points for the eikonal loss) and score it."""
    dev = batch.origins.device
    box = torch.rand(cfg.loss.box_points, 3, generator=run.gen, device=dev) * 2.0 - 1.0
    needs = run.objective.needs(state)
    out = run.model.render(
        batch.origins,
        batch.dirs,
        batch.near,
        batch.far,
        state,
        run.gen,
        extra_points=box,
        need_laplacian=run.objective.need_laplacian(state),
        need_rgb=needs.rgb,
        train_proposal=needs.train_proposal,
    )
    return run.objective(out, batch, state)


def _check_surface(cfg: Config, run: _Run, state: StepState, step: int) -> None:
    """Diverged when the SDF has no sign change on a coarse grid in the box (or is not finite)."""
    if step % cfg.train.surface_check_every != 0:
        return
    probe = SDFGrid(24, run.model.log_inv_s.device)
    model = run.model
    probe.refresh(lambda x: model.sdf(x, state.active_levels))
    if not torch.isfinite(probe.values).all():
        raise Diverged(f"the SDF became non-finite at step {step}")
    if not probe.has_surface():
        v = probe.values
        raise Diverged(
            f"the SDF lost its surface at step {step}: no sign change on a 24^3 grid in the box "
            f"(range {float(v.min()):.3g}..{float(v.max()):.3g})"
        )


def _syncs(cfg: Config, run: _Run, step: int) -> bool:
    """Whether the step at `step` reads values back from the device: always on the CPU (it costs
    nothing there), else at log, checkpoint and surface-check steps and at the last step."""
    if run.model.log_inv_s.device.type == "cpu":
        return True
    tc = cfg.train
    done = step + 1
    return (
        step % tc.log_every == 0
        or done % tc.checkpoint_every == 0
        or step % tc.surface_check_every == 0
        or done == tc.steps
    )


def _rays_to_draw(cfg: Config, run: _Run) -> int:
    """Rays per step: rays_per_batch, or with empty-space skipping as many as it takes for about
    rays_per_batch of them to reach occupied space (at most 4x), so that the samples per step stay
    near rays_per_batch x samples per ray while background rays ride along almost free."""
    n = cfg.train.rays_per_batch
    if not cfg.sampling.occupancy:
        return n
    return min(4 * n, int(math.ceil(n / max(run.hit_frac, 0.25))))


def _step(cfg: Config, run: _Run, step: int, sync: bool = True) -> StepLoss:
    """One optimisation step at `step`. With `sync` (always on the CPU; on CUDA at log steps
    only, so that the step queues on the device without waiting) the loss is checked for being
    finite and the share of rays through occupied space is read back for the next batch size."""
    state = step_state(cfg, step)
    for g in run.opt.param_groups:
        g["lr"] = g["base_lr"] * state.lr_scale
    run.model.update_sampler(state, step)
    _check_surface(cfg, run, state, step)
    batch = run.bank.sample(_rays_to_draw(cfg, run), run.gen, cfg.train.error_sampling)
    with record_function("forward"):
        loss = _render_and_loss(cfg, run, batch, state)
    run.bank.update_errors(batch.index, loss.ray_err)
    if loss.hit is not None:
        run.hit_ema = 0.9 * run.hit_ema + 0.1 * loss.hit
    if sync:
        if not torch.isfinite(loss.total):
            parts = ", ".join(f"{k}={float(v.detach()):.4g}" for k, v in loss.terms.items())
            raise Diverged(
                f"non-finite loss at step {step} ({parts}, total={float(loss.total.detach())})"
            )
        run.hit_frac = float(run.hit_ema)
    run.opt.zero_grad(set_to_none=True)
    with record_function("backward"):
        loss.total.backward()
    with record_function("optimizer"):
        if cfg.optim.grad_clip is not None:
            torch.nn.utils.clip_grad_norm_(run.model.parameters(), cfg.optim.grad_clip)
        run.opt.step()
    return loss


def _floats(loss: StepLoss) -> tuple[dict[str, float], float | None]:
    """The logged loss terms (and the total) and the training PSNR (None: no colour)."""
    terms = {k: float(v.detach()) for k, v in loss.terms.items()}
    terms["total"] = float(loss.total.detach())
    return terms, None if loss.mse is None else psnr_from_mse(float(loss.mse))


def _log_record(
    step: int, loss: StepLoss, state: StepState, run: _Run, rays_per_s: float
) -> dict[str, Any]:
    rec: dict[str, Any] = {"step": step}
    rec["losses"], psnr = _floats(loss)
    rec["psnr"] = psnr if psnr is not None and math.isfinite(psnr) else None  # None: stage 1
    rec.update(
        active_levels=state.active_levels,
        eps=state.eps,
        eps_cells=state.eps_cells,
        curvature_weight=state.curvature_weight,
        lr_scale=state.lr_scale,
        stage=state.stage,
        cos_anneal=state.cos_anneal,
        inv_s=float(run.model.inv_s().detach()),
        rays_per_s=rays_per_s,
        train_s=run.train_s,
    )
    return rec


def _checkpoint(path: Path, run: _Run, h: str) -> None:
    save_checkpoint(
        path,
        {
            "config_hash": h,
            "step": run.step,
            "train_s": run.train_s,
            "model": run.model.state_dict(),
            "opt": run.opt.state_dict(),
            "gen": run.gen.get_state(),
            "torch_rng": torch.get_rng_state(),
            "hit_frac": run.hit_frac,
            "hit_ema": float(run.hit_ema),
            "ray_errors": run.bank.errors.cpu(),
        },
    )


def _restore(run: _Run, ck: dict[str, Any], log_path: Path) -> None:
    run.model.load_state_dict(ck["model"])
    run.opt.load_state_dict(ck["opt"])
    run.gen.set_state(ck["gen"])
    torch.set_rng_state(ck["torch_rng"])
    run.hit_frac, run.hit_ema = float(ck["hit_frac"]), float(ck["hit_ema"])
    run.bank.errors = ck["ray_errors"].to(run.bank.errors.device)
    run.step, run.train_s = int(ck["step"]), float(ck["train_s"])
    # drop log lines written after the checkpoint by the run that was killed
    if log_path.exists():
        keep = [
            ln
            for ln in log_path.read_text().splitlines()
            if ln.strip() and json.loads(ln)["step"] < run.step
        ]
        log_path.write_text("".join(ln + "\n" for ln in keep))
        if run.curve is not None:
            points = [json.loads(ln)["curve"] for ln in keep if '"curve"' in ln]
            run.curve = CurveTracker(run.curve.times, points, run.curve.steps)
            run.curve.seconds = sum(p.get("eval_s", 0.0) for p in points)


def _curve_point(cfg: Config, run: _Run, frame: Frame, step: int, log: Any) -> None:
    """Score a cheap mesh of the model as it is after `step` (outside train_s)."""
    state = step_state(cfg, step)
    model = run.model
    was_training = model.training
    model.eval()

    def evaluate() -> dict[str, Any]:
        return curve_point(
            lambda x: model.sdf(x, state.active_levels),
            frame,
            run.curve_gt,
            cfg.curve.resolution,
            cfg.curve.points,
            cfg.seed,
            str(run.model.log_inv_s.device),
        )

    point = run.curve.take(step + 1, run.train_s, evaluate)
    model.train(was_training)
    log.write(json.dumps({"step": step, "curve": run_figures.finite_or_none(point)}) + "\n")
    log.flush()


def _loop(cfg: Config, run: _Run, frame: Frame, out: Path, h: str, progress: bool) -> str:
    """Train from run.step to cfg.train.steps; returns the reason it stopped ('' = all steps)."""
    tc = cfg.train
    log_path = out / "log.jsonl"
    bar = tqdm(
        total=tc.steps, initial=run.step, disable=not progress, desc="train", dynamic_ncols=True
    )
    reason = ""
    with open(log_path, "a") as log, bar:
        while run.step < tc.steps:
            if tc.time_limit_s is not None and run.train_s >= tc.time_limit_s:
                reason = f"time limit {tc.time_limit_s:g} s reached at step {run.step}"
                break
            t0 = time.perf_counter()
            sync = _syncs(cfg, run, run.step)
            loss = _step(cfg, run, run.step, sync)
            dt = time.perf_counter() - t0
            run.train_s += dt
            step, run.step = run.step, run.step + 1
            rays_per_s = tc.rays_per_batch / max(dt, 1e-9)
            bar.update(1)
            if sync:
                total, psnr = float(loss.total.detach()), _floats(loss)[1]
                bar.set_postfix(
                    loss=f"{total:.4f}",
                    psnr=f"{psnr if psnr is not None else float('nan'):.2f}",
                    rays_s=f"{rays_per_s:.0f}",
                    refresh=False,
                )
            if step % tc.log_every == 0 or run.step == tc.steps:
                rec = _log_record(step, loss, step_state(cfg, step), run, rays_per_s)
                log.write(json.dumps(rec) + "\n")
                log.flush()
            if run.curve is not None and (
                run.curve.due(run.step, run.train_s)
                or (run.step == tc.steps and not run.curve.at(run.step))
            ):
                _curve_point(cfg, run, frame, step, log)
            if run.step % tc.checkpoint_every == 0:
                _checkpoint(out / "checkpoint.pt", run, h)
        if run.curve is not None and run.step > 0 and not run.curve.at(run.step):
            _curve_point(cfg, run, frame, run.step - 1, log)  # stopped early: the end point
    return reason


def _peak_mem_mb(device: torch.device) -> float:
    """Peak memory: torch.cuda.max_memory_allocated on CUDA, ru_maxrss (KiB on Linux) on CPU."""
    if device.type == "cuda":
        return torch.cuda.max_memory_allocated(device) / 2**20
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _append_line(path: Path, line: str) -> None:
    with open(path, "a") as f:
        f.write(line + "\n")


def _setup(
    cfg: Config,
    dataset: Dataset,
    device: torch.device,
    prior_transform: PriorTransform | None,
    progress: bool = False,
    prior_log: Path | None = None,
) -> tuple[_Run, Frame]:
    """The run's state before its first step; `prior_log`: a file that the MVS prior's build
    appends its progress lines to (one per view)."""
    torch.manual_seed(cfg.seed)
    frame = Frame.for_dataset(dataset, cfg.sdf.bbox_padding)
    prior_depth, prior_s, prior_eps, record = None, None, 0.0, None
    if cfg.prior.enabled:
        record = prior_record(dataset, mvs_config(cfg.prior), cfg.prior.mvs_view_every)
        prior, prior_s = load_or_build_prior(
            dataset,
            cfg=mvs_config(cfg.prior),
            view_every=cfg.prior.mvs_view_every,
            min_consistent=cfg.prior.mvs_min_consistent,
            progress=progress,
            key=record["cache_key"],
            report=None if prior_log is None else partial(_append_line, prior_log),
        )
        if prior_transform is not None:
            prior = prior_transform(prior, dataset)
        rd = np.where(prior.mask, prior.ray_depth(dataset), np.nan)
        prior_depth = {v: rd[j] for j, v in enumerate(prior.views)}
        bbox = np.asarray(dataset.bbox, dtype=np.float64)
        prior_eps = cfg.prior.epsilon * float((bbox[1] - bbox[0]).max()) / frame.scale
    bank = RayBank.from_dataset(dataset, list(dataset.train_ids), frame, device, prior_depth)
    model = SurfaceModel.from_config(cfg).to(device)
    gen = torch.Generator(device=device)
    gen.manual_seed(cfg.seed)
    run = _Run(model, make_optimizer(model, cfg), gen, bank)
    run.prior_eps, run.prior_s = prior_eps, prior_s
    run.prior_record = record
    run.objective = Objective(cfg, prior_eps)
    if cfg.curve.enabled:
        run.curve_gt = gt_subsample(dataset.gt_points, dataset.gt_mesh, cfg.curve.points, cfg.seed)
        c = cfg.curve
        run.curve = None if run.curve_gt is None else CurveTracker(c.times, steps=c.steps)
    return run, frame


@dataclass
class _Evaluation:
    """What happens after training: the mesh, its figures and what each part of it took."""

    metrics: dict[str, Any]
    mesh_path: Path
    geometry_status: str  # "ok", or "failed" (the protocol could not score the mesh)
    geometry_reason: str
    seconds: dict[str, float]  # extract_s, geometry_s, eval_s


def _finish(
    cfg: Config,
    dataset: Dataset,
    run: _Run,
    frame: Frame,
    out: Path,
    device: torch.device,
    progress: bool = False,
) -> _Evaluation:
    """Extract the mesh, evaluate geometry and held-out images. Raises NoSurface when the SDF
    has no surface to extract."""
    state = step_state(cfg, max(run.step - 1, 0))
    model = run.model
    model.eval()
    t0 = time.perf_counter()
    mesh = extract_mesh(
        lambda x: model.sdf(x, state.active_levels),
        frame,
        cfg.extract.resolution,
        cfg.extract.largest_component,
        cfg.extract.chunk,
        str(device),
        progress=progress,
    )
    extract_s = time.perf_counter() - t0
    mesh_path = out / "mesh.ply"
    mesh.export(mesh_path)
    t0 = time.perf_counter()
    metrics = run_figures.empty_metrics()
    metrics.update(run_figures.geometry_figures(mesh, dataset, cfg.eval.geometry_points))
    geo_status, geo_reason = metrics.pop("status", "ok"), metrics.pop("reason", "")
    if cfg.eval.parts and geo_status == "ok":
        metrics["parts"] = run_figures.part_figures(mesh, dataset, cfg.eval.parts_points)
    geometry_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    # the held-out views at the evaluation scale, as a dataset of their own (views 0..k-1)
    test = heldout.held_out_set(
        dataset, heldout.held_out_views(dataset, cfg.eval), cfg.eval.downscale
    )
    views = list(range(test.num_views)) if cfg.eval.render_test_views else []
    if views:
        model.update_sampler(state, 0, force=True)
        preds = heldout.render_views(
            model, test, views, frame, state, cfg.eval.chunk_rays, progress=progress
        )
        metrics.update(run_figures.image_figures(preds, test, views))
    metrics.update(run_figures.mask_figures(mesh, test, list(range(test.num_views))))
    secs = {"extract_s": extract_s, "geometry_s": geometry_s, "eval_s": time.perf_counter() - t0}
    return _Evaluation(metrics, mesh_path, geo_status, geo_reason, secs)


def _cost(cfg: Config, run: _Run, device: torch.device, secs: dict[str, float]) -> dict[str, Any]:
    """metrics.json `cost`: docs/design.md's keys, plus geometry_s (the mesh's geometry and per-part
    evaluation), eval_s (held-out rendering) and, with a prior, prior_s (its build)."""
    return {
        "train_s": run.train_s,
        "extract_s": secs.get("extract_s"),
        "geometry_s": secs.get("geometry_s"),
        "eval_s": secs.get("eval_s"),
        "steps": run.step,
        "steps_per_s": run.step / run.train_s if run.train_s > 0 else None,
        "params": count_params(run.model),
        "peak_mem_mb": _peak_mem_mb(device),
        "device": str(device),
        "threads": torch.get_num_threads(),
        "encoding_impl": encoding_impl(cfg.encoding.impl, device),
        "kernels": kernels.status(),  # "compiled", or why not
        **({} if run.prior_s is None else {"prior_s": run.prior_s}),
        **({} if run.curve is None else {"curve_s": run.curve.seconds}),
    }


def train(
    cfg: Config,
    dataset: Dataset,
    out_dir: str | Path,
    progress: bool = True,
    prior_transform: PriorTransform | None = None,
) -> TrainResult:
    """Train, checkpoint, extract and evaluate one reconstruction into out_dir (see module doc).

    `prior_transform(prior, dataset) -> prior` replaces the MVS prior before training (a research
    hook: recon.prior.oracle's doctored priors); its __name__ joins the checkpoint key and
    metrics.json ("prior_transform"), so such a run never passes for a plain one.

    Raises ValueError (user error) for a dataset that fails validation, a checkpoint of another
    config in out_dir, or device=cuda without CUDA; a diverging run returns status 'diverged'.
    """
    dataset.validate()
    check_views(dataset)
    cfg, auto = capacity.resolve(cfg, dataset)  # model.size=auto: sizes from the data
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    device = resolve_device(cfg.device)
    if cfg.train.deterministic and device.type == "cuda":
        _deterministic_cuda()
    h = run_hash(cfg, dataset)
    tname = None
    if prior_transform is not None:
        if not cfg.prior.enabled:
            raise ValueError("prior_transform needs a config with prior.enabled=true")
        tname = getattr(prior_transform, "__name__", "custom")
        h = f"{h}+{tname}"
    run, frame = _setup(cfg, dataset, device, prior_transform, progress, out / "prior.log")
    masks = run_figures.mask_setting(dataset, cfg.loss.mask_weight)
    if masks == "unused" and dataset.source is not None:
        # data read from disk: its background is a table or a backdrop; a rendered scene's
        # masks are exact and its background is the sky, so saying it there is only noise
        log.warning(run_figures.UNUSED_MASKS, dataset.name)
    log_path = out / "log.jsonl"
    ck = load_checkpoint(out / "checkpoint.pt", h)
    if ck is not None:
        _restore(run, ck, log_path)
    else:
        log_path.write_text("")
    (out / "config.yaml").write_text(yaml.safe_dump(to_dict(cfg), sort_keys=False))
    status, reason = "ok", ""
    try:
        reason = _loop(cfg, run, frame, out, h, progress)
    except Diverged as e:
        status, reason = "diverged", str(e)
    metrics, mesh_path = run_figures.empty_metrics(), None
    secs: dict[str, float] = {}
    if status == "ok":
        _checkpoint(out / "checkpoint.pt", run, h)
        # only "no surface to extract" ends a run as diverged; an error inside the evaluation
        # is a bug and propagates (the runner records the run as failed, with its traceback)
        try:
            done = _finish(cfg, dataset, run, frame, out, device, progress)
        except NoSurface as e:
            status, reason = "diverged", f"mesh extraction failed: {e}"
        else:
            metrics, mesh_path, secs = done.metrics, done.mesh_path, done.seconds
            if done.geometry_status != "ok":
                status, reason = "failed", f"geometry evaluation: {done.geometry_reason}"
    metrics.update(status=status, reason=reason, cost=_cost(cfg, run, device, secs))
    metrics.update(masks=masks, data=run_figures.data_record(dataset))
    if run.curve is not None:
        metrics["curve"] = run.curve.points
    if run.prior_record is not None:  # which prior: its code version and cache key
        metrics["prior"] = run.prior_record
    if tname is not None:
        metrics["prior_transform"] = tname
    if auto is not None:  # what model.size=auto chose, from what (docs/capacity.md)
        metrics["model"] = {"auto": auto.record()}
        metrics["cost"]["capacity_s"] = auto.seconds
    metrics = run_figures.finite_or_none(metrics)
    (out / "metrics.json").write_text(json.dumps(metrics, indent=1, sort_keys=True))
    return TrainResult(status, reason, metrics, mesh_path, log_path)


def _deterministic_cuda() -> None:
    """Bit-reproducible CUDA training (docs/recon.md, "CUDA"): deterministic kernels, and cuBLAS
    with a fixed workspace (it must be set before cuBLAS starts, so early in the process)."""
    import os

    os.environ.setdefault("CUBLAS_WORKSPACE_CONFIG", ":4096:8")
    torch.use_deterministic_algorithms(True)
