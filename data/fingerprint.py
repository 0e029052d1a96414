"""A dataset folder's fingerprint: what a run id knows of the data it was trained on.

The files that say where the cameras are (camera .npz, transforms .json, COLMAP's model .bin /
.txt, surfbench.json) count by content (sha256); every other file (images, masks, gt/ arrays)
by its path in the folder and its size. File times do not count, so a copy of the folder on
another machine keeps the fingerprint (and the runs made from it keep their ids), while a new
calibration, an image more or less, or an image re-encoded at another size changes it.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

from data.errors import FormatError

__all__ = ["CONTENT_SUFFIXES", "fingerprint", "file_fingerprint"]

CONTENT_SUFFIXES = (".npz", ".json", ".bin", ".txt", ".yaml")  # cameras and metadata: by content
_CHUNK = 1 << 20


def _content(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        while block := f.read(_CHUNK):
            h.update(block)
    return h.hexdigest()


def fingerprint(folder: str | Path) -> str:
    """16 hex digits over the folder's files (hidden ones left out): camera and metadata
    files by content, the others by relative path and size."""
    folder = Path(folder)
    if not folder.is_dir():
        raise FormatError(f"{folder}: dataset folder not found")
    h = hashlib.sha256()
    for path in sorted(p for p in folder.rglob("*") if p.is_file()):
        rel = path.relative_to(folder)
        if any(part.startswith(".") for part in rel.parts):
            continue
        body = _content(path) if path.suffix.lower() in CONTENT_SUFFIXES else path.stat().st_size
        h.update(f"{rel.as_posix()}\0{body}\n".encode())
    return h.hexdigest()[:16]


def file_fingerprint(path: str | Path) -> str:
    """16 hex digits of one file (a GT point cloud, an ObsMask): its name and size."""
    path = Path(path)
    if not path.is_file():
        raise FormatError(f"{path}: file not found")
    return hashlib.sha256(f"{path.name}\0{path.stat().st_size}".encode()).hexdigest()[:16]
