"""The reconstruction config: a tree of frozen pydantic models whose defaults are the full method.

Every knob a variant touches is a field here; nothing is hard-coded in the loop. The variants
(NG+P, NG, AG+P, AG, ..., MS-nocc; README.md lists their meanings) are exactly the overrides in
`VARIANTS`. Each field carries its help, its
type and its range (a learning rate is finite and >= 0, a count >= 1, ...); docs/config.md lists
them all and `recon-train --help` prints them. Rules across fields are model validators.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Annotated, Any, Literal

from pydantic import Field, field_validator, model_validator

from recon.levels import LARGEST_LOG2_TABLE
from schema import (
    AS_TUPLE,
    ConfigError,
    Count,
    Neutral,
    NonNegative,
    NonNegativeInt,
    Positive,
    StrictModel,
    Unit,
    apply_overrides,
)

__all__ = [
    "Config",
    "ConfigError",
    "EncodingConfig",
    "ModelConfig",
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

CURVE_TIMES = (10.0, 20.0, 40.0, 80.0, 160.0, 320.0, 640.0, 1280.0, 2560.0)

# a learning rate: 0 freezes, NaN or a negative rate would "train" into a stored result
LearningRate = NonNegative


class EncodingConfig(StrictModel):
    """Multi-resolution hash encoding of the SDF."""

    levels: Count = Field(8, description="number of hash-grid levels")
    features: Count = Field(2, description="features per hash-grid level")
    log2_table_size: Annotated[int, Field(ge=1, le=LARGEST_LOG2_TABLE)] = Field(
        15, description="log2 of the hash-table size per level"
    )
    base_resolution: Count = Field(
        16, description="grid resolution of the coarsest level (cells per unit)"
    )
    finest_resolution: Count = Field(
        256, description="grid resolution of the finest level (cells per unit)"
    )
    impl: Literal["auto", "compiled", "fast", "reference"] = Field(
        "auto",
        description="hash-grid implementation (SDF and appearance grids): the compiled CPU "
        "kernel where it builds, else the batched PyTorch path (auto); one of them forced; or "
        "the per-level reference twin",
    )

    @model_validator(mode="after")
    def _finest_above_base(self) -> EncodingConfig:
        if self.finest_resolution < self.base_resolution:
            raise ValueError("encoding.finest_resolution must be >= encoding.base_resolution >= 1")
        return self


class SDFConfig(StrictModel):
    """The SDF MLP."""

    hidden: Count = Field(64, description="width of the SDF MLP's hidden layers")
    layers: NonNegativeInt = Field(1, description="number of hidden layers of the SDF MLP")
    feature_dim: NonNegativeInt = Field(
        15, description="size of the geometry feature passed from the SDF to the colour MLP"
    )
    # small: a sphere that already fills empty space (thin-rods) has to be carved away, and in
    # 1500 steps it is not; growing a small one to the visual hull works (docs/recon.md)
    init_radius: Positive = Field(
        0.2, description="radius of the sphere the SDF is initialised to (MLP frame)"
    )
    softplus_beta: Positive = Field(
        100.0, description="beta of the softplus activations (IDR / NeuS)"
    )
    bbox_padding: NonNegative = Field(
        0.05, description="relative padding of the dataset bbox before normalising"
    )


class ColorConfig(StrictModel):
    """The colour MLP (IDR mode) and its appearance grid."""

    hidden: Count = Field(64, description="width of the colour MLP's hidden layers")
    layers: NonNegativeInt = Field(2, description="number of hidden layers of the colour MLP")
    view_dependent: bool = Field(
        True, description="feed the view direction to the colour MLP (IDR mode)"
    )
    # a departure from Neuralangelo (one grid for both): with our small SDF MLP the texture leaks
    # into the geometry without it (docs/recon.md, measured)
    grid_levels: NonNegativeInt = Field(
        8, description="levels of a separate appearance hash grid fed to the colour MLP (0 = none)"
    )
    grid_features: Annotated[Count, Neutral(2)] = Field(
        2, description="features per level of the appearance hash grid"
    )
    grid_log2_table_size: Annotated[int, Field(ge=1, le=LARGEST_LOG2_TABLE)] = Field(
        15, description="log2 table size of the appearance hash grid"
    )
    grid_finest_resolution: Count = Field(
        256, description="finest resolution of the appearance hash grid"
    )
    # Neuralangelo's one grid gates the colour's features by coarse-to-fine too; a separate grid
    # at full resolution from step 0 can paint detail the geometry has not formed yet
    grid_progressive: Annotated[bool, Neutral(False)] = Field(
        False,
        description="appearance-grid levels switch on with the SDF's: no finer than its finest "
        "active level",
    )


class BackgroundConfig(StrictModel):
    """The background model."""

    kind: Literal["constant", "mlp"] = Field(
        "mlp",
        description="background: one learned colour, or a small MLP on the ray direction (sky)",
    )
    hidden: Count = Field(32, description="width of the background MLP (kind=mlp)")


class RenderConfig(StrictModel):
    """Volume rendering."""

    density: Literal["neus", "volsdf"] = Field(
        "neus", description="SDF-to-opacity model: NeuS logistic CDF or VolSDF Laplace CDF"
    )
    init_inv_s: Positive = Field(
        20.0, description="initial sharpness s (NeuS inv_s; VolSDF uses beta = 1/s)"
    )
    inv_s_lr: LearningRate = Field(1e-2, description="learning rate of log(inv_s)")
    anneal_end: NonNegativeInt = Field(
        500,
        description="steps over which NeuS's cos estimate is annealed to the true cos (0 = none)",
    )


class SamplingConfig(StrictModel):
    """Samples along the rays."""

    mode: Literal["grid", "neus", "proposal"] = Field(
        "grid",
        description="sampler: SDF-grid importance sampling, NeuS hierarchical up-sampling, or a "
        "cascade of proposal density networks (MegaSurf; see `prior`)",
    )
    # 4 + 12 with empty-space skipping: today's quality at a third of the step time, measured
    # against 8 + 24 without it (docs/recon.md, "Sampling")
    uniform_samples: NonNegativeInt = Field(
        4,
        description="stratified samples per ray, over its occupied stretches (occupancy) or the "
        "whole box interval",
    )
    importance_samples: NonNegativeInt = Field(
        12, description="importance samples per ray near the surface"
    )
    march_steps: Count = Field(
        128, description="grid mode: SDF-grid lookups per ray to build the sample pdf"
    )
    grid_resolution: Annotated[int, Field(ge=4)] = Field(
        64, description="grid mode: resolution of the cached SDF grid"
    )
    grid_every: Count = Field(
        25, description="grid mode: refresh the cached SDF grid every k steps"
    )
    grid_max_inv_s: Positive = Field(
        512.0,
        description="grid mode: cap of the sharpness used to build the pdf (about 16 / grid cell)",
    )
    coarse_samples: Count = Field(
        32, description="neus mode: uniform no-grad samples of the coarse pass"
    )
    upsample_rounds: NonNegativeInt = Field(
        2, description="neus mode: up-sampling rounds (inv_s = 64 * 2^i)"
    )
    occupancy: Annotated[bool, Neutral(False)] = Field(
        True,
        description="empty-space skipping: samples only in the cells of an occupancy grid built "
        "from a cached SDF grid (grid mode: inside the occupied cells; neus and proposal modes: "
        "over the span from the first to the last one), and rays that cross none see only the "
        "background",
    )
    occupancy_start: Annotated[NonNegativeInt, Neutral(100)] = Field(
        100, description="grid mode: steps during which every cell counts as occupied"
    )
    occupancy_sharpness: Annotated[Positive, Neutral(8.0)] = Field(
        8.0,
        description="grid mode: a cell is occupied where |f| < max(cell diagonal, this / inv_s) "
        "at one of its corners",
    )
    occupancy_dilation: Annotated[NonNegativeInt, Neutral(1)] = Field(
        1, description="grid mode: cells by which the occupancy grid is dilated (thin parts)"
    )

    @model_validator(mode="after")
    def _enough_samples(self) -> SamplingConfig:
        if self.importance_samples + self.uniform_samples < 2:
            raise ValueError("sampling.uniform_samples + sampling.importance_samples must be >= 2")
        return self


class GradConfig(StrictModel):
    """SDF gradients."""

    mode: Literal["numerical", "analytic"] = Field(
        "numerical", description="SDF gradients: finite differences (Neuralangelo) or autograd"
    )
    # an int checked below, not Literal[4, 6]: its message says which two values are allowed
    taps: int = Field(4, description="numerical taps: 4 (tetrahedron) or 6 (central, per axis)")
    eps_cells: Positive = Field(
        1.0, description="finite-difference step in cells of the finest active level"
    )
    analytic_impl: Literal["forward", "autograd"] = Field(
        "forward",
        description="analytic mode: forward-mode jets (exact, about 4 forward passes) or "
        "autograd double backward (the reference twin, several times slower)",
    )

    @field_validator("taps")
    @classmethod
    def _four_or_six(cls, taps: int) -> int:
        if taps not in (4, 6):
            raise ValueError("must be 4 or 6")
        return taps


class ScheduleConfig(StrictModel):
    """Coarse-to-fine and warm-up schedules."""

    progressive: bool = Field(
        True, description="coarse-to-fine: activate hash levels progressively"
    )
    start_levels: Count = Field(4, description="hash levels active at step 0 (progressive)")
    level_every: Count = Field(150, description="steps between two level activations (progressive)")
    curvature_warmup: NonNegativeInt = Field(
        300, description="steps of linear curvature-weight warm-up (0 = none)"
    )
    curvature_eps_decay: bool = Field(
        False,
        description="scale the curvature weight by eps / eps(step 0), as Neuralangelo's code does",
    )
    lr_warmup: NonNegativeInt = Field(50, description="steps of linear learning-rate warm-up")
    lr_decay: Literal["cosine", "exponential", "none"] = Field(
        "cosine", description="learning-rate decay after warm-up"
    )
    lr_final: NonNegative = Field(0.1, description="learning-rate scale reached at the last step")


class LossConfig(StrictModel):
    """Loss weights."""

    rgb: Literal["l1", "l2"] = Field("l1", description="photometric loss")
    eikonal_weight: NonNegative = Field(0.1, description="weight of the eikonal loss")
    curvature_weight: NonNegative = Field(
        5e-4, description="weight of the curvature loss (after warm-up)"
    )
    box_points: NonNegativeInt = Field(
        256, description="uniform points in the box per step for the eikonal loss"
    )
    mask_weight: NonNegative = Field(
        0.0, description="weight of a mask BCE on the opacity (0 = no masks, as the paper)"
    )


class OptimConfig(StrictModel):
    """The optimiser."""

    lr_encoding: LearningRate = Field(1e-2, description="learning rate of the hash tables")
    lr_mlp: LearningRate = Field(2e-3, description="learning rate of the SDF and colour MLPs")
    # faster than the MLPs: a slow sky model lets the colour MLP paint the sky on a shell at the
    # box (thin-rods collapsed into one, docs/recon.md)
    lr_background: LearningRate = Field(
        1e-2, description="learning rate of the background model (no weight decay)"
    )
    weight_decay: NonNegative = Field(1e-2, description="AdamW weight decay of the MLPs")
    weight_decay_encoding: NonNegative = Field(
        0.0, description="AdamW weight decay of the hash tables"
    )
    grad_clip: Positive | None = Field(
        None, description="clip the gradient norm (None = no clipping)"
    )
    fused: Annotated[bool, Neutral(False)] = Field(
        True,
        description="AdamW as one fused kernel over all parameters (false: torch's foreach "
        "AdamW, the same update summed in another order)",
    )


class TrainConfig(StrictModel):
    """The training loop."""

    steps: Count = Field(1500, description="number of optimisation steps")
    rays_per_batch: Count = Field(512, description="rays per step")
    error_sampling: Unit = Field(
        0.0,
        description="fraction of each batch drawn in proportion to the rays' last error "
        "(0 = uniform)",
    )
    time_limit_s: Positive | None = Field(
        None, description="stop training after this wall time (None = no limit)"
    )
    log_every: Count = Field(25, description="write log.jsonl every k steps")
    checkpoint_every: Count = Field(
        250, description="write checkpoint.pt every k steps (and at the end)"
    )
    surface_check_every: Count = Field(
        100, description="check every k steps that the SDF still has a surface"
    )
    deterministic: Annotated[bool, Neutral(False)] = Field(
        False,
        description="CUDA: deterministic kernels (torch.use_deterministic_algorithms; the hash "
        "grid's index_add_ backward is not otherwise); the CPU path is deterministic anyway",
    )


class ExtractConfig(StrictModel):
    """Mesh extraction."""

    resolution: Annotated[int, Field(ge=8)] = Field(
        256, description="marching-cubes resolution over the normalised box"
    )
    largest_component: bool = Field(False, description="keep only the largest connected component")
    chunk: Count = Field(65536, description="points per chunk when evaluating the SDF")


class EvalConfig(StrictModel):
    """Held-out evaluation."""

    render_test_views: bool = Field(True, description="render the held-out views for PSNR / SSIM")
    chunk_rays: Count = Field(4096, description="rays per chunk when rendering held-out views")
    test_views: Annotated[Count | None, Neutral(None)] = Field(
        None,
        description="held-out views rendered for PSNR / SSIM: this many, evenly spread over the "
        "dataset's test views (None = all of them)",
    )
    # real captures: the held-out views at full size cost as much as the training (docs/formats.md)
    downscale: Annotated[float, Field(ge=1), Neutral(1.0)] = Field(
        1.0,
        description="render the held-out views this many times smaller than the training images "
        "(their images and masks area-downscaled to match; 1 = the training resolution)",
    )
    geometry_points: Count | None = Field(
        None,
        description="points sampled per surface for the geometry metrics (None = the protocol's)",
    )
    parts: bool = Field(
        True, description="per-part geometry metrics of synthetic scenes (metrics.json 'parts')"
    )
    parts_points: Count = Field(
        200_000, description="points sampled per surface for the per-part metrics"
    )


class CurveConfig(StrictModel):
    """Geometry against training time (recon/curve.py): an output, not a change of the method."""

    enabled: Annotated[bool, Neutral(True)] = Field(
        True, description="score cheap meshes at log-spaced training times (metrics.json 'curve')"
    )
    times: Annotated[tuple[Positive, ...], AS_TUPLE, Neutral(CURVE_TIMES)] = Field(
        CURVE_TIMES, description="training seconds at which a curve point is taken (and at the end)"
    )
    steps: Annotated[tuple[Count, ...], AS_TUPLE, Neutral(())] = Field(
        (),
        description="steps after which a curve point is taken, instead of `times` (reproducible "
        "on any machine; empty = use `times`)",
    )
    resolution: Annotated[int, Field(ge=8), Neutral(128)] = Field(
        128, description="marching-cubes resolution of a curve point's mesh"
    )
    points: Annotated[Count, Neutral(100_000)] = Field(
        100_000, description="points per surface of a curve point (a fixed, seeded GT subset)"
    )


class PriorConfig(StrictModel):
    """MegaSurf (the `MS` variants): the MVS prior, the proposal networks and the two stages."""

    enabled: bool = Field(
        False, description="use the MVS prior: stage 1 (L_prop + curvature), then stage 2"
    )
    stage1_steps: NonNegativeInt = Field(
        300, description="steps of stage 1 (proposal + geometry on the prior)"
    )
    # 0.02 x 2 = 0.04 world units on the bundled scenes, about twice the prior's median error on
    # the dent; 0.01 eroded the surfaces more (docs/recon.md, "MegaSurf")
    epsilon: Positive = Field(
        0.02,
        description="buffer around the prior depth for L_prop and L_nocc, x the bbox's largest "
        "side",
    )
    prop_weight: NonNegative = Field(1.0, description="weight of L_prop (stage 1)")
    # MegaSurf's Eq. 7 has no eikonal term; without one the SDF's gradient norm drifts far from
    # 1 within 100 steps here (docs/recon.md, "MegaSurf"), and stage 2 starts from a broken SDF
    stage1_eikonal: bool = Field(
        True, description="add the eikonal loss to stage 1 (not in MegaSurf's Eq. 7)"
    )
    # the paper gives no weight; at 1 L_nocc erodes every surface the (deep-biased) prior lies
    # behind and the sharpness falls, at 0.1 the dent opens and the faces stay sharp
    nocc_weight: NonNegative = Field(0.1, description="weight of L_nocc (stage 2; 0 = MS-nocc)")
    interlevel_weight: NonNegative = Field(
        1.0, description="stage 2: weight of the proposal networks' interlevel loss (mip-NeRF 360)"
    )
    freeze_proposal: bool = Field(
        False, description="freeze the proposal networks in stage 2 (MS-frozen)"
    )
    proposal_samples: Annotated[
        tuple[Annotated[int, Field(ge=2)], ...], AS_TUPLE, Field(min_length=1)
    ] = Field(
        (64, 32),
        description="samples per ray of each proposal level (the first level is stratified)",
    )
    proposal_levels: Count = Field(5, description="hash levels of each proposal network")
    proposal_finest: Count = Field(
        128, description="finest hash resolution of the proposal networks"
    )
    proposal_log2_table: Annotated[int, Field(ge=1, le=LARGEST_LOG2_TABLE)] = Field(
        14, description="log2 hash-table size of the proposal networks"
    )
    proposal_hidden: Count = Field(16, description="hidden width of the proposal networks' MLP")
    lr_proposal: LearningRate = Field(1e-2, description="learning rate of the proposal networks")
    grid_samples: NonNegativeInt = Field(
        0,
        description="importance samples from the cached SDF grid beside the proposal's, so that "
        "the geometry's own surface is always sampled (0 = the proposal's only, as MegaSurf)",
    )
    mvs_view_every: Count = Field(2, description="MVS reference views: every k-th training view")
    mvs_min_consistent: NonNegativeInt = Field(
        0, description="consistency filter of the MVS depth (0 = off, as MegaSurf)"
    )
    mvs_method: Annotated[Literal["light", "full"], Neutral("light")] = Field(
        "light",
        description="MVS search: MegaSurf's growth from SfM points, or the heavy PatchMatch "
        "baseline (random start, 4 checkerboard sweeps over every pixel; recon/prior/fullpm.py)",
    )
    mvs_patch: Annotated[int, Field(ge=3), Neutral(5)] = Field(
        5, description="MVS: samples per patch side (odd)"
    )
    mvs_dilation: Annotated[Count, Neutral(2)] = Field(
        2, description="MVS: pixels between patch samples"
    )
    mvs_distinct_range: Annotated[NonNegative, Neutral(0.0)] = Field(
        0.0,
        description="MVS depth-uniqueness test: the plane moved +-this x accuracy costs 0.05 "
        "more (0 = off)",
    )
    mvs_sigma_color: Annotated[NonNegative, Neutral(0.0)] = Field(
        0.0,
        description="bilateral NCC in the MVS: colour sigma of the patch weights (grey in "
        "[0, 1]; 0 = plain)",
    )

    @field_validator("mvs_patch")
    @classmethod
    def _odd(cls, patch: int) -> int:
        if patch % 2 == 0:
            raise ValueError("must be odd (the patch is centred on its pixel)")
        return patch


class ModelConfig(StrictModel):
    """How big the model is: the sizes of the config as they are, or chosen from the data
    before training (recon/capacity.py, docs/capacity.md)."""

    size: Literal["manual", "auto"] = Field(
        "manual",
        description="manual: the encoding and colour-grid sizes of the config; auto: finest "
        "resolution, table size and level count of both grids chosen from the training views",
    )
    # a cell finer than about one pixel footprint on the surface is seen by no pixel on its own
    cell_footprints: Positive = Field(
        1.0, description="auto: edge of a finest-level cell in pixel footprints on the surface"
    )
    footprint_quantile: Unit = Field(
        0.5,
        description="auto: quantile over the estimated surface of the finest footprint any "
        "training view gives a point (0.5: the median point)",
    )
    # up to about 16 the grid still holds the exact surface within ~10 % of today's default
    # (fitted directly; at 24 the error is 1.5-1.9x): docs/capacity.md, bench capacity_fit
    table_load: Positive = Field(
        16.0,
        description="auto: finest-level vertices near the estimated surface per hash-table entry",
    )
    level_growth: Annotated[float, Field(gt=1.0)] = Field(
        1.5, description="auto: largest resolution ratio between two neighbouring levels"
    )
    hull_resolution: Annotated[int, Field(ge=8, le=256)] = Field(
        64, description="auto: voxels along the longest side of the visual-hull grid"
    )


class Config(StrictModel):
    """The reconstruction config (`recon-train --set KEY=VALUE`, a matrix's overrides); the
    defaults are Neuralangelo's NG+P."""

    seed: NonNegativeInt = Field(0, description="random seed (initialisation, rays, samples)")
    device: Literal["auto", "cpu", "cuda"] = Field(
        "auto", description="torch device; auto = CUDA when present"
    )
    encoding: EncodingConfig = Field(EncodingConfig(), description="multi-resolution hash encoding")
    sdf: SDFConfig = Field(SDFConfig(), description="SDF MLP")
    color: ColorConfig = Field(ColorConfig(), description="colour MLP (IDR mode)")
    background: BackgroundConfig = Field(BackgroundConfig(), description="background model")
    render: RenderConfig = Field(RenderConfig(), description="volume rendering")
    sampling: SamplingConfig = Field(SamplingConfig(), description="samples along rays")
    grad: GradConfig = Field(GradConfig(), description="SDF gradients")
    schedule: ScheduleConfig = Field(
        ScheduleConfig(), description="coarse-to-fine and warm-up schedules"
    )
    loss: LossConfig = Field(LossConfig(), description="loss weights")
    optim: OptimConfig = Field(OptimConfig(), description="optimiser")
    train: TrainConfig = Field(TrainConfig(), description="training loop")
    extract: ExtractConfig = Field(ExtractConfig(), description="mesh extraction")
    eval: EvalConfig = Field(EvalConfig(), description="held-out evaluation")
    # an output, not a change of the method: neutral at its defaults
    curve: Annotated[CurveConfig, Neutral(CurveConfig())] = Field(
        CurveConfig(), description="geometry against training time"
    )
    # the whole section is neutral at its defaults: runs made before MegaSurf keep their ids
    prior: Annotated[PriorConfig, Neutral(PriorConfig())] = Field(
        PriorConfig(), description="MegaSurf's MVS prior"
    )
    # neutral at its defaults (the sizes of the config): runs made before it keep their ids
    model: Annotated[ModelConfig, Neutral(ModelConfig())] = Field(
        ModelConfig(), description="the model's size: as configured, or chosen from the data"
    )

    @model_validator(mode="after")
    def _one_source_of_sizes(self) -> Config:
        if self.model.size == "auto" and _auto_conflicts(self):
            raise ValueError(
                f"{', '.join(_auto_conflicts(self))} conflicts with model.size=auto, which picks "
                "these sizes from the data; drop one of them"
            )
        if self.model.size == "manual" and _manual_with_rule_settings(self):
            raise ValueError(
                f"{', '.join(_manual_with_rule_settings(self))} has no effect with "
                "model.size=manual; add model.size=auto or drop it"
            )
        return self

    @model_validator(mode="after")
    def _prior_samples_with_proposals(self) -> Config:
        if self.prior.enabled and self.sampling.mode != "proposal":
            raise ValueError(
                "prior.enabled needs sampling.mode=proposal (MegaSurf samples with proposal "
                "networks)"
            )
        return self


# The sizes model.size=auto picks (recon/capacity.py): setting one as well would be overwritten
AUTO_SIZED = {
    "encoding": ("levels", "log2_table_size", "finest_resolution"),
    "color": ("grid_levels", "grid_log2_table_size", "grid_finest_resolution"),
}


def _auto_conflicts(cfg: Config) -> list[str]:
    """The `section.key=value` settings that model.size=auto would overwrite: sizes it picks
    that differ from their defaults (color.grid_levels=0, no appearance grid, is kept)."""
    out = []
    for section, keys in AUTO_SIZED.items():
        sub = getattr(cfg, section)
        for key in keys:
            value, default = getattr(sub, key), type(sub).model_fields[key].default
            if value != default and not (key == "grid_levels" and value == 0):
                out.append(f"{section}.{key}={value}")
    return out


def _manual_with_rule_settings(cfg: Config) -> list[str]:
    """The model.* rule settings that differ from their defaults while model.size=manual."""
    fields = ModelConfig.model_fields
    return [
        f"model.{k}={getattr(cfg.model, k)}"
        for k in fields
        if k != "size" and getattr(cfg.model, k) != fields[k].default
    ]


# The variants (their pinned meanings are in README.md): each is exactly these overrides.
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
    """The default config (NG+P) with dotted overrides; raises ConfigError on a bad key or value.

    >>> make_config({"grad.mode": "analytic"}).grad.mode
    'analytic'
    """
    return apply_overrides(Config(), overrides)
