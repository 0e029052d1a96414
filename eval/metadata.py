"""Metric metadata: direction, unit and format live next to the metric names.

Tables use `higher_is_better` to decide which cell is bold and which arrow (↑/↓) a column gets.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["MetricInfo", "METRICS", "COST_METRICS", "metric_info"]


@dataclass(frozen=True)
class MetricInfo:
    name: str
    higher_is_better: bool
    label: str  # short column label
    unit: str = ""  # "scene units", "dB", "s", ...
    fmt: str = ".4f"  # format spec for tables

    @property
    def arrow(self) -> str:
        return "↑" if self.higher_is_better else "↓"


def _m(name: str, hib: bool, label: str, unit: str = "", fmt: str = ".4f") -> MetricInfo:
    return MetricInfo(name, hib, label, unit, fmt)


_GEOMETRY = [
    _m("acc", False, "Acc", "scene units"),
    _m("comp", False, "Comp", "scene units"),
    _m("chamfer", False, "Chamfer", "scene units"),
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
]
_IMAGE = [
    _m("psnr", True, "PSNR", "dB", ".2f"),
    _m("ssim", True, "SSIM", "", ".3f"),
]
_COST = [
    _m("train_s", False, "Train", "s", ".1f"),
    _m("prior_s", False, "Prior", "s", ".1f"),  # MegaSurf's MVS prior, built once per scene
    _m("extract_s", False, "Extract", "s", ".1f"),
    _m("steps_per_s", True, "Steps/s", "1/s", ".2f"),
    _m("params", False, "Params", "", ".3g"),
    _m("peak_mem_mb", False, "Mem", "MB", ".0f"),
]

METRICS: dict[str, MetricInfo] = {m.name: m for m in _GEOMETRY + _IMAGE}
COST_METRICS: dict[str, MetricInfo] = {m.name: m for m in _COST}


def metric_info(name: str) -> MetricInfo:
    """Metadata of a metric or cost figure; raises KeyError naming the known ones."""
    if name in METRICS:
        return METRICS[name]
    if name in COST_METRICS:
        return COST_METRICS[name]
    known = ", ".join([*METRICS, *COST_METRICS])
    raise KeyError(f"unknown metric {name!r}; known: {known}")
