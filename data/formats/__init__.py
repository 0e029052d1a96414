"""Dataset export and import: IDR/NeuS, NeRF (nerfstudio/Blender) and COLMAP layouts.

`save_dataset(ds, out_dir, fmt)` writes one layout plus `surfbench.json` and `gt/`;
`load_dataset(path)` detects the layout and reads it back into the same `Dataset` (see
docs/formats.md for the conventions and the round-trip guarantees).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Literal

from data.dataset import Dataset
from data.formats.colmap import find_model, read_colmap, read_points3D, write_colmap
from data.formats.common import FormatError, staging_dir
from data.formats.idr import CAMERA_FILES, load_K_Rt_from_P, read_idr, write_idr
from data.formats.nerf import BLENDER_SPLITS, TRANSFORMS, read_nerf, write_nerf
from data.formats.sidecar import apply_sidecar, read_gt, read_sidecar, write_gt, write_sidecar

__all__ = [
    "FORMATS",
    "FormatError",
    "detect_format",
    "load_K_Rt_from_P",
    "load_dataset",
    "read_points3D",
    "save_dataset",
]

Format = Literal["idr", "nerf", "colmap"]
FORMATS: tuple[str, ...] = ("idr", "nerf", "colmap")
_WRITERS: dict[str, Callable[[Dataset, Path], None]] = {
    "idr": write_idr,
    "nerf": write_nerf,
    "colmap": write_colmap,
}
_READERS: dict[str, Callable[[Path], Dataset]] = {
    "idr": read_idr,
    "nerf": read_nerf,
    "colmap": read_colmap,
}


def save_dataset(ds: Dataset, out_dir: str | Path, fmt: Format = "idr") -> Path:
    """Write `ds` to `out_dir` in layout `fmt`, with surfbench.json and gt/; return the folder.

    The folder is written whole or not at all; an existing folder is replaced only if it is empty
    or a previous export (it holds surfbench.json).
    """
    if fmt not in _WRITERS:
        raise FormatError(f"unknown format {fmt!r}; choose one of {', '.join(FORMATS)}")
    try:
        ds.validate()
    except ValueError as e:
        raise FormatError(f"cannot export: {e}") from e
    out_dir = Path(out_dir)
    with staging_dir(out_dir) as tmp:
        _WRITERS[fmt](ds, tmp)
        write_sidecar(ds, tmp, fmt)
        write_gt(ds, tmp)
    return out_dir


def detect_format(path: str | Path) -> str:
    """'idr', 'nerf' or 'colmap' from the files at `path` (surfbench.json's 'format' wins)."""
    path = Path(path)
    if not path.is_dir():
        raise FormatError(f"{path}: dataset folder not found")
    doc = read_sidecar(path)
    if doc is not None and doc.get("format") in FORMATS:
        return str(doc["format"])
    if any((path / f).is_file() for f in CAMERA_FILES) and (path / "image").is_dir():
        return "idr"
    if (path / TRANSFORMS).is_file() or (path / BLENDER_SPLITS[0]).is_file():
        return "nerf"
    if find_model(path) is not None:
        return "colmap"
    raise FormatError(
        f"{path}: unknown dataset layout; expected IDR/NeuS (cameras_sphere.npz + image/), "
        "NeRF (transforms.json or transforms_train.json) or COLMAP (sparse/0/cameras.bin or "
        ".txt + images/)"
    )


def load_dataset(path: str | Path) -> Dataset:
    """Read the dataset at `path` (layout auto-detected), attach surfbench.json and gt/.

    Without surfbench.json the split and bbox are derived (docs/formats.md, "Foreign datasets").
    """
    path = Path(path)
    fmt = detect_format(path)
    ds = _READERS[fmt](path)
    doc = read_sidecar(path)
    if doc is not None:
        ds = apply_sidecar(ds, path, doc)
    ds = read_gt(ds, path)
    try:
        ds.validate()
    except ValueError as e:
        raise FormatError(f"{path}: {e}") from e
    return ds
