"""The data layer: the in-memory multi-view `Dataset` and its readers and writers.

    import data
    ds = data.load_dataset("scan24/", downscale=4)   # IDR/NeuS, NeRF or COLMAP, detected
    data.save_dataset(ds, "out/", "nerf")
    data.fingerprint("scan24/")                      # what a run id knows of the folder

Synthetic scenes (synthetic/), the reconstruction core (recon/) and the ablation harness
(ablations/) all read and write datasets through this package; it imports none of them.
`save_dataset` / `load_dataset` live in data.formats (pycolmap, PIL) and are imported on first
use, so that `data.Dataset` stays cheap to import. docs/formats.md describes the layouts.
"""

from __future__ import annotations

from typing import Any

from data.dataset import Dataset, pixel_rays
from data.errors import FormatError
from data.fingerprint import fingerprint

__all__ = ["Dataset", "FormatError", "fingerprint", "load_dataset", "pixel_rays", "save_dataset"]


def save_dataset(ds: Dataset, out_dir: Any, fmt: str = "idr") -> Any:
    """Write a Dataset in layout idr | nerf | colmap (data.formats.save_dataset)."""
    from data.formats import save_dataset as _save

    return _save(ds, out_dir, fmt)


def load_dataset(
    path: Any,
    fmt: str | None = None,
    downscale: float = 1.0,
    max_side: int | None = None,
    progress: bool = False,
) -> Dataset:
    """Read a dataset folder, optionally downscaled (data.formats.load_dataset)."""
    from data.formats import load_dataset as _load

    return _load(path, fmt, downscale, max_side, progress)
