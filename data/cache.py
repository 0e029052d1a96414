"""The on-disk cache (`$SURFBENCH_CACHE`, default ~/.cache/surfbench): entries of named arrays
that are expensive to build and the same for every run that asks (a scene's GT and its
observation files, a dataset's MVS prior).

An entry is written whole, to a temporary file and then an atomic rename, so a reader never sees
half of one. Its build holds an exclusive lock (fcntl) on the entry's `.lock` file: parallel runs
of one scene (`ablate --workers N`) build it once, and the others wait and then read it. An
entry that cannot be read (torn by a writer from before entries were written whole) is built
again, once, with a line on stderr.
"""

from __future__ import annotations

import fcntl
import os
import sys
import tempfile
import zipfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np

__all__ = ["cache_root", "cached_arrays", "save_atomic"]

Arrays = dict[str, np.ndarray]
_TORN = (OSError, ValueError, EOFError, zipfile.BadZipFile)  # what np.load raises on a bad file


def cache_root() -> Path:
    return Path(os.environ.get("SURFBENCH_CACHE", "~/.cache/surfbench")).expanduser()


def save_atomic(path: Path, arrays: Arrays, compressed: bool = False) -> None:
    """np.savez (or savez_compressed) to a temporary file beside `path`, then a rename."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp.npz")
    os.close(fd)
    try:
        (np.savez_compressed if compressed else np.savez)(tmp, **arrays)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


@contextmanager
def _building(path: Path) -> Iterator[None]:
    # The lock file stays: deleting it would let a third process lock a fresh inode while a
    # second still waits on the old one.
    path.parent.mkdir(parents=True, exist_ok=True)
    fd = os.open(path.with_name(path.name + ".lock"), os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)  # closing the descriptor releases the lock


def cached_arrays(
    path: Path, build: Callable[[], Arrays], use_cache: bool = True, compressed: bool = False
) -> Arrays:
    """The arrays of the entry at `path`, built by `build()` and saved there if it is missing.
    What a build returns is read back from the file, so a caller gets the same arrays (dtypes
    included) whether it built the entry or found it. `use_cache=False`: build, touch nothing."""
    if not use_cache:
        return build()
    if not path.is_file():
        with _building(path):
            if not path.is_file():  # another process may have built it while this one waited
                save_atomic(path, build(), compressed)
    try:
        return _read(path)
    except _TORN as e:
        with _building(path):
            try:  # another process may have rebuilt it while this one waited
                return _read(path)
            except _TORN:
                pass
            # a torn entry (written before entries were written whole): build it again, once
            print(f"cache: rebuilding {path} ({type(e).__name__}: {e})", file=sys.stderr)
            save_atomic(path, build(), compressed)
        return _read(path)


def _read(path: Path) -> Arrays:
    with np.load(path, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}
