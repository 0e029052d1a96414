"""The matrix YAML's schema (pydantic): every key with its type and rule, checked all at once so
that each problem is reported with its YAML path. ablations/matrix/model.py reads a file through it
into the `Matrix` the harness uses; docs/config.md lists the schema (generated from it).
"""

from __future__ import annotations

import hashlib
import json
import math
import re
from typing import Annotated, Any, Literal

from pydantic import (
    AfterValidator,
    BeforeValidator,
    Field,
    ValidationInfo,
    field_validator,
    model_validator,
)

from ablations.matrix.methods import CommandMethod
from eval.metadata import COST_METRICS, METRICS
from schema import (
    AS_TUPLE,
    Count,
    Explain,
    Positive,
    StrictModel,
    did_you_mean,
    flatten,
    located,
)

__all__ = ["MatrixFile", "SceneItem", "ImageItem", "PicturesEntry", "TableEntry", "GT_FILES"]
__all__ += ["PLOTS", "DEFAULT_COST", "scene_key", "stress_key", "table_columns"]

GT_FILES = ("points", "mesh", "obs_mask", "plane")  # a dataset entry's `gt:` keys
PLOTS = ("time", "params", "seeds", "curves")
DEFAULT_COST = ("train_s", "extract_s", "steps_per_s", "params", "peak_mem_mb")
# kind capacity: the accuracy metric comes first (default: the matrix's first accuracy metric)
CAPACITY_COST = ("params", "train_s", "peak_mem_mb")
_NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.\-]*$")
_ID_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9+_.\-]*$")


def scene_key(name: str, overrides: dict[str, Any]) -> str:
    """A scene's unique, file-name-safe key: its name, plus a short hash when overridden."""
    if not overrides:
        return name
    blob = json.dumps(overrides, sort_keys=True, default=str).encode()
    return f"{name}-{hashlib.sha256(blob).hexdigest()[:8]}"


def _none_as_empty(v: Any) -> Any:
    return {} if v is None else v  # `base:` with nothing after it is an empty mapping


def _no_seed(overrides: dict[str, Any]) -> dict[str, Any]:
    flat = flatten(overrides)
    if "seed" in flat:
        raise ValueError("'seed' comes from the matrix's `seeds` list; remove it here")
    return flat


Overrides = Annotated[dict[str, Any], BeforeValidator(_none_as_empty), AfterValidator(_no_seed)]


def _folder_name(name: str) -> str:
    if not _NAME_RE.match(name):
        raise ValueError(
            f"{name!r} must be a word of letters, digits, '_', '.', '-' (a folder name)"
        )
    return name


def _variant_id(vid: str) -> str:
    if not _ID_RE.match(vid):
        raise ValueError(f"{vid!r}: needs an id of letters, digits, '+', '_', '.', '-'")
    return vid


def _table_name(name: str) -> str:
    if not _NAME_RE.match(name):
        raise ValueError(f"{name!r}: needs a unique file-name-safe name")
    return name


def _label(label: str) -> str:
    if not label.strip():
        raise ValueError(f"expected a non-empty string, got {label!r}")
    return label


def _known(names: dict | tuple, what: str) -> AfterValidator:
    def check(name: str) -> str:
        if name not in names:
            raise ValueError(f"unknown {what} {name!r}.{did_you_mean(name, list(names))}")
        return name

    return AfterValidator(check)


Metric = Annotated[str, _known({**METRICS, **COST_METRICS}, "metric")]


def _nonzero(vec: tuple[float, float, float]) -> tuple[float, float, float]:
    if not any(vec):
        raise ValueError(f"expected three numbers, not all zero, got {list(vec)}")
    return vec


Direction = Annotated[
    tuple[float, float, float],
    AS_TUPLE,
    Explain("expected three numbers, not all zero"),
    AfterValidator(_nonzero),
]


class VariantEntry(StrictModel):
    """One row of the tables: a variant of the core as config overrides, or another method
    run as a command (`method`, docs/methods.md)."""

    id: Annotated[str, AfterValidator(_variant_id)] = Field(
        description="unique; used by --only and the charts ([A-Za-z0-9+_.-])"
    )
    label: Annotated[str, AfterValidator(_label)] | None = Field(
        None, description="table row name (default: the id)"
    )
    overrides: Overrides = Field({}, description="this variant's config overrides (dotted keys)")
    method: CommandMethod | None = Field(
        None,
        description="another program instead of the reconstruction core (docs/methods.md): "
        "{kind: command, run, format, mesh, version, timeout_s}",
    )

    @model_validator(mode="after")
    def _method_or_overrides(self) -> VariantEntry:
        if self.method is not None and self.overrides:
            raise ValueError(
                "a variant with a `method` takes no `overrides` (they are the core's config; "
                "put the method's settings in its command)"
            )
        return self


def _scene_name_only(v: Any) -> Any:
    return {"name": v} if isinstance(v, str) else v  # `- csg-object` is {name: csg-object}


class ImageItem(StrictModel):
    """How a dataset entry's images are read (data.load_dataset's options)."""

    downscale: Annotated[float, Field(ge=1)] = Field(
        1.0,
        description="read the images and masks this many times smaller (area filter; the "
        "intrinsics scaled to match), e.g. 4 for DTU's 1600x1200",
    )
    max_side: Count | None = Field(
        None, description="and at most this many pixels on the longer side (null: no cap)"
    )


class GtItem(StrictModel):
    """A dataset entry's ground truth (files, relative like `data`)."""

    points: str | None = Field(
        None, description="GT points (.ply), e.g. DTU's Points/stl/stl024_total.ply (mm)"
    )
    mesh: str | None = Field(None, description="a GT mesh instead of points")
    obs_mask: str | None = Field(
        None, description="protocol dtu: the observation mask, e.g. ObsMask/ObsMask24_10.mat"
    )
    plane: str | None = Field(None, description="protocol dtu: the ground plane, e.g. Plane24.mat")

    @model_validator(mode="after")
    def _points_or_mesh(self) -> GtItem:
        if self.points is not None and self.mesh is not None:
            raise located(("mesh",), "give `points` or `mesh`, not both")
        if self.points is None and self.mesh is None:
            raise ValueError("needs `points` or `mesh` (the ground truth to measure against)")
        return self


# the eval protocols a dataset's GT can be measured with (synthetic-obs needs a scene)
DataProtocol = Literal["synthetic", "dtu", "tnt", "urban"]


class SceneItem(StrictModel):
    """A scene: a bundled scene name, or this mapping (with `data`: a dataset folder)."""

    name: str = Field(description="a bundled scene name (`synth list`), or a dataset entry's name")
    overrides: Overrides = Field(
        {}, description="scene overrides (dotted keys), e.g. {image.width: 64}"
    )
    label: str | None = Field(
        None, description="display name (default: the name, or its key when two share it)"
    )
    data: str | None = Field(
        None,
        description="a dataset folder (IDR/NeuS, NeRF or COLMAP) instead of a bundled scene: "
        "relative to the matrix file's folder or to $SURFBENCH_DATA",
    )
    format: Literal["idr", "nerf", "colmap"] | None = Field(
        None, description="the dataset's layout (null: detected)"
    )
    image: ImageItem | None = Field(None, description="how the dataset's images are read")
    protocol: DataProtocol | None = Field(
        None, description="the eval protocol of the dataset's `gt` (default synthetic)"
    )
    gt: GtItem | None = Field(None, description="the dataset's ground truth, if any")

    @model_validator(mode="after")
    def _dataset_keys(self) -> SceneItem:
        own = ("format", "image", "protocol", "gt")
        if self.data is None:
            given = [k for k in own if getattr(self, k) is not None]
            if given:
                raise located((given[0],), "applies to a dataset entry only (one with `data`)")
            return self
        try:
            _folder_name(self.name)  # a dataset entry's name is its key in file names
        except ValueError as e:
            raise located(("name",), str(e)) from None
        if self.overrides:
            raise located(("overrides",), "a dataset entry takes `image`, not scene overrides")
        if self.protocol == "dtu" and (self.gt is None or self.gt.points is None):
            raise located(("gt",), "protocol dtu needs gt.points (DTU's stl###_total.ply)")
        gt = self.gt
        if gt is not None and self.protocol != "dtu":
            extra = [k for k in ("obs_mask", "plane") if getattr(gt, k) is not None]
            if extra:
                raise located(("gt", extra[0]), "belongs to protocol dtu (set protocol: dtu)")
        return self


class TableEntry(StrictModel):
    """One table of the report."""

    name: Annotated[str, AfterValidator(_table_name)] = Field(
        description="unique, file-name-safe: tables/NAME.md, .tex, .csv"
    )
    kind: Literal["metrics", "cost", "capacity"] = Field(
        "metrics",
        description="accuracy metrics, cost figures, or capacity: per scene the smallest model "
        "(by params) within `within_pct` of the best value of its first metric",
    )
    metrics: (
        Annotated[
            tuple[Metric, ...],
            AS_TUPLE,
            Explain("expected a non-empty list of metrics"),
            Field(min_length=1),
        ]
        | None
    ) = Field(
        None,
        description="its columns (default: the matrix's metrics; kind cost: train_s, extract_s, "
        "steps_per_s, params, peak_mem_mb; kind capacity: the matrix's first accuracy metric, "
        "params, train_s, peak_mem_mb)",
    )
    delta: Annotated[tuple[str, ...], AS_TUPLE] | None = Field(
        None,
        description="metrics with a Δ-vs-reference column (default: the first metric; kind "
        "cost and capacity: none)",
    )
    within_pct: Positive = Field(
        5.0, description="kind capacity: how far from the best value a model still counts (%)"
    )


class ChartsEntry(StrictModel):
    """The charts."""

    metric: Annotated[str, _known(METRICS, "metric")] | None = Field(
        None, description="y axis (default: the first geometry or image metric of `metrics`)"
    )
    plots: Annotated[tuple[Annotated[str, _known(PLOTS, "plot")], ...], AS_TUPLE] | None = Field(
        None, description="which charts (default: time, params, seeds, curves; [] for none)"
    )


class ViewEntry(StrictModel):
    """One viewpoint of a scene's error pictures."""

    label: str = Field("view", description="what the view shows, e.g. 'the dent from above'")
    direction: Direction = Field(
        (1.0, -1.2, 0.8), description="from the object centre towards the camera"
    )
    up: Direction = Field((0.0, 0.0, 1.0), description="the camera's up direction")


class PicturesEntry(StrictModel):
    """The side-by-side pictures of the meshes."""

    size: Annotated[int, Field(ge=16, le=2048), Explain("expected an integer in [16, 2048]")] = (
        Field(256, description="pixels per panel (square)")
    )
    direction: Direction = Field(
        (1.0, -1.2, 0.8), description="from the object centre towards the camera"
    )
    up: Direction = Field((0.0, 0.0, 1.0), description="the camera's up direction")
    views: dict[str, Annotated[tuple[ViewEntry, ...], AS_TUPLE, Field(min_length=1)]] = Field(
        {},
        description="per scene name: the error pictures' viewpoints (default: "
        "ablations/report/views.py for the bundled scenes, else `direction`)",
    )


def _distinct_levels(levels: tuple) -> tuple:
    if len(set(map(repr, levels))) != len(levels):
        raise ValueError(f"levels {list(levels)} repeat a value")
    return levels


def _level(value: Any) -> Any:
    ok = (
        value is None
        or isinstance(value, str)
        or (
            isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
        )
    )
    if not ok:
        raise ValueError(f"expected a finite number, a name or null, got {value!r}")
    return value


Level = Annotated[Any, AfterValidator(_level)]
StressLevels = Annotated[
    tuple[Level, ...],
    AS_TUPLE,
    Field(min_length=2),
    AfterValidator(_distinct_levels),
    Explain("expected a list of at least 2 levels: the clean value, then the stressed ones"),
]
_AXIS_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*$")


def stress_key(axis: str) -> str:
    """The scene key of a stress axis: a bare name is a key of the scene's `stress` section."""
    return axis if "." in axis else f"stress.{axis}"


class MatrixFile(StrictModel):
    """An ablation matrix file (ablations/matrices/*.yaml): variants × scenes × seeds, and what
    the report shows."""

    name: Annotated[str, AfterValidator(_folder_name)] = Field(
        description="a folder name ([A-Za-z0-9_.-]): the default output is reports/NAME/"
    )
    description: str | None = Field(None, description="shown in the report")
    base: Overrides = Field({}, description="config overrides for every variant (dotted keys)")
    variants: Annotated[
        tuple[Annotated[VariantEntry, BeforeValidator(_none_as_empty)], ...],
        AS_TUPLE,
        Field(min_length=1),
        Explain("expected a non-empty list of {id, label, overrides}"),
    ] = Field(description="the rows of the tables")
    reference: str | None = Field(None, description="the Δ row's id (default: the first variant)")
    scenes: Annotated[
        tuple[Annotated[SceneItem, BeforeValidator(_scene_name_only)], ...],
        AS_TUPLE,
        Field(min_length=1),
        Explain("expected a non-empty list of scene names or {name, overrides}"),
    ] = Field(description="scene names, or {name, overrides, label}")
    seeds: Annotated[
        tuple[Annotated[int, Field(ge=0)], ...],
        AS_TUPLE,
        Field(min_length=1),
        Explain("expected a non-empty list of integers >= 0"),
    ] = Field(description="distinct integers: each run's `seed`")
    metrics: Annotated[
        tuple[Metric, ...],
        AS_TUPLE,
        Field(min_length=1),
        Explain("expected a non-empty list of metrics"),
    ] = Field(description="names of eval/metadata.py METRICS or COST_METRICS")
    timeout_s: Annotated[
        Positive | None, Explain("expected a positive number of seconds (or null)")
    ] = Field(None, description="per run (null: none)")
    tables: (
        Annotated[
            tuple[TableEntry, ...],
            AS_TUPLE,
            Field(min_length=1),
            Explain("expected a non-empty list of {name, kind, metrics, delta, within_pct}"),
        ]
        | None
    ) = Field(None, description="default: [{name: main, kind: metrics}, {name: cost, kind: cost}]")
    charts: Annotated[ChartsEntry, BeforeValidator(_none_as_empty)] = Field(
        ChartsEntry(), description="the charts"
    )
    pictures: Annotated[PicturesEntry, BeforeValidator(_none_as_empty)] = Field(
        PicturesEntry(), description="the pictures"
    )
    time_to: dict[str, Annotated[tuple[Positive, ...], AS_TUPLE, Field(min_length=1)]] = Field(
        {},
        description="per scene name: the chamfer targets of the time-to-reach table (default: "
        "quantiles of the reference's final chamfer)",
    )
    budgets: Annotated[
        tuple[Annotated[int, Field(ge=1)], ...],
        AS_TUPLE,
        Explain("expected a list of step counts >= 1"),
    ] = Field(
        (),
        description="training budgets (steps): each of the core's variants runs at each one, "
        'its schedules scaled with it (docs/ablations.md, "Budgets"); empty: the config\'s '
        "own",
    )
    stress: dict[str, StressLevels] = Field(
        {},
        description="stress axes: scene key (bare names are under `stress.`) -> levels, the "
        "first the scene's clean value; each other level is one run per variant and seed, one "
        "axis at a time (docs/stress.md)",
    )

    @field_validator("stress")
    @classmethod
    def _stress_keys(cls, axes: dict[str, tuple]) -> dict[str, tuple]:
        for name in axes:
            if not _AXIS_RE.match(name):
                raise ValueError(f"stress axis {name!r}: expected a dotted scene key")
        keys = [stress_key(n) for n in axes]
        dup = next((k for k in keys if keys.count(k) > 1), None)
        if dup is not None:
            raise ValueError(f"stress axis {dup!r} is given twice")
        return axes

    @field_validator("variants")
    @classmethod
    def _unique_ids(cls, variants: tuple[VariantEntry, ...]) -> tuple[VariantEntry, ...]:
        seen: dict[str, int] = {}
        for i, v in enumerate(variants):
            if v.id in seen:
                raise located((i, "id"), f"duplicate id {v.id!r} (also variants[{seen[v.id]}])")
            seen[v.id] = i
        return variants

    @field_validator("reference")
    @classmethod
    def _names_a_variant(cls, ref: str | None, info: ValidationInfo) -> str | None:
        ids = [v.id for v in info.data.get("variants", ())]
        if ref is not None and ids and ref not in ids:
            raise ValueError(f"no variant has the id {ref!r}.{did_you_mean(ref, ids)}")
        return ref

    @field_validator("scenes")
    @classmethod
    def _unique_scenes(cls, scenes: tuple[SceneItem, ...]) -> tuple[SceneItem, ...]:
        keys: dict[str, int] = {}
        for j, s in enumerate(scenes):
            key = scene_key(s.name, s.overrides)
            if key in keys:
                raise located(
                    (j,), f"duplicate of scenes[{keys[key]}] ({s.name!r}, same overrides)"
                )
            keys[key] = j
        return scenes

    @field_validator("time_to")
    @classmethod
    def _time_to_scenes(cls, time_to: dict, info: ValidationInfo) -> dict:
        _known_scene_names(time_to, info)
        return time_to

    @field_validator("pictures")
    @classmethod
    def _view_scenes(cls, pictures: PicturesEntry, info: ValidationInfo) -> PicturesEntry:
        _known_scene_names(pictures.views, info, ("views",))
        return pictures

    @field_validator("budgets")
    @classmethod
    def _distinct_budgets(cls, budgets: tuple[int, ...]) -> tuple[int, ...]:
        if len(set(budgets)) != len(budgets):
            raise ValueError(f"budgets {list(budgets)} repeat a value")
        return budgets

    @field_validator("seeds")
    @classmethod
    def _distinct(cls, seeds: tuple[int, ...]) -> tuple[int, ...]:
        if len(set(seeds)) != len(seeds):
            raise ValueError(f"duplicate seeds in {list(seeds)}")
        return seeds

    @field_validator("tables")
    @classmethod
    def _tables(cls, tables: tuple[TableEntry, ...] | None, info: ValidationInfo) -> Any:
        names: set[str] = set()
        for i, t in enumerate(tables or ()):
            if t.name in names:
                raise located((i, "name"), f"{t.name!r}: needs a unique file-name-safe name")
            names.add(t.name)
            cols = table_columns(t, info.data.get("metrics"))
            if t.kind == "capacity" and cols is None and info.data.get("metrics") is not None:
                raise located((i, "metrics"), "a capacity table needs an accuracy metric")
            if t.kind == "capacity" and cols is not None:
                _capacity_columns(i, t, cols)
            if cols is not None and t.delta is not None and any(m not in cols for m in t.delta):
                raise located(
                    (i, "delta"),
                    f"{list(t.delta)!r}: expected a list of this table's metrics {cols}",
                )
        return tables


def _known_scene_names(by_scene: dict, info: ValidationInfo, at: tuple = ()) -> None:
    """A mapping keyed by scene names may only name the matrix's scenes."""
    names = sorted({s.name for s in info.data.get("scenes", ())})
    for k in by_scene:
        if names and k not in names:
            raise located(
                (*at, k), f"no scene of the matrix is named {k!r}.{did_you_mean(str(k), names)}"
            )


def _capacity_columns(i: int, t: TableEntry, cols: tuple[str, ...]) -> None:
    """A capacity table ranks by its first metric (an accuracy metric) and sizes by params."""
    if cols[0] not in METRICS:
        raise located((i, "metrics"), f"{list(cols)!r}: the first must be an accuracy metric")
    if "params" not in cols:
        raise located((i, "metrics"), f"{list(cols)!r}: a capacity table needs params")
    if t.delta:
        raise located((i, "delta"), "a capacity table has no Δ columns; remove delta")


def table_columns(t: TableEntry, metrics: tuple[str, ...] | None) -> tuple[str, ...] | None:
    """A table's metrics (None while the matrix's own metrics are not valid)."""
    if t.metrics is not None:
        return t.metrics
    if t.kind == "cost":
        return DEFAULT_COST
    if metrics is None:
        return None
    if t.kind == "capacity":
        first = next((x for x in metrics if x in METRICS), None)
        return None if first is None else (first, *CAPACITY_COST)
    return metrics
