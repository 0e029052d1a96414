"""The interactive 3-D viewer of index.html: any run's preview coloured by its error, beside
the GT, with one camera for both (ablations/report/assets/viewer.js).

three.js is vendored into the report folder at build time from the npm registry (`npm pack
three@THREE_VERSION`, which checks the tarball against the registry's integrity hash): r147 is
the last release that ships both a UMD build (build/three.min.js) and a non-module
OrbitControls, which a page opened from file:// needs (Chromium refuses module imports and
fetch() there). The files are cached under $SURFBENCH_CACHE/npm (default ~/.cache/surfbench)
and copied to OUT/vendor/three/ with three.js's MIT licence. When npm or the registry cannot be
reached the report is built without the viewer and says so.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import tarfile
import tempfile
from dataclasses import dataclass
from pathlib import Path

from data.cache import cache_root

__all__ = ["THREE_VERSION", "VENDOR_DIR", "ViewerRun", "Vendored", "vendor_three", "asset"]

THREE_VERSION = "0.147.0"
VENDOR_DIR = "vendor/three"
# tarball member -> file name in VENDOR_DIR
_FILES = {
    "package/build/three.min.js": "three.min.js",
    "package/examples/js/controls/OrbitControls.js": "OrbitControls.js",
    "package/LICENSE": "LICENSE",
}
_ASSETS = Path(__file__).parent / "assets"


@dataclass(frozen=True)
class ViewerRun:
    """One entry of the viewer's run list."""

    id: str
    scene: str  # scene key
    label: str  # "csg-object · NG+P seed 1 (median): chamfer 0.0185, F1 0.714"
    preview: str  # relative path of the run's preview script
    errors: str  # relative path of its errors script
    against: str  # which meshes the colours were measured against


@dataclass(frozen=True)
class Vendored:
    ok: bool
    message: str  # why not, when not ok


def asset(name: str) -> str:
    """The text of a file of ablations/report/assets/."""
    return (_ASSETS / name).read_text()


def _cache_dir() -> Path:
    return cache_root() / "npm" / f"three-{THREE_VERSION}"


def _complete(folder: Path) -> bool:
    return all((folder / name).is_file() for name in _FILES.values())


def _npm_pack(dest: Path) -> str | None:
    """Download and unpack the pinned tarball into `dest`; None on success, else why not."""
    npm = shutil.which("npm")
    if npm is None:
        return "npm is not installed"
    with tempfile.TemporaryDirectory() as tmp:
        try:
            done = subprocess.run(
                [npm, "pack", f"three@{THREE_VERSION}", "--pack-destination", tmp, "--silent"],
                capture_output=True, text=True, timeout=180, check=False,
            )  # fmt: skip
        except (OSError, subprocess.TimeoutExpired) as e:
            return f"npm pack failed ({type(e).__name__})"
        tgz = Path(tmp) / f"three-{THREE_VERSION}.tgz"
        if done.returncode != 0 or not tgz.is_file():
            last = (done.stderr.strip().splitlines() or ["no message"])[-1]
            return f"npm pack three@{THREE_VERSION} failed: {last}"
        dest.mkdir(parents=True, exist_ok=True)
        with tarfile.open(tgz) as tar:
            for member, name in _FILES.items():
                src = tar.extractfile(member)
                if src is None:
                    return f"the three@{THREE_VERSION} tarball lacks {member}"
                # each file whole or not at all (a rename in its folder): another process
                # may be reading the cache
                part = dest / f".{name}.{os.getpid()}.part"
                part.write_bytes(src.read())
                os.replace(part, dest / name)
    return None


def vendor_three(out_dir: Path) -> Vendored:
    """Put three.js into OUT/vendor/three/ (from the cache, else from npm)."""
    target = Path(out_dir) / VENDOR_DIR
    if _complete(target):
        return Vendored(True, "")
    cache = _cache_dir()
    if not _complete(cache):
        why = _npm_pack(cache)
        if why is not None:
            return Vendored(False, why)
    target.mkdir(parents=True, exist_ok=True)
    for name in _FILES.values():
        shutil.copyfile(cache / name, target / name)
    return Vendored(True, "")
