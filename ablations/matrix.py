"""The ablation matrix file: schema, parsing and structural validation.

A matrix YAML lists `name`, `description`, `base` (overrides for every variant), `variants`
(`id`, `label`, `overrides`), `reference` (the Δ row), `scenes` (a name or {name, overrides,
label}, or a dataset entry {name, data, format, image, protocol, gt}), `seeds`, `metrics`,
`timeout_s`, `tables`, `charts`, `pictures` and `time_to`. A dataset entry's paths are relative
to the matrix file's folder or to $SURFBENCH_DATA (`DataSource`). Every
problem is reported with its YAML path (`variants[3].overrides: ...`, 0-based indices) and the
file name, all at once, before anything runs. Checks that need the trainer (config keys, scene
names) live in `ablations.plan`. The schema is documented in docs/ablations.md.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Literal

import yaml
from pydantic import (
    AfterValidator,
    BeforeValidator,
    Field,
    ValidationInfo,
    field_validator,
    model_validator,
)
from pydantic import ValidationError as _PydanticError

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
from schema import problems as _problems

__all__ = [
    "MatrixError",
    "MatrixFile",
    "Variant",
    "SceneEntry",
    "DataSource",
    "DATA_ENV",
    "GT_FILES",
    "TableSpec",
    "ChartSpec",
    "PictureSpec",
    "ViewSpec",
    "Matrix",
    "BUNDLED_DIR",
    "PLOTS",
    "bundled_matrices",
    "resolve_matrix_path",
    "parse_matrix",
    "flatten_overrides",
    "did_you_mean",
]

BUNDLED_DIR = Path(__file__).parent / "matrices"
DATA_ENV = "SURFBENCH_DATA"  # the folder that relative `data:` and `gt:` paths may also be under
GT_FILES = ("points", "mesh", "obs_mask", "plane")  # a dataset entry's `gt:` keys
PLOTS = ("time", "params", "seeds", "curves")
DEFAULT_COST = ("train_s", "extract_s", "steps_per_s", "params", "peak_mem_mb")
# kind capacity: the accuracy metric comes first (default: the matrix's first accuracy metric)
CAPACITY_COST = ("params", "train_s", "peak_mem_mb")
_NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.\-]*$")
_ID_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9+_.\-]*$")
flatten_overrides = flatten  # {"a": {"b": 1}, "c.d": 2} -> {"a.b": 1, "c.d": 2}


class MatrixError(ValueError):
    """Problems in a matrix file; each line names the file and the YAML path."""

    def __init__(self, file: str, problems: list[str]):
        self.file = file
        self.problems = list(problems)
        super().__init__("\n".join(f"{file}: {p}" for p in self.problems))


# --- the file's schema: docs/config.md lists it; validation reports every problem at once ---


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
    """One row of the tables: a variant of the method, as config overrides."""

    id: Annotated[str, AfterValidator(_variant_id)] = Field(
        description="unique; used by --only and the charts ([A-Za-z0-9+_.-])"
    )
    label: Annotated[str, AfterValidator(_label)] | None = Field(
        None, description="table row name (default: the id)"
    )
    overrides: Overrides = Field({}, description="this variant's config overrides (dotted keys)")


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
            key = _scene_key(s.name, s.overrides)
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
            cols = _table_columns(t, info.data.get("metrics"))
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


def _table_columns(t: TableEntry, metrics: tuple[str, ...] | None) -> tuple[str, ...] | None:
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


# --- what the rest of the harness reads ---


@dataclass(frozen=True)
class Variant:
    id: str
    label: str
    overrides: dict[str, Any]  # the variant's own overrides (dotted keys)
    index: int  # position in the file, for error paths


@dataclass(frozen=True)
class DataSource:
    """A dataset entry's data: the folder and GT files found (None: not found, with the places
    looked in), and how to read and measure it."""

    given: str  # `data:` as written
    path: Path | None  # the folder, None when it is in none of `tried`
    tried: tuple[Path, ...]
    format: str | None  # None: detected
    downscale: float
    max_side: int | None
    protocol: str
    gt: dict[str, Path | None]  # GT_FILES key -> file (None: not found), for the keys given
    gt_tried: dict[str, tuple[Path, ...]]

    def missing(self) -> list[str]:
        """One line per folder or file that is not there, naming where it was looked for."""
        out = []
        if self.path is None:
            out.append(f"data {self.given!r}: no such folder ({_looked(self.tried)})")
        for k, p in self.gt.items():
            if p is None:
                out.append(f"gt.{k}: no such file ({_looked(self.gt_tried[k])})")
        return out

    def read_options(self) -> dict[str, Any]:
        """data.load_dataset's keyword arguments."""
        return {"fmt": self.format, "downscale": self.downscale, "max_side": self.max_side}


@dataclass(frozen=True)
class SceneEntry:
    name: str
    overrides: dict[str, Any]  # scene overrides (dotted keys), e.g. {"image.width": 64}
    key: str  # unique, file-name-safe: the name, plus a short hash when overridden
    label: str  # display name in tables and pictures
    index: int
    data: DataSource | None = None  # a dataset entry's data; None for a bundled scene


@dataclass(frozen=True)
class TableSpec:
    name: str
    kind: str  # "metrics" | "cost" | "capacity"
    metrics: tuple[str, ...]
    delta: tuple[str, ...]  # metrics that get a Δ-vs-reference column (relative, %)
    within_pct: float = 5.0  # kind capacity: how far from the best a model still counts


@dataclass(frozen=True)
class ChartSpec:
    metric: str  # the accuracy metric on the y axis
    plots: tuple[str, ...]


@dataclass(frozen=True)
class ViewSpec:
    label: str  # what the view shows, e.g. "the dent and the handle from above"
    direction: tuple[float, float, float]  # from the object centre towards the camera
    up: tuple[float, float, float]


@dataclass(frozen=True)
class PictureSpec:
    size: int  # pixels per panel (square)
    direction: tuple[float, float, float]  # from the object centre towards the camera
    up: tuple[float, float, float]
    # per scene name: the error pictures' viewpoints (absent: the report's defaults)
    views: dict[str, tuple[ViewSpec, ...]] = field(default_factory=dict)


@dataclass(frozen=True)
class Matrix:
    path: Path
    text: str
    hash: str  # sha256 of the file bytes, 16 hex digits
    name: str
    description: str
    base: dict[str, Any]
    variants: tuple[Variant, ...]
    reference: str
    scenes: tuple[SceneEntry, ...]
    seeds: tuple[int, ...]
    metrics: tuple[str, ...]
    timeout_s: float | None
    tables: tuple[TableSpec, ...]
    charts: ChartSpec
    pictures: PictureSpec
    # per scene name: the chamfer targets of the "time to reach" table (absent: the default)
    time_to: dict[str, tuple[float, ...]] = field(default_factory=dict)

    def variant(self, vid: str) -> Variant:
        return next(v for v in self.variants if v.id == vid)


def bundled_matrices() -> list[str]:
    return sorted(p.stem for p in BUNDLED_DIR.glob("*.yaml"))


def resolve_matrix_path(arg: str | Path) -> Path:
    """An existing file as given, else a bare name (with or without .yaml) in the bundled dir."""
    p = Path(arg)
    if p.is_file():
        return p
    if len(p.parts) == 1:
        name = p.name if p.suffix in (".yaml", ".yml") else f"{p.name}.yaml"
        if (BUNDLED_DIR / name).is_file():
            return BUNDLED_DIR / name
    known = ", ".join(bundled_matrices())
    raise MatrixError(str(arg), [f"no such matrix file; bundled matrices: {known}"])


def _scene_key(name: str, overrides: dict[str, Any]) -> str:
    if not overrides:
        return name
    blob = json.dumps(overrides, sort_keys=True, default=str).encode()
    return f"{name}-{hashlib.sha256(blob).hexdigest()[:8]}"


def _problem_line(p: Any) -> str:
    path = p.path or "(top level)"
    if p.kind == "unknown":
        return f"{path}: unknown key {p.key!r}.{did_you_mean(p.key, p.choices)}"
    if p.kind == "missing":
        return f"{path}: missing (required)"
    return f"{path}: {p.text}"


def parse_matrix(path: Path) -> Matrix:
    """Read and structurally validate a matrix file; raises MatrixError listing every problem."""
    try:
        text = path.read_text()
    except OSError as e:
        raise MatrixError(str(path), [f"cannot read the file ({e.strerror})"]) from e
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as e:
        raise MatrixError(str(path), [f"not valid YAML: {e}".replace("\n", " ")]) from e
    try:
        f = MatrixFile.model_validate(data)
    except _PydanticError as e:
        raise MatrixError(
            str(path), [_problem_line(p) for p in _problems(e, MatrixFile, data)]
        ) from None
    names = [s.name for s in f.scenes]
    scenes = []
    for j, s in enumerate(f.scenes):
        key = _scene_key(s.name, s.overrides)
        label = s.label if s.label is not None else (s.name if names.count(s.name) == 1 else key)
        data = _data_source(s, path.parent) if s.data is not None else None
        scenes.append(SceneEntry(s.name, s.overrides, key, label, j, data))
    return Matrix(
        path=path, text=text, hash=hashlib.sha256(text.encode()).hexdigest()[:16], name=f.name,
        description=f.description or "", base=f.base,
        variants=tuple(
            Variant(v.id, v.label or v.id, v.overrides, i) for i, v in enumerate(f.variants)
        ),
        reference=f.reference or f.variants[0].id, scenes=tuple(scenes), seeds=f.seeds,
        metrics=f.metrics, timeout_s=f.timeout_s, tables=_tables(f), charts=_charts(f),
        pictures=_pictures(f.pictures), time_to={k: tuple(v) for k, v in f.time_to.items()},
    )  # fmt: skip


def _candidates(given: str, matrix_dir: Path) -> tuple[Path, ...]:
    """Where a relative path may be: beside the matrix file, then under $SURFBENCH_DATA."""
    p = Path(given).expanduser()
    if p.is_absolute():
        return (p,)
    roots = [matrix_dir] + ([Path(os.environ[DATA_ENV])] if os.environ.get(DATA_ENV) else [])
    return tuple(root / p for root in roots)


def _looked(tried: tuple[Path, ...]) -> str:
    where = ", ".join(str(p) for p in tried)
    unset = "" if os.environ.get(DATA_ENV) or len(tried) != 1 else f"; ${DATA_ENV} is not set"
    return f"looked in {where}{unset}"


def _data_source(s: SceneItem, matrix_dir: Path) -> DataSource:
    tried = _candidates(str(s.data), matrix_dir)
    folder = next((p.resolve() for p in tried if p.is_dir()), None)
    gt, gt_tried = {}, {}
    for k in GT_FILES:
        given = getattr(s.gt, k) if s.gt is not None else None
        if given is not None:
            gt_tried[k] = _candidates(given, matrix_dir)
            gt[k] = next((p.resolve() for p in gt_tried[k] if p.is_file()), None)
    image = s.image or ImageItem()
    return DataSource(
        given=str(s.data), path=folder, tried=tried, format=s.format, downscale=image.downscale,
        max_side=image.max_side, protocol=s.protocol or "synthetic", gt=gt, gt_tried=gt_tried,
    )  # fmt: skip


def _tables(f: MatrixFile) -> tuple[TableSpec, ...]:
    if f.tables is None:
        main = TableSpec("main", "metrics", f.metrics, f.metrics[:1])
        return (main, TableSpec("cost", "cost", DEFAULT_COST, ()))
    out = []
    for t in f.tables:
        cols = _table_columns(t, f.metrics)
        delta = t.delta if t.delta is not None else (cols[:1] if t.kind == "metrics" else ())
        out.append(TableSpec(t.name, t.kind, cols, tuple(delta), t.within_pct))
    return tuple(out)


def _pictures(p: PicturesEntry) -> PictureSpec:
    views = {
        name: tuple(ViewSpec(v.label, v.direction, v.up) for v in vs)
        for name, vs in p.views.items()
    }
    return PictureSpec(p.size, p.direction, p.up, views)


def _charts(f: MatrixFile) -> ChartSpec:
    metric = f.charts.metric or next((m for m in f.metrics if m in METRICS), "chamfer")
    plots = f.charts.plots if f.charts.plots is not None else PLOTS
    return ChartSpec(metric, tuple(plots))
