"""Provenance of a run: library versions, device, host, and the git revision of the repository.

Versions come from the installed distributions (no import needed); the device is asked of torch
only when the process already imported it (a trainer did), so collecting the environment never
costs a torch import. Git is read with read-only commands and reports "unknown" without a
checkout.
"""

from __future__ import annotations

import functools
import importlib.metadata
import os
import platform
import socket
import subprocess
import sys
from pathlib import Path
from typing import Any

__all__ = ["environment", "git_state", "REPO_ROOT"]

REPO_ROOT = Path(__file__).resolve().parents[2]
_PACKAGES = ("torch", "numpy", "open3d", "trimesh", "surfbench")


def _version(dist: str) -> str:
    try:
        return importlib.metadata.version(dist)
    except importlib.metadata.PackageNotFoundError:
        return "not installed"


def _device() -> str:
    torch = sys.modules.get("torch")
    if torch is None:
        return "unknown (torch not loaded)"
    if torch.cuda.is_available():
        return f"cuda:{torch.cuda.get_device_name(0)}"
    return "cpu"


# generated outputs that live in the repository but are not code (pathspecs for `git status`)
_NOT_CODE = (":(exclude)reports",)


def _git(*args: str) -> str | None:
    try:
        out = subprocess.run(
            ["git", "-C", str(REPO_ROOT), *args], capture_output=True, text=True, timeout=10
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() if out.returncode == 0 else None


@functools.lru_cache(maxsize=1)
def git_state() -> dict[str, Any]:
    """{"git_rev": sha or "unknown", "git_dirty": bool | None} of the repository.

    Dirty means tracked files other than the generated reports differ from the revision: a
    matrix that writes its store under `reports/` would otherwise call its own runs dirty."""
    rev = _git("rev-parse", "HEAD")
    if rev is None:
        return {"git_rev": "unknown", "git_dirty": None}
    status = _git("status", "--porcelain", "--untracked-files=no", "--", ".", *_NOT_CODE)
    return {"git_rev": rev, "git_dirty": bool(status) if status is not None else None}


def environment(device: str | None = None) -> dict[str, Any]:
    """Versions, device, host and git state of this process (`device` overrides the guess)."""
    env: dict[str, Any] = {
        "python": platform.python_version(),
        **{name: _version(name) for name in _PACKAGES},
        "device": device or _device(),
        "hostname": socket.gethostname(),
        "platform": platform.platform(),
        "cpu_count": os.cpu_count(),
    }
    env.update(git_state())
    return env
