"""Training checkpoints: written atomically, tied to the config hash they were made with."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import torch

__all__ = ["save_checkpoint", "load_checkpoint", "CheckpointMismatch"]


class CheckpointMismatch(ValueError):
    """A checkpoint exists in the output directory but was written by another config."""


def save_checkpoint(path: str | Path, payload: dict[str, Any]) -> None:
    """torch.save to a temporary file, then rename: a kill never leaves half a checkpoint."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    torch.save(payload, tmp)
    os.replace(tmp, path)


def load_checkpoint(path: str | Path, config_hash: str) -> dict[str, Any] | None:
    """The checkpoint at path (None when there is none); raises CheckpointMismatch when it was
    made with another config, naming the file and the fix."""
    path = Path(path)
    if not path.exists():
        return None
    try:
        payload = torch.load(path, map_location="cpu", weights_only=False)
    except Exception as e:  # a truncated or foreign file: say which and what to do
        raise CheckpointMismatch(
            f"{path}: cannot read the checkpoint ({e}); delete it to start the run afresh"
        ) from e
    if payload.get("config_hash") != config_hash:
        raise CheckpointMismatch(
            f"{path} was written by another config (hash {payload.get('config_hash')}, this run "
            f"{config_hash}); use another --out directory or delete the checkpoint to start afresh"
        )
    return payload
