"""Dataset export and import: IDR/NeuS, NeRF (nerfstudio/Blender) and COLMAP layouts.

`save_dataset(ds, out_dir, fmt)` writes one layout plus `surfbench.json` and `gt/`;
`load_dataset(path, fmt=None, downscale=1, max_side=None)` detects the layout (or takes the
one named), reads it back into the same `Dataset` and downscales it (see docs/formats.md for
the conventions and the round-trip guarantees).
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Literal

from data.dataset import Dataset
from data.downscale import downscale_dataset, scaled_size
from data.formats.colmap import find_model, read_colmap, read_points3D, write_colmap
from data.formats.common import FormatError, staging_dir
from data.formats.idr import CAMERA_FILES, IMAGE_DIRS, load_K_Rt_from_P, read_idr, write_idr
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
_READERS: dict[str, Callable[..., Dataset]] = {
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


def _layouts(path: Path) -> list[tuple[str, str]]:
    """(format, what was found) for every layout whose files are at `path`."""
    cams = [f for f in CAMERA_FILES if (path / f).is_file()]
    images = [d for d in IMAGE_DIRS if (path / d).is_dir()]
    found = []
    if cams and images:
        found.append(("idr", f"IDR/NeuS ({cams[0]} + {images[0]}/)"))
    nerf = [f for f in (TRANSFORMS, BLENDER_SPLITS[0]) if (path / f).is_file()]
    if nerf:
        found.append(("nerf", f"NeRF ({nerf[0]})"))
    model = find_model(path)
    if model is not None:
        rel = [os.path.relpath(p, path) for p in model]
        found.append(("colmap", f"COLMAP ({rel[0]}/cameras.* + {rel[1]}/)"))
    return found


def _listing(path: Path, at_most: int = 12) -> str:
    names = sorted(p.name + ("/" if p.is_dir() else "") for p in path.iterdir())
    more = f", … ({len(names) - at_most} more)" if len(names) > at_most else ""
    return (", ".join(names[:at_most]) + more) if names else "nothing (the folder is empty)"


def detect_format(path: str | Path) -> str:
    """'idr', 'nerf' or 'colmap' from the files at `path` (surfbench.json's 'format' wins).

    Raises FormatError saying what was found when no layout matches, or when several do (then
    the format must be named: load_dataset(path, fmt=...)).
    """
    path = Path(path)
    if not path.is_dir():
        raise FormatError(f"{path}: dataset folder not found")
    doc = read_sidecar(path)
    if doc is not None and doc.get("format") in FORMATS:
        return str(doc["format"])
    found = _layouts(path)
    if len(found) == 1:
        return found[0][0]
    if found:
        raise FormatError(
            f"{path}: several dataset layouts match: {'; '.join(w for _, w in found)}; name the "
            f"one to read (fmt={found[0][0]!r}; recon-train --format, a matrix entry's "
            "`format:`)"
        )
    raise FormatError(
        f"{path}: unknown dataset layout; found {_listing(path)}; expected IDR/NeuS "
        "(cameras_sphere.npz or cameras.npz + image/ or images/), NeRF (transforms.json or "
        "transforms_train.json) or COLMAP (sparse/0/cameras.bin or .txt + images/)"
    )


def load_dataset(
    path: str | Path,
    fmt: str | None = None,
    downscale: float = 1.0,
    max_side: int | None = None,
    progress: bool = False,
) -> Dataset:
    """Read the dataset at `path`, attach surfbench.json and gt/, downscale it.

    `fmt`: idr | nerf | colmap, or None to detect it. `downscale` / `max_side`: the images,
    masks and intrinsics are area-resized to 1/downscale of their size, or smaller so that the
    longer side is at most max_side (data/downscale.py); `source` records how it was read.
    `progress`: bars over the image files. Without surfbench.json the split and bbox are
    derived (docs/formats.md, "Foreign datasets").
    """
    path = Path(path)
    if fmt is not None and fmt not in _READERS:
        raise FormatError(f"unknown format {fmt!r}; choose one of {', '.join(FORMATS)}")
    if not path.is_dir():
        raise FormatError(f"{path}: dataset folder not found")
    scaled_size((1, 1), downscale, max_side)  # bad options fail before anything is read
    fmt = fmt or detect_format(path)
    ds = _READERS[fmt](path, progress=progress)
    doc = read_sidecar(path)
    if doc is not None:
        ds = apply_sidecar(ds, path, doc)
    read_hw = ds.hw
    same_size = scaled_size(read_hw, downscale, max_side) == read_hw
    ds = downscale_dataset(read_gt(ds, path, per_pixel=same_size), downscale, max_side)
    ds.source = {
        "path": str(path), "format": fmt, "downscale": downscale, "max_side": max_side,
        "read_hw": list(read_hw),
    }  # fmt: skip
    try:
        ds.validate()
    except ValueError as e:
        raise FormatError(f"{path}: {e}") from e
    return ds
