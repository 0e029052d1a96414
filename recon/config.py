"""The reconstruction config: a tree of frozen dataclasses whose defaults are the full method NG+P.

Every knob a variant touches is a field here (DESIGN.md "Configuration"); nothing is hard-coded in
the loop. The variants of DESIGN.md are exactly the overrides in `VARIANTS`.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any, Literal

from recon.configtools import ConfigError, apply_overrides, knob

__all__ = [
    "Config",
    "EncodingConfig",
    "SDFConfig",
    "ColorConfig",
    "BackgroundConfig",
    "RenderConfig",
    "SamplingConfig",
    "GradConfig",
    "ScheduleConfig",
    "LossConfig",
    "OptimConfig",
    "TrainConfig",
    "ExtractConfig",
    "EvalConfig",
    "CurveConfig",
    "PriorConfig",
    "VARIANTS",
    "make_config",
]


@dataclass(frozen=True)
class EncodingConfig:
    levels: int = knob(8, "number of hash-grid levels")
    features: int = knob(2, "features per hash-grid level")
    log2_table_size: int = knob(15, "log2 of the hash-table size per level")
    base_resolution: int = knob(16, "grid resolution of the coarsest level (cells per unit)")
    finest_resolution: int = knob(256, "grid resolution of the finest level (cells per unit)")
    impl: Literal["auto", "fast", "reference"] = knob("auto", "hash-grid implementation")


@dataclass(frozen=True)
class SDFConfig:
    hidden: int = knob(64, "width of the SDF MLP's hidden layers")
    layers: int = knob(1, "number of hidden layers of the SDF MLP")
    feature_dim: int = knob(
        15, "size of the geometry feature passed from the SDF to the colour MLP"
    )
    # small: a sphere that already fills empty space (thin-rods) has to be carved away, and in
    # 1500 steps it is not; growing a small one to the visual hull works (docs/recon.md)
    init_radius: float = knob(0.2, "radius of the sphere the SDF is initialised to (MLP frame)")
    softplus_beta: float = knob(100.0, "beta of the softplus activations (IDR / NeuS)")
    bbox_padding: float = knob(0.05, "relative padding of the dataset bbox before normalising")


@dataclass(frozen=True)
class ColorConfig:
    hidden: int = knob(64, "width of the colour MLP's hidden layers")
    layers: int = knob(2, "number of hidden layers of the colour MLP")
    view_dependent: bool = knob(True, "feed the view direction to the colour MLP (IDR mode)")
    # a departure from Neuralangelo (one grid for both): with our small SDF MLP the texture leaks
    # into the geometry without it (docs/recon.md, measured)
    grid_levels: int = knob(
        8, "levels of a separate appearance hash grid fed to the colour MLP (0 = none)"
    )
    grid_log2_table_size: int = knob(15, "log2 table size of the appearance hash grid")
    grid_finest_resolution: int = knob(256, "finest resolution of the appearance hash grid")
    # Neuralangelo's one grid gates the colour's features by coarse-to-fine too; a separate grid
    # at full resolution from step 0 can paint detail the geometry has not formed yet
    grid_progressive: bool = knob(
        False,
        "appearance-grid levels switch on with the SDF's: no finer than its finest active level",
        neutral=False,
    )


@dataclass(frozen=True)
class BackgroundConfig:
    kind: Literal["constant", "mlp"] = knob(
        "mlp", "background: one learned colour, or a small MLP on the ray direction (sky)"
    )
    hidden: int = knob(32, "width of the background MLP (kind=mlp)")


@dataclass(frozen=True)
class RenderConfig:
    density: Literal["neus", "volsdf"] = knob(
        "neus", "SDF-to-opacity model: NeuS logistic CDF or VolSDF Laplace CDF"
    )
    init_inv_s: float = knob(20.0, "initial sharpness s (NeuS inv_s; VolSDF uses beta = 1/s)")
    inv_s_lr: float = knob(1e-2, "learning rate of log(inv_s)")
    anneal_end: int = knob(
        500, "steps over which NeuS's cos estimate is annealed to the true cos (0 = none)"
    )


@dataclass(frozen=True)
class SamplingConfig:
    mode: Literal["grid", "neus", "proposal"] = knob(
        "grid",
        "sampler: SDF-grid importance sampling, NeuS hierarchical up-sampling, or a cascade of "
        "proposal density networks (MegaSurf; see `prior`)",
    )
    uniform_samples: int = knob(8, "stratified samples per ray over the whole box interval")
    importance_samples: int = knob(24, "importance samples per ray near the surface")
    march_steps: int = knob(128, "grid mode: SDF-grid lookups per ray to build the sample pdf")
    grid_resolution: int = knob(64, "grid mode: resolution of the cached SDF grid")
    grid_every: int = knob(25, "grid mode: refresh the cached SDF grid every k steps")
    grid_max_inv_s: float = knob(
        512.0, "grid mode: cap of the sharpness used to build the pdf (about 16 / grid cell)"
    )
    coarse_samples: int = knob(32, "neus mode: uniform no-grad samples of the coarse pass")
    upsample_rounds: int = knob(2, "neus mode: up-sampling rounds (inv_s = 64 * 2^i)")
    occupancy: bool = knob(
        False,
        "grid mode: empty-space skipping; samples only in the cells of an occupancy grid built "
        "from the cached SDF grid, and rays that cross none see only the background",
        neutral=False,
    )
    occupancy_start: int = knob(
        100, "grid mode: steps during which every cell counts as occupied", neutral=100
    )
    occupancy_sharpness: float = knob(
        8.0,
        "grid mode: a cell is occupied where |f| < max(cell diagonal, this / inv_s) at a corner",
        neutral=8.0,
    )
    occupancy_dilation: int = knob(
        1, "grid mode: cells by which the occupancy grid is dilated (thin parts)", neutral=1
    )


@dataclass(frozen=True)
class GradConfig:
    mode: Literal["numerical", "analytic"] = knob(
        "numerical", "SDF gradients: finite differences (Neuralangelo) or autograd"
    )
    # an int checked in _check, not Literal[4, 6]: configtools parses "6" only for int fields
    taps: int = knob(4, "numerical taps: 4 (tetrahedron) or 6 (central, per axis)")
    eps_cells: float = knob(1.0, "finite-difference step in cells of the finest active level")
    analytic_impl: Literal["forward", "autograd"] = knob(
        "forward",
        "analytic mode: forward-mode jets (exact, about 4 forward passes) or autograd double "
        "backward (the reference twin, several times slower)",
    )


@dataclass(frozen=True)
class ScheduleConfig:
    progressive: bool = knob(True, "coarse-to-fine: activate hash levels progressively")
    start_levels: int = knob(4, "hash levels active at step 0 (progressive)")
    level_every: int = knob(150, "steps between two level activations (progressive)")
    curvature_warmup: int = knob(300, "steps of linear curvature-weight warm-up (0 = none)")
    curvature_eps_decay: bool = knob(
        False, "scale the curvature weight by eps / eps(step 0), as Neuralangelo's code does"
    )
    lr_warmup: int = knob(50, "steps of linear learning-rate warm-up")
    lr_decay: Literal["cosine", "exponential", "none"] = knob(
        "cosine", "learning-rate decay after warm-up"
    )
    lr_final: float = knob(0.1, "learning-rate scale reached at the last step")


@dataclass(frozen=True)
class LossConfig:
    rgb: Literal["l1", "l2"] = knob("l1", "photometric loss")
    eikonal_weight: float = knob(0.1, "weight of the eikonal loss")
    curvature_weight: float = knob(5e-4, "weight of the curvature loss (after warm-up)")
    box_points: int = knob(256, "uniform points in the box per step for the eikonal loss")
    mask_weight: float = knob(
        0.0, "weight of a mask BCE on the opacity (0 = no masks, as the paper)"
    )


@dataclass(frozen=True)
class OptimConfig:
    lr_encoding: float = knob(1e-2, "learning rate of the hash tables")
    lr_mlp: float = knob(2e-3, "learning rate of the SDF and colour MLPs")
    # faster than the MLPs: a slow sky model lets the colour MLP paint the sky on a shell at the
    # box (thin-rods collapsed into one, docs/recon.md)
    lr_background: float = knob(1e-2, "learning rate of the background model (no weight decay)")
    weight_decay: float = knob(1e-2, "AdamW weight decay of the MLPs")
    weight_decay_encoding: float = knob(0.0, "AdamW weight decay of the hash tables")
    grad_clip: float | None = knob(None, "clip the gradient norm (None = no clipping)")


@dataclass(frozen=True)
class TrainConfig:
    steps: int = knob(1500, "number of optimisation steps")
    rays_per_batch: int = knob(512, "rays per step")
    error_sampling: float = knob(
        0.0, "fraction of each batch drawn in proportion to the rays' last error (0 = uniform)"
    )
    time_limit_s: float | None = knob(None, "stop training after this wall time (None = no limit)")
    log_every: int = knob(25, "write log.jsonl every k steps")
    checkpoint_every: int = knob(250, "write checkpoint.pt every k steps (and at the end)")
    surface_check_every: int = knob(100, "check every k steps that the SDF still has a surface")


@dataclass(frozen=True)
class ExtractConfig:
    resolution: int = knob(256, "marching-cubes resolution over the normalised box")
    largest_component: bool = knob(False, "keep only the largest connected component")
    chunk: int = knob(65536, "points per chunk when evaluating the SDF")


@dataclass(frozen=True)
class EvalConfig:
    render_test_views: bool = knob(True, "render the held-out views for PSNR / SSIM")
    chunk_rays: int = knob(4096, "rays per chunk when rendering held-out views")
    geometry_points: int | None = knob(
        None, "points sampled per surface for the geometry metrics (None = the protocol's)"
    )
    parts: bool = knob(True, "per-part geometry metrics of synthetic scenes (metrics.json 'parts')")
    parts_points: int = knob(200_000, "points sampled per surface for the per-part metrics")


@dataclass(frozen=True)
class CurveConfig:
    """Geometry against training time (recon/curve.py): an output, not a change of the method."""

    enabled: bool = knob(
        True, "score cheap meshes at log-spaced training times (metrics.json 'curve')", neutral=True
    )
    times: tuple[float, ...] = knob(
        (10.0, 20.0, 40.0, 80.0, 160.0, 320.0, 640.0, 1280.0, 2560.0),
        "training seconds at which a curve point is taken (and one at the end)",
        neutral=(10.0, 20.0, 40.0, 80.0, 160.0, 320.0, 640.0, 1280.0, 2560.0),
    )
    steps: tuple[int, ...] = knob(
        (),
        "steps after which a curve point is taken instead of `times` (reproducible on any "
        "machine; empty = use `times`)",
        neutral=(),
    )
    resolution: int = knob(128, "marching-cubes resolution of a curve point's mesh", neutral=128)
    points: int = knob(
        100_000, "points per surface of a curve point (a fixed, seeded GT subset)", neutral=100_000
    )


@dataclass(frozen=True)
class PriorConfig:
    """MegaSurf (DESIGN.md `MS`): the MVS prior, the proposal networks and the two stages."""

    enabled: bool = knob(False, "use the MVS prior: stage 1 (L_prop + curvature), then stage 2")
    stage1_steps: int = knob(300, "steps of stage 1 (proposal + geometry on the prior)")
    # 0.02 x 2 = 0.04 world units on the bundled scenes, about twice the prior's median error on
    # the dent; 0.01 eroded the surfaces more (docs/recon.md, "MegaSurf")
    epsilon: float = knob(
        0.02, "buffer around the prior depth for L_prop and L_nocc, x the bbox's largest side"
    )
    prop_weight: float = knob(1.0, "weight of L_prop (stage 1)")
    # MegaSurf's Eq. 7 has no eikonal term; without one the SDF's gradient norm drifts far from
    # 1 within 100 steps here (docs/recon.md, "MegaSurf"), and stage 2 starts from a broken SDF
    stage1_eikonal: bool = knob(True, "add the eikonal loss to stage 1 (not in MegaSurf's Eq. 7)")
    # the paper gives no weight; at 1 L_nocc erodes every surface the (deep-biased) prior lies
    # behind and the sharpness falls, at 0.1 the dent opens and the faces stay sharp
    nocc_weight: float = knob(0.1, "weight of L_nocc (stage 2; 0 = MS-nocc)")
    interlevel_weight: float = knob(
        1.0, "stage 2: weight of the proposal networks' interlevel loss (mip-NeRF 360)"
    )
    freeze_proposal: bool = knob(False, "freeze the proposal networks in stage 2 (MS-frozen)")
    proposal_samples: tuple[int, ...] = knob(
        (64, 32), "samples per ray of each proposal level (the first level is stratified)"
    )
    proposal_levels: int = knob(5, "hash levels of each proposal network")
    proposal_finest: int = knob(128, "finest hash resolution of the proposal networks")
    proposal_log2_table: int = knob(14, "log2 hash-table size of the proposal networks")
    proposal_hidden: int = knob(16, "hidden width of the proposal networks' MLP")
    lr_proposal: float = knob(1e-2, "learning rate of the proposal networks")
    grid_samples: int = knob(
        0,
        "importance samples from the cached SDF grid beside the proposal's, so that the "
        "geometry's own surface is always sampled (0 = the proposal's only, as MegaSurf)",
    )
    mvs_view_every: int = knob(2, "MVS reference views: every k-th training view")
    mvs_min_consistent: int = knob(0, "consistency filter of the MVS depth (0 = off, as MegaSurf)")
    mvs_method: Literal["light", "full"] = knob(
        "light",
        "MVS search: MegaSurf's growth from SfM points, or the heavy PatchMatch baseline "
        "(random start, 4 checkerboard sweeps over every pixel; recon/prior/fullpm.py)",
        neutral="light",
    )
    mvs_patch: int = knob(5, "MVS: samples per patch side (odd)", neutral=5)
    mvs_dilation: int = knob(2, "MVS: pixels between patch samples", neutral=2)
    mvs_distinct_range: float = knob(
        0.0,
        "MVS depth-uniqueness test: the plane moved +-this x accuracy costs 0.05 more (0 = off)",
        neutral=0.0,
    )
    mvs_sigma_color: float = knob(
        0.0,
        "bilateral NCC in the MVS: colour sigma of the patch weights (grey in [0, 1]; 0 = plain)",
        neutral=0.0,
    )


@dataclass(frozen=True)
class Config:
    seed: int = knob(0, "random seed (initialisation, rays, samples)")
    device: Literal["auto", "cpu", "cuda"] = knob("auto", "torch device; auto = CUDA when present")
    encoding: EncodingConfig = knob(EncodingConfig(), "multi-resolution hash encoding")
    sdf: SDFConfig = knob(SDFConfig(), "SDF MLP")
    color: ColorConfig = knob(ColorConfig(), "colour MLP (IDR mode)")
    background: BackgroundConfig = knob(BackgroundConfig(), "background model")
    render: RenderConfig = knob(RenderConfig(), "volume rendering")
    sampling: SamplingConfig = knob(SamplingConfig(), "samples along rays")
    grad: GradConfig = knob(GradConfig(), "SDF gradients")
    schedule: ScheduleConfig = knob(ScheduleConfig(), "coarse-to-fine and warm-up schedules")
    loss: LossConfig = knob(LossConfig(), "loss weights")
    optim: OptimConfig = knob(OptimConfig(), "optimiser")
    train: TrainConfig = knob(TrainConfig(), "training loop")
    extract: ExtractConfig = knob(ExtractConfig(), "mesh extraction")
    eval: EvalConfig = knob(EvalConfig(), "held-out evaluation")
    curve: CurveConfig = knob(
        CurveConfig(), "geometry against training time", neutral=CurveConfig()
    )
    prior: PriorConfig = knob(PriorConfig(), "MegaSurf's MVS prior", neutral=PriorConfig())


# DESIGN.md "The variants": each one is exactly these overrides of the default (= NG+P).
VARIANTS: dict[str, dict[str, Any]] = {
    "NG+P": {},
    "NG": {"schedule.progressive": False},
    "AG+P": {"grad.mode": "analytic"},
    "AG": {"grad.mode": "analytic", "schedule.progressive": False},
    "NG+P-curv": {"loss.curvature_weight": 0.0},
    "NG+P-warmup": {"schedule.curvature_warmup": 0},
    "MS": {"prior.enabled": True, "sampling.mode": "proposal"},
    "MS-frozen": {
        "prior.enabled": True,
        "sampling.mode": "proposal",
        "prior.freeze_proposal": True,
    },
    "MS-nocc": {"prior.enabled": True, "sampling.mode": "proposal", "prior.nocc_weight": 0.0},
}


def make_config(overrides: Mapping[str, Any] | Iterable[str] | None = None) -> Config:
    """The default config (NG+P) with dotted overrides; raises ConfigError on a bad key or type.

    >>> make_config({"grad.mode": "analytic"}).grad.mode
    'analytic'
    """
    cfg = apply_overrides(Config(), overrides)
    _check(cfg)
    return cfg


def _check(cfg: Config) -> None:
    """Value checks that a type cannot express; each names the key and the fix."""
    rules = [
        (cfg.encoding.levels >= 1, "encoding.levels must be >= 1"),
        (cfg.encoding.features >= 1, "encoding.features must be >= 1"),
        (
            cfg.encoding.finest_resolution >= cfg.encoding.base_resolution >= 1,
            "encoding.finest_resolution must be >= encoding.base_resolution >= 1",
        ),
        (
            1 <= cfg.schedule.start_levels,
            "schedule.start_levels must be >= 1 (levels active at step 0)",
        ),
        (cfg.schedule.level_every >= 1, "schedule.level_every must be >= 1"),
        (cfg.schedule.curvature_warmup >= 0, "schedule.curvature_warmup must be >= 0"),
        (cfg.schedule.lr_warmup >= 0, "schedule.lr_warmup must be >= 0"),
        (cfg.grad.eps_cells > 0, "grad.eps_cells must be > 0"),
        (cfg.grad.taps in (4, 6), f"grad.taps must be 4 or 6, got {cfg.grad.taps}"),
        (cfg.train.steps >= 0, "train.steps must be >= 0"),
        (cfg.train.rays_per_batch >= 1, "train.rays_per_batch must be >= 1"),
        (cfg.train.log_every >= 1, "train.log_every must be >= 1"),
        (cfg.train.checkpoint_every >= 1, "train.checkpoint_every must be >= 1"),
        (
            cfg.sampling.importance_samples + cfg.sampling.uniform_samples >= 2,
            "sampling.uniform_samples + sampling.importance_samples must be >= 2",
        ),
        (cfg.sampling.grid_resolution >= 4, "sampling.grid_resolution must be >= 4"),
        (cfg.sampling.grid_every >= 1, "sampling.grid_every must be >= 1"),
        (
            not cfg.sampling.occupancy or cfg.sampling.mode == "grid",
            "sampling.occupancy needs sampling.mode=grid (it uses the cached SDF grid)",
        ),
        (cfg.sampling.occupancy_start >= 0, "sampling.occupancy_start must be >= 0"),
        (cfg.sampling.occupancy_sharpness > 0, "sampling.occupancy_sharpness must be > 0"),
        (cfg.sampling.occupancy_dilation >= 0, "sampling.occupancy_dilation must be >= 0"),
        (cfg.extract.resolution >= 8, "extract.resolution must be >= 8"),
        (cfg.curve.resolution >= 8, "curve.resolution must be >= 8"),
        (cfg.curve.points >= 1, "curve.points must be >= 1"),
        (all(t > 0 for t in cfg.curve.times), "curve.times must be > 0 seconds"),
        (all(t >= 1 for t in cfg.curve.steps), "curve.steps must be >= 1"),
        (0.0 <= cfg.train.error_sampling <= 1.0, "train.error_sampling must be in [0, 1]"),
        (cfg.render.init_inv_s > 0, "render.init_inv_s must be > 0"),
        (
            not cfg.prior.enabled or cfg.sampling.mode == "proposal",
            "prior.enabled needs sampling.mode=proposal (MegaSurf samples with proposal networks)",
        ),
        (
            len(cfg.prior.proposal_samples) >= 1 and min(cfg.prior.proposal_samples) >= 2,
            "prior.proposal_samples needs at least one level of >= 2 samples",
        ),
        (cfg.prior.stage1_steps >= 0, "prior.stage1_steps must be >= 0"),
        (cfg.prior.epsilon > 0, "prior.epsilon must be > 0"),
        (cfg.prior.mvs_view_every >= 1, "prior.mvs_view_every must be >= 1"),
        (cfg.prior.mvs_sigma_color >= 0, "prior.mvs_sigma_color must be >= 0"),
        (cfg.prior.mvs_patch >= 3 and cfg.prior.mvs_patch % 2 == 1, "prior.mvs_patch: odd, >= 3"),
        (cfg.prior.mvs_dilation >= 1, "prior.mvs_dilation must be >= 1"),
        (cfg.prior.mvs_distinct_range >= 0, "prior.mvs_distinct_range must be >= 0"),
    ]
    for ok, msg in rules:
        if not ok:
            raise ConfigError(msg)
