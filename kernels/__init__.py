"""Compiled CPU kernels (`kernels/*.cpp`): one build path, one cache, one fallback.

Every source here is one op namespace (`TORCH_LIBRARY(surfbench_NAME, ...)` in NAME.cpp), and all
of them build into one library with torch.utils.cpp_extension (ATen and the op registry only, no
pybind: a third of the compile time; ninja compiles the sources in parallel) into
`$SURFBENCH_CACHE/kernels/kernels-torch<version>-<hash>/`, the hash being that of the sources and
the compiler flags. `load(NAME)` returns the `torch.ops.surfbench_NAME` namespace: a build that is
there loads in milliseconds, parallel processes that find none build it once (the build folder's
lock). Where it cannot be built (no compiler, no ninja) or `SURFBENCH_KERNELS=off`, `load`
returns None and prints one line on stderr, once per process, and the callers take their plain
PyTorch path (docs/encoding.md, "The compiled kernel"). `python -m kernels` builds the
library (the set-up script runs it).
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import torch

from data.cache import cache_root

__all__ = ["KERNELS", "build_dir", "load", "status"]

SOURCE_DIR = Path(__file__).resolve().parent
KERNELS = (
    "csg",
    "hashgrid",
    "mlp",
    "patchmatch",
    "softplus",
)  # NAME.cpp, op namespace surfbench_NAME
# No -march=native: a build must run on any x86-64 that shares the cache folder (a loop that pays
# for AVX2 has its own x86-64-v3 clone, chosen at load time). -fopenmp: ATen's parallel_for is
# inline OpenMP, serial without it; the libgomp it links is torch's own (same soname, already
# loaded), so there is one thread pool. -ffp-contract=off: no fused multiply-add in one clone and
# not the other, so every machine gets the same bits. -fno-trapping-math lets the vectoriser
# turn the loops' float selects into blends; like -fno-math-errno it changes no result.
CFLAGS = ("-O3", "-std=c++17", "-fopenmp", "-ffp-contract=off", "-fno-trapping-math",
          "-fno-math-errno")  # fmt: skip

_loaded: dict[str, Any] = {}
_failed: dict[str, str] = {}


def _check(name: str) -> None:
    if name not in KERNELS:
        raise ValueError(f"unknown kernel {name!r}; known: {', '.join(KERNELS)}")


def _sources() -> list[Path]:
    return [SOURCE_DIR / f"{name}.cpp" for name in KERNELS]


def build_dir() -> Path:
    """The cache folder of the library's build for these sources (headers included), flags and
    torch."""
    files = [*_sources(), *sorted(SOURCE_DIR.glob("*.h"))]
    body = b"".join(p.read_bytes() for p in files) + " ".join(CFLAGS).encode()
    digest = hashlib.sha256(body).hexdigest()
    version = torch.__version__.replace("+", "_")
    return cache_root() / "kernels" / f"kernels-torch{version}-{digest[:16]}"


def _disabled() -> bool:
    return os.environ.get("SURFBENCH_KERNELS", "on").strip().lower() in ("off", "0", "no")


def _build() -> None:
    from torch.utils import cpp_extension

    folder = build_dir()
    folder.mkdir(parents=True, exist_ok=True)
    # cpp_extension runs `ninja` from PATH: the PyPI ninja beside this interpreter comes first,
    # for a venv that is used without being activated
    os.environ["PATH"] = os.pathsep.join([str(Path(sys.executable).parent), os.environ["PATH"]])
    cpp_extension.load(
        name=f"surfbench_kernels_{folder.name.rsplit('-', 1)[1]}",
        sources=[str(p) for p in _sources()],
        build_directory=str(folder),
        extra_cflags=list(CFLAGS),
        extra_ldflags=["-fopenmp"],
        is_python_module=False,
        verbose=False,
    )


def _reason(err: BaseException) -> str:
    """One line for a failed build: the compiler's first error where it printed one."""
    lines = [ln.strip() for ln in str(err).splitlines() if ln.strip()]
    errors = [ln for ln in lines if "error:" in ln]
    return (errors or lines or [type(err).__name__])[0 if errors else -1]


def load(name: str) -> Any | None:
    """The `torch.ops.surfbench_NAME` namespace, or None (with one line on stderr) when the
    kernels cannot be built here or are switched off."""
    _check(name)
    if name in _loaded:
        return _loaded[name]
    if _failed:
        return None
    if _disabled():
        reason = "SURFBENCH_KERNELS=off"
    else:
        try:
            if not _loaded:
                _build()
            for other in KERNELS:
                _loaded[other] = getattr(torch.ops, f"surfbench_{other}")
            return _loaded[name]
        # what a build without a compiler, ninja or headers raises; a bug in a kernel that does
        # build is not caught here (it raises when called)
        except (OSError, RuntimeError, ImportError, subprocess.CalledProcessError) as err:
            reason = _reason(err)
    _failed["reason"] = reason
    print(
        f"surfbench: the compiled kernels are not available ({reason}); using the PyTorch paths",
        file=sys.stderr,
    )
    return None


def status() -> str:
    """'compiled' when the kernels load, else 'unavailable: <reason>'."""
    return "compiled" if load(KERNELS[0]) is not None else f"unavailable: {_failed['reason']}"


def main() -> int:
    """Build the kernels (or find them built); exit 1 if they cannot be built."""
    t0 = time.perf_counter()
    state = status()
    print(
        f"kernels: {', '.join(KERNELS)} {state} ({time.perf_counter() - t0:.1f} s, {build_dir()})"
    )
    return 0 if state == "compiled" else 1
