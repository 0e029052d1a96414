"""Metric metadata and the one list of metric keys.

Every place that names the keys of a geometry record (eval.geometry's RECORD_KEYS, recon's
metrics.json keys, the matrix `metrics:` list) derives them from this module. Tables use
`higher_is_better` to decide which cell is bold and which arrow (↑/↓) a column gets.

Nested records are named with dots: `visible.chamfer` is `record["visible"]["chamfer"]`, the
chamfer of the observation-masked record (protocol `synthetic-obs`, docs/metrics.md);
`metric_value(record, name)` resolves such names.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any

__all__ = [
    "MetricInfo",
    "METRICS",
    "COST_METRICS",
    "GEOMETRY_METRICS",
    "GEOMETRY_KEYS",
    "RECORD_KEYS",
    "NESTED_RECORDS",
    "metric_info",
    "metric_value",
]


@dataclass(frozen=True)
class MetricInfo:
    name: str
    higher_is_better: bool
    label: str  # short column label
    unit: str = ""  # "scene units", "dB", "s", ...
    fmt: str = ".4f"  # format spec for tables
    note: str = ""  # what a reader must know beyond the name (e.g. a clamp)

    @property
    def arrow(self) -> str:
        return "↑" if self.higher_is_better else "↓"


def _m(
    name: str, hib: bool, label: str, unit: str = "", fmt: str = ".4f", note: str = ""
) -> MetricInfo:
    return MetricInfo(name, hib, label, unit, fmt, note)


_CLAMP_NOTE = (
    "mean of min(d, clamp_dist): every distance clamped at the protocol's clamp_dist "
    "(recorded in protocol_params.clamp_dist; 0.1 scene units in `synthetic`); a lower bound "
    "of the unclamped mean"
)

# The scalar geometry metrics of a record, in record order.
_GEOMETRY = [
    _m("acc", False, "Acc", "scene units", note="mean prediction → GT distance, unclamped"),
    _m("comp", False, "Comp", "scene units", note="mean GT → prediction distance, unclamped"),
    _m("chamfer", False, "Chamfer", "scene units", note="(acc + comp) / 2, unclamped"),
    _m("precision", True, "Prec", "", ".3f"),
    _m("recall", True, "Rec", "", ".3f"),
    _m("f1", True, "F1", "", ".3f"),
    _m("acc50", False, "Acc50", "scene units"),
    _m("acc95", False, "Acc95", "scene units"),
    _m("comp50", False, "Comp50", "scene units"),
    _m("comp95", False, "Comp95", "scene units"),
    _m("overall50", False, "Overall50", "scene units"),
    _m("overall95", False, "Overall95", "scene units"),
    _m("normal_consistency", True, "NC", "", ".3f"),
    _m("chamfer_clamped", False, "Chamfer(clamp)", "scene units", note=_CLAMP_NOTE),
    _m("acc_clamped", False, "Acc(clamp)", "scene units", note=_CLAMP_NOTE),
    _m("comp_clamped", False, "Comp(clamp)", "scene units", note=_CLAMP_NOTE),
]
_IMAGE = [
    _m("psnr", True, "PSNR", "dB", ".2f"),
    _m("ssim", True, "SSIM", "", ".3f"),
    _m(
        "mask_iou",
        True,
        "Mask IoU",
        "",
        ".3f",
        "mean over the held-out views of the IoU of the mesh's silhouette and the view's mask",
    ),
]
_COST = [
    _m("train_s", False, "Train", "s", ".1f"),
    _m("prior_s", False, "Prior", "s", ".1f"),  # MegaSurf's MVS prior, built once per scene
    _m("extract_s", False, "Extract", "s", ".1f"),
    _m("steps_per_s", True, "Steps/s", "1/s", ".2f"),
    _m("params", False, "Params", "", ".3g"),
    _m("peak_mem_mb", False, "Mem", "MB", ".0f"),
]

GEOMETRY_METRICS: tuple[str, ...] = tuple(m.name for m in _GEOMETRY)
# The geometry keys of a run's metrics.json (docs/metrics.md): the scalar metrics plus the primary τ
# and the F-score at every τ.
GEOMETRY_KEYS: tuple[str, ...] = (
    *GEOMETRY_METRICS[:6], "tau", "f1_at", *GEOMETRY_METRICS[6:],
)  # fmt: skip
# A record of eval.geometry: the metrics and what it was computed under.
RECORD_KEYS: tuple[str, ...] = (*GEOMETRY_KEYS, "protocol", "protocol_params", "status", "reason")

# Nested records of metrics.json and what they hold beyond the geometry metrics.
_VISIBLE_EXTRA = [
    _m("gt_fraction", True, "GT seen", "", ".3f", "share of GT points seen by ≥ k cameras"),
]
NESTED_RECORDS: dict[str, str] = {
    "visible": "the record of protocol synthetic-obs: only what ≥ k training cameras saw",
}


def _nested(prefix: str, infos: list[MetricInfo]) -> list[MetricInfo]:
    return [
        replace(m, name=f"{prefix}.{m.name}", label=f"{m.label} (vis)", note=m.note) for m in infos
    ]


METRICS: dict[str, MetricInfo] = {
    m.name: m for m in _GEOMETRY + _IMAGE + _nested("visible", _GEOMETRY + _VISIBLE_EXTRA)
}
COST_METRICS: dict[str, MetricInfo] = {m.name: m for m in _COST}


def metric_info(name: str) -> MetricInfo:
    """Metadata of a metric or cost figure; raises KeyError naming the known ones."""
    if name in METRICS:
        return METRICS[name]
    if name in COST_METRICS:
        return COST_METRICS[name]
    known = ", ".join([*METRICS, *COST_METRICS])
    raise KeyError(f"unknown metric {name!r}; known: {known}")


def metric_value(record: Mapping[str, Any] | None, name: str) -> float | None:
    """The finite number a record holds for `name`, else None; dotted names reach into nested
    records (`visible.chamfer` → record["visible"]["chamfer"]).

    >>> metric_value({"chamfer": 0.02, "visible": {"chamfer": 0.015}}, "visible.chamfer")
    0.015
    >>> metric_value({"chamfer": None}, "chamfer") is None
    True
    """
    value: Any = record
    for part in _split(name):
        value = value.get(part) if isinstance(value, Mapping) else None
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return None
    return float(value) if math.isfinite(value) else None


def _split(name: str) -> list[str]:
    """`visible.chamfer` → ["visible", "chamfer"]; names without a nested-record prefix are one
    key (so a future key with a dot in it is not split)."""
    head, dot, rest = name.partition(".")
    return [head, rest] if dot and head in NESTED_RECORDS else [name]
