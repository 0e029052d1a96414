"""The ablation matrix file: schema, parsing and structural validation.

A matrix YAML lists `name`, `description`, `base` (overrides for every variant), `variants`
(`id`, `label`, `overrides`), `reference` (the Δ row), `scenes` (a name or {name, overrides,
label}), `seeds`, `metrics`, `timeout_s`, `tables`, `charts`, `pictures` (with per-scene
`views`) and `time_to` (per-scene chamfer targets of the report's time-to-reach table). Every
problem is
reported with its YAML path (`variants[3].overrides: ...`, 0-based indices) and the file name,
all at once, before anything runs. Checks that need the trainer (config keys, scene names) live in
`ablations.plan`. The schema is documented in docs/ablations.md.
"""

from __future__ import annotations

import difflib
import hashlib
import json
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from eval.metadata import COST_METRICS, METRICS

__all__ = [
    "MatrixError",
    "Variant",
    "SceneEntry",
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
PLOTS = ("time", "params", "seeds", "curves")
DEFAULT_COST = ("train_s", "extract_s", "steps_per_s", "params", "peak_mem_mb")
_TOP_KEYS = (
    "name", "description", "base", "variants", "reference", "scenes", "seeds", "metrics",
    "timeout_s", "tables", "charts", "pictures", "time_to",
)  # fmt: skip
_NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.\-]*$")
_ID_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9+_.\-]*$")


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


@dataclass(frozen=True)
class SceneEntry:
    name: str
    overrides: dict[str, Any]  # scene overrides (dotted keys), e.g. {"image.width": 64}
    key: str  # unique, file-name-safe: the name, plus a short hash when overridden
    label: str  # display name in tables and pictures
    index: int


@dataclass(frozen=True)
class TableSpec:
    name: str
    kind: str  # "metrics" | "cost"
    metrics: tuple[str, ...]
    delta: tuple[str, ...]  # metrics that get a Δ-vs-reference column (relative, %)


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


def did_you_mean(word: str, choices: list[str] | tuple[str, ...]) -> str:
    close = difflib.get_close_matches(word, list(choices), n=3, cutoff=0.5)
    return f" Did you mean {', '.join(repr(c) for c in close)}?" if close else ""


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


def flatten_overrides(d: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """{"a": {"b": 1}, "c.d": 2} -> {"a.b": 1, "c.d": 2} (nested sections become dotted keys)."""
    out: dict[str, Any] = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(flatten_overrides(v, key + "."))
        else:
            out[key] = v
    return out


def _scene_key(name: str, overrides: dict[str, Any]) -> str:
    if not overrides:
        return name
    blob = json.dumps(overrides, sort_keys=True, default=str).encode()
    return f"{name}-{hashlib.sha256(blob).hexdigest()[:8]}"


class _Parser:
    """Collects every problem with its YAML path instead of stopping at the first."""

    def __init__(self, file: str):
        self.file = file
        self.problems: list[str] = []

    def err(self, path: str, msg: str) -> None:
        self.problems.append(f"{path}: {msg}")

    def keys(self, d: dict, allowed: tuple[str, ...], path: str) -> None:
        for k in d:
            if k not in allowed:
                where = f"{path}." if path else ""
                self.err(f"{where}{k}", f"unknown key {k!r}.{did_you_mean(str(k), allowed)}")

    def mapping(self, v: Any, path: str, default: dict | None = None) -> dict | None:
        if v is None and default is not None:
            return default
        if not isinstance(v, dict):
            self.err(path, f"expected a mapping, got {type(v).__name__} {v!r}")
            return None
        return v

    def str_list(self, v: Any, path: str, allowed: dict | tuple, what: str) -> tuple[str, ...]:
        if not isinstance(v, list) or not v:
            self.err(path, f"expected a non-empty list of {what}")
            return ()
        for i, name in enumerate(v):
            if name not in allowed:
                hint = did_you_mean(str(name), list(allowed))
                self.err(f"{path}[{i}]", f"unknown {what[:-1]} {name!r}.{hint}")
        return tuple(str(x) for x in v)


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
    p = _Parser(str(path))
    data = p.mapping(data, "(top level)")
    if data is None:
        raise MatrixError(p.file, p.problems)
    p.keys(data, _TOP_KEYS, "")
    for req in ("name", "variants", "scenes", "seeds", "metrics"):
        if req not in data:
            p.err(req, "missing (required)")
    name = _parse_name(p, data.get("name"))
    base = _parse_overrides(p, data.get("base"), "base")
    variants = _parse_variants(p, data.get("variants"))
    reference = _parse_reference(p, data.get("reference"), variants)
    scenes = _parse_scenes(p, data.get("scenes"))
    seeds = _parse_seeds(p, data.get("seeds"))
    metrics = p.str_list(data.get("metrics"), "metrics", {**METRICS, **COST_METRICS}, "metrics")
    timeout_s = _parse_timeout(p, data.get("timeout_s"))
    tables = _parse_tables(p, data.get("tables"), metrics)
    charts = _parse_charts(p, data.get("charts"), metrics)
    pictures = _parse_pictures(p, data.get("pictures"), scenes)
    time_to = _parse_time_to(p, data.get("time_to"), scenes)
    if p.problems:
        raise MatrixError(p.file, p.problems)
    return Matrix(
        path=path, text=text, hash=hashlib.sha256(text.encode()).hexdigest()[:16], name=name,
        description=str(data.get("description") or ""), base=base, variants=variants,
        reference=reference, scenes=scenes, seeds=seeds, metrics=metrics, timeout_s=timeout_s,
        tables=tables, charts=charts, pictures=pictures, time_to=time_to,
    )  # fmt: skip


def _parse_name(p: _Parser, v: Any) -> str:
    if v is not None and not (isinstance(v, str) and _NAME_RE.match(v)):
        p.err("name", f"{v!r} must be a word of letters, digits, '_', '.', '-' (a folder name)")
    return str(v or "")


def _parse_overrides(p: _Parser, v: Any, path: str) -> dict[str, Any]:
    d = p.mapping(v, path, default={})
    if d is None:
        return {}
    flat = flatten_overrides(d)
    if "seed" in flat:
        p.err(path, "'seed' comes from the matrix's `seeds` list; remove it here")
    return flat


def _parse_variants(p: _Parser, v: Any) -> tuple[Variant, ...]:
    if not isinstance(v, list) or not v:
        if v is not None:
            p.err("variants", "expected a non-empty list of {id, label, overrides}")
        return ()
    out: list[Variant] = []
    seen: dict[str, int] = {}
    for i, item in enumerate(v):
        path = f"variants[{i}]"
        d = p.mapping(item, path)
        if d is None:
            continue
        p.keys(d, ("id", "label", "overrides"), path)
        vid = d.get("id")
        if not (isinstance(vid, str) and _ID_RE.match(vid)):
            p.err(f"{path}.id", f"{vid!r}: needs an id of letters, digits, '+', '_', '.', '-'")
            continue
        if vid in seen:
            p.err(f"{path}.id", f"duplicate id {vid!r} (also variants[{seen[vid]}])")
            continue
        seen[vid] = i
        label = d.get("label", vid)
        if not isinstance(label, str) or not label.strip():
            p.err(f"{path}.label", f"expected a non-empty string, got {label!r}")
            label = vid
        out.append(
            Variant(vid, label, _parse_overrides(p, d.get("overrides"), f"{path}.overrides"), i)
        )
    return tuple(out)


def _parse_reference(p: _Parser, v: Any, variants: tuple[Variant, ...]) -> str:
    ids = [x.id for x in variants]
    if v is None:
        return ids[0] if ids else ""
    if v not in ids:
        p.err("reference", f"no variant has the id {v!r}.{did_you_mean(str(v), ids)}")
    return str(v)


def _parse_scenes(p: _Parser, v: Any) -> tuple[SceneEntry, ...]:
    if not isinstance(v, list) or not v:
        if v is not None:
            p.err("scenes", "expected a non-empty list of scene names or {name, overrides}")
        return ()
    raw: list[tuple[int, str, dict, str | None]] = []
    for j, item in enumerate(v):
        path = f"scenes[{j}]"
        if isinstance(item, str):
            raw.append((j, item, {}, None))
            continue
        d = p.mapping(item, path)
        if d is None:
            continue
        p.keys(d, ("name", "overrides", "label"), path)
        if not isinstance(d.get("name"), str):
            p.err(f"{path}.name", "missing (a scene name)")
            continue
        so = p.mapping(d.get("overrides"), f"{path}.overrides", default={}) or {}
        raw.append((j, d["name"], flatten_overrides(so), d.get("label")))
    names = [r[1] for r in raw]
    out: list[SceneEntry] = []
    keys: dict[str, int] = {}
    for j, name, so, label in raw:
        key = _scene_key(name, so)
        if key in keys:
            p.err(f"scenes[{j}]", f"duplicate of scenes[{keys[key]}] ({name!r}, same overrides)")
            continue
        keys[key] = j
        shown = label if isinstance(label, str) else (name if names.count(name) == 1 else key)
        out.append(SceneEntry(name, so, key, shown, j))
    return tuple(out)


def _parse_seeds(p: _Parser, v: Any) -> tuple[int, ...]:
    if v is None:
        return ()
    ok = (
        isinstance(v, list) and v and all(isinstance(s, int) and not isinstance(s, bool) for s in v)
    )
    if not ok:
        p.err("seeds", f"expected a non-empty list of integers, got {v!r}")
        return ()
    if len(set(v)) != len(v):
        p.err("seeds", f"duplicate seeds in {v}")
    return tuple(v)


def _parse_timeout(p: _Parser, v: Any) -> float | None:
    if v is None:
        return None
    if isinstance(v, bool) or not isinstance(v, (int, float)) or v <= 0:
        p.err("timeout_s", f"expected a positive number of seconds (or null), got {v!r}")
        return None
    return float(v)


def _parse_tables(p: _Parser, v: Any, metrics: tuple[str, ...]) -> tuple[TableSpec, ...]:
    if v is None:
        main = TableSpec("main", "metrics", metrics, metrics[:1])
        return (main, TableSpec("cost", "cost", DEFAULT_COST, ()))
    if not isinstance(v, list) or not v:
        p.err("tables", "expected a non-empty list of {name, kind, metrics, delta}")
        return ()
    out: list[TableSpec] = []
    names: set[str] = set()
    allowed = {**METRICS, **COST_METRICS}
    for i, item in enumerate(v):
        path = f"tables[{i}]"
        d = p.mapping(item, path)
        if d is None:
            continue
        p.keys(d, ("name", "kind", "metrics", "delta"), path)
        name = d.get("name")
        if not (isinstance(name, str) and _NAME_RE.match(name)) or name in names:
            p.err(f"{path}.name", f"{name!r}: needs a unique file-name-safe name")
            continue
        names.add(name)
        kind = d.get("kind", "metrics")
        if kind not in ("metrics", "cost"):
            p.err(f"{path}.kind", f"{kind!r} is not one of ['metrics', 'cost']")
            continue
        default = metrics if kind == "metrics" else DEFAULT_COST
        cols = p.str_list(d.get("metrics", list(default)), f"{path}.metrics", allowed, "metrics")
        delta = d.get("delta", list(cols[:1]) if kind == "metrics" else [])
        if not isinstance(delta, list) or any(m not in cols for m in delta):
            p.err(f"{path}.delta", f"{delta!r}: expected a list of this table's metrics {cols}")
            delta = []
        out.append(TableSpec(name, kind, cols, tuple(delta)))
    return tuple(out)


def _parse_charts(p: _Parser, v: Any, metrics: tuple[str, ...]) -> ChartSpec:
    default_metric = next((m for m in metrics if m in METRICS), "chamfer")
    d = p.mapping(v, "charts", default={}) or {}
    p.keys(d, ("metric", "plots"), "charts")
    metric = d.get("metric", default_metric)
    if metric not in METRICS:
        p.err(
            "charts.metric", f"unknown metric {metric!r}.{did_you_mean(str(metric), list(METRICS))}"
        )
    plots = d.get("plots", list(PLOTS))
    if plots == []:
        return ChartSpec(str(metric), ())
    return ChartSpec(str(metric), p.str_list(plots, "charts.plots", PLOTS, "plots"))


def _vector(p: _Parser, v: Any, path: str, default: tuple) -> tuple[float, float, float]:
    vec = list(default) if v is None else v
    good = isinstance(vec, list) and len(vec) == 3
    if not good or not all(isinstance(x, (int, float)) for x in vec) or not any(vec):
        p.err(path, f"expected three numbers, not all zero, got {vec!r}")
        vec = list(default)
    return tuple(float(x) for x in vec)


def _scene_map(p: _Parser, v: Any, path: str, scenes: tuple[SceneEntry, ...]) -> dict:
    """A mapping keyed by the matrix's scene names (unknown names are errors)."""
    d = p.mapping(v, path, default={}) or {}
    names = sorted({s.name for s in scenes})
    for k in d:
        if k not in names:
            p.err(
                f"{path}.{k}",
                f"no scene of the matrix is named {k!r}.{did_you_mean(str(k), names)}",
            )
    return {k: x for k, x in d.items() if k in names}


def _parse_views(p: _Parser, v: Any, scenes: tuple[SceneEntry, ...]) -> dict:
    out = {}
    for name, items in _scene_map(p, v, "pictures.views", scenes).items():
        path = f"pictures.views.{name}"
        if not isinstance(items, list) or not items:
            p.err(path, "expected a non-empty list of {label, direction, up}")
            continue
        views = []
        for i, item in enumerate(items):
            d = p.mapping(item, f"{path}[{i}]")
            if d is None:
                continue
            p.keys(d, ("label", "direction", "up"), f"{path}[{i}]")
            label = d.get("label", f"view {i + 1}")
            direction = _vector(p, d.get("direction"), f"{path}[{i}].direction", (1.0, -1.2, 0.8))
            up = _vector(p, d.get("up"), f"{path}[{i}].up", (0.0, 0.0, 1.0))
            views.append(ViewSpec(str(label), direction, up))
        out[name] = tuple(views)
    return out


def _parse_pictures(p: _Parser, v: Any, scenes: tuple[SceneEntry, ...] = ()) -> PictureSpec:
    d = p.mapping(v, "pictures", default={}) or {}
    p.keys(d, ("size", "direction", "up", "views"), "pictures")
    size = d.get("size", 256)
    if isinstance(size, bool) or not isinstance(size, int) or not 16 <= size <= 2048:
        p.err("pictures.size", f"expected an integer in [16, 2048], got {size!r}")
        size = 256
    direction = _vector(p, d.get("direction"), "pictures.direction", (1.0, -1.2, 0.8))
    up = _vector(p, d.get("up"), "pictures.up", (0.0, 0.0, 1.0))
    return PictureSpec(size, direction, up, _parse_views(p, d.get("views"), scenes))


def _parse_time_to(p: _Parser, v: Any, scenes: tuple[SceneEntry, ...]) -> dict:
    out = {}
    for name, xs in _scene_map(p, v, "time_to", scenes).items():
        ok = (
            isinstance(xs, list)
            and xs
            and all(isinstance(x, (int, float)) and not isinstance(x, bool) and x > 0 for x in xs)
        )
        if not ok:
            p.err(
                f"time_to.{name}",
                f"expected a non-empty list of positive chamfer values, got {xs!r}",
            )
            continue
        out[name] = tuple(float(x) for x in xs)
    return out
