"""The ablation matrix file: reading it (its schema is ablations/matrix/file.py) into the
`Matrix` the rest of the harness uses.

A matrix YAML lists `name`, `description`, `base` (overrides for every variant), `variants`
(`id`, `label`, `overrides`), `reference` (the Δ row), `scenes` (a name or {name, overrides,
label}, or a dataset entry {name, data, format, image, protocol, gt}), `seeds`, `metrics`,
`timeout_s`, `tables`, `charts`, `pictures` and `time_to`. A dataset entry's paths are relative
to the matrix file's folder or to $SURFBENCH_DATA (`DataSource`). Every
problem is reported with its YAML path (`variants[3].overrides: ...`, 0-based indices) and the
file name, all at once, before anything runs. Checks that need the trainer (config keys, scene
names) live in `ablations.matrix.plan`. The schema is documented in docs/ablations.md.
"""

from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from pydantic import ValidationError as _PydanticError

from ablations.matrix.file import (
    DEFAULT_COST,
    GT_FILES,
    PLOTS,
    ImageItem,
    MatrixFile,
    PicturesEntry,
    SceneItem,
    scene_key,
    stress_key,
    table_columns,
)
from ablations.matrix.methods import CommandMethod
from eval.metadata import METRICS
from schema import (
    did_you_mean,
    flatten,
)
from schema import problems as _problems

__all__ = [
    "MatrixError",
    "Variant",
    "SceneEntry",
    "DataSource",
    "DATA_ENV",
    "TableSpec",
    "ChartSpec",
    "PictureSpec",
    "ViewSpec",
    "StressAxis",
    "StressPoint",
    "Matrix",
    "BUNDLED_DIR",
    "bundled_matrices",
    "resolve_matrix_path",
    "parse_matrix",
    "flatten_overrides",
]

BUNDLED_DIR = Path(__file__).parent.parent / "matrices"
DATA_ENV = "SURFBENCH_DATA"  # the folder that relative `data:` and `gt:` paths may also be under
flatten_overrides = flatten  # {"a": {"b": 1}, "c.d": 2} -> {"a.b": 1, "c.d": 2}


class MatrixError(ValueError):
    """Problems in a matrix file; each line names the file and the YAML path."""

    def __init__(self, file: str, problems: list[str]):
        self.file = file
        self.problems = list(problems)
        super().__init__("\n".join(f"{file}: {p}" for p in self.problems))


@dataclass(frozen=True)
class Variant:
    id: str
    label: str
    overrides: dict[str, Any]  # the variant's own overrides (dotted keys)
    index: int  # position in the file, for error paths
    method: CommandMethod | None = None  # another program instead of the core (docs/methods.md)
    budget: int | None = None  # training steps of a `budgets` matrix (None: the config's own)
    base_id: str = ""  # the id as written, before the budget was appended

    @property
    def written_id(self) -> str:
        return self.base_id or self.id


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
class StressAxis:
    name: str  # as written in the matrix, e.g. "pose_rot_deg"
    key: str  # the scene key it sets, e.g. "stress.pose_rot_deg"
    levels: tuple[Any, ...]  # the clean value first


@dataclass(frozen=True)
class StressPoint:
    """Where a stressed scene entry sits: its axis, the level's index (≥ 1) and its clean
    entry's key."""

    axis: StressAxis
    index: int
    clean: str

    @property
    def level(self) -> Any:
        return self.axis.levels[self.index]


@dataclass(frozen=True)
class SceneEntry:
    name: str
    overrides: dict[str, Any]  # scene overrides (dotted keys), e.g. {"image.width": 64}
    key: str  # unique, file-name-safe: the name, plus a short hash when overridden
    label: str  # display name in tables and pictures
    index: int
    data: DataSource | None = None  # a dataset entry's data; None for a bundled scene
    stress: StressPoint | None = None  # a stress level of the entry `stress.clean`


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
    stress: tuple[StressAxis, ...] = ()  # the stress axes (docs/stress.md)
    budgets: tuple[int, ...] = ()  # training budgets in steps (docs/ablations.md, "Budgets")

    def variant(self, vid: str) -> Variant:
        return next(v for v in self.variants if v.id == vid)

    def clean_scenes(self) -> tuple[SceneEntry, ...]:
        """The scene entries as written: every entry of a matrix without stress axes."""
        return tuple(s for s in self.scenes if s.stress is None)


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
    axes = tuple(StressAxis(n, stress_key(n), tuple(lv)) for n, lv in f.stress.items())
    scenes, problems = [], []
    for j, s in enumerate(f.scenes):
        key = scene_key(s.name, s.overrides)
        label = s.label if s.label is not None else (s.name if names.count(s.name) == 1 else key)
        data = _data_source(s, path.parent) if s.data is not None else None
        scenes.append(SceneEntry(s.name, s.overrides, key, label, j, data))
        if axes and data is not None:
            problems.append(f"scenes[{j}]: stress axes apply to bundled scenes, not datasets")
        scenes += _stressed(scenes[-1], axes)
    if problems:
        raise MatrixError(str(path), problems)
    return Matrix(
        path=path, text=text, hash=hashlib.sha256(text.encode()).hexdigest()[:16], name=f.name,
        description=f.description or "", base=f.base,
        variants=_budgeted(f), budgets=f.budgets,
        reference=_reference(f), scenes=tuple(scenes), seeds=f.seeds,
        metrics=f.metrics, timeout_s=f.timeout_s, tables=_tables(f), charts=_charts(f),
        pictures=_pictures(f.pictures), time_to={k: tuple(v) for k, v in f.time_to.items()},
        stress=axes,
    )  # fmt: skip


def budget_id(vid: str, steps: int) -> str:
    """A variant's id at a budget: `NG+P@6000`."""
    return f"{vid}@{steps}"


def _budgeted(f: MatrixFile) -> tuple[Variant, ...]:
    """The variants, each of the core's once per budget (in budget order within the variant);
    a command variant has no steps and runs once."""
    out = []
    for i, v in enumerate(f.variants):
        label = v.label or v.id
        if not f.budgets or v.method is not None:
            out.append(Variant(v.id, label, v.overrides, i, v.method))
            continue
        for b in f.budgets:
            out.append(Variant(budget_id(v.id, b), f"{label}, {b} steps", v.overrides, i,
                               None, b, v.id))  # fmt: skip
    return tuple(out)


def _reference(f: MatrixFile) -> str:
    """The Δ row: as written, at the first budget when there are budgets."""
    ref = f.reference or f.variants[0].id
    core = next(v for v in f.variants if v.id == ref).method is None
    return budget_id(ref, f.budgets[0]) if f.budgets and core else ref


def _stressed(clean: SceneEntry, axes: tuple[StressAxis, ...]) -> list[SceneEntry]:
    """One scene entry per stressed level (each axis alone, from the clean entry)."""
    out = []
    for axis in axes:
        for i, level in enumerate(axis.levels[1:], start=1):
            ov = {**clean.overrides, axis.key: level}
            out.append(
                SceneEntry(
                    clean.name, ov, scene_key(clean.name, ov), f"{clean.label} {axis.name}={level}",
                    clean.index, None, StressPoint(axis, i, clean.key),
                )
            )  # fmt: skip
    return out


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
        cols = table_columns(t, f.metrics)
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
