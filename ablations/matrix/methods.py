"""A matrix variant's `method`: another program to train and evaluate in place of recon.

    variants:
      - id: my-method
        method: {kind: command, run: "python my_method.py --data {data} --out {out} --seed {seed}",
                 format: nerf, mesh: mesh.ply}

The contract (what the command receives and must write, how it is timed and identified) is
docs/methods.md; ablations/run/command_trainer.py runs it. This module holds the schema and the
rules that are checked when the matrix is read, before anything runs.
"""

from __future__ import annotations

import hashlib
import shlex
import string
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import AfterValidator, Field

from schema import Positive, StrictModel

__all__ = [
    "CommandMethod",
    "METHOD_KEY",
    "PLACEHOLDERS",
    "REQUIRED",
    "argv",
    "method_identity",
    "named_file",
]

METHOD_KEY = "method"  # RunSpec.config of a command run: {"method": {...}, "seed": s}

PLACEHOLDERS = ("data", "out", "seed")  # what a `run` template may name
REQUIRED = ("data", "out")  # without them the command cannot find its input or its output
FORMATS = ("idr", "nerf", "colmap")  # data.save_dataset's layouts


def _fields(template: str) -> list[str]:
    """The {names} of a format template; ValueError on a malformed one."""
    try:
        return [f for _, f, _, _ in string.Formatter().parse(template) if f is not None]
    except ValueError as e:
        raise ValueError(f"not a valid template ({e})") from None


def _check_run(template: str) -> str:
    if not template.strip():
        raise ValueError("empty command")
    names = _fields(template)
    unknown = sorted({n for n in names if n not in PLACEHOLDERS})
    if unknown:
        known = ", ".join(f"{{{p}}}" for p in PLACEHOLDERS)
        raise ValueError(f"unknown placeholder {{{unknown[0]}}} (the command may use {known})")
    missing = [p for p in REQUIRED if p not in names]
    if missing:
        raise ValueError(
            f"the command must name {{{missing[0]}}} (where it reads the views and writes its mesh)"
        )
    try:
        shlex.split(template)
    except ValueError as e:
        raise ValueError(f"cannot split the command into words ({e})") from None
    return template


def _relative_file(name: str) -> str:
    p = Path(name)
    if not name or p.is_absolute() or ".." in p.parts:
        raise ValueError(f"{name!r}: a file name inside the output folder {{out}}")
    return name


class CommandMethod(StrictModel):
    """An external method run as a command (docs/methods.md)."""

    kind: Literal["command"] = Field(description="command: run a program on the exported views")
    run: Annotated[str, AfterValidator(_check_run)] = Field(
        description="the command line; {data}, {out} and {seed} are filled in per run "
        "(run as words, without a shell)"
    )
    format: Literal["idr", "nerf", "colmap"] = Field(
        description="the layout the training views are written in (docs/formats.md)"
    )
    mesh: Annotated[str, AfterValidator(_relative_file)] = Field(
        "mesh.ply", description="the mesh the command writes, relative to {out}"
    )
    version: str | None = Field(
        None,
        description="the method's version (part of the run id; default: the contents of the "
        "files the command names)",
    )
    timeout_s: Positive | None = Field(
        None, description="kill the command (its whole process group) after this many seconds"
    )


def argv(method: CommandMethod, data: Path, out: Path, seed: int) -> list[str]:
    """The command's words for one run: the template split first, then each word filled in, so
    that a path with spaces stays one argument."""
    values = {"data": str(data), "out": str(out), "seed": str(seed)}
    return [word.format(**values) for word in shlex.split(method.run)]


def named_file(word: str, base: Path) -> Path | None:
    """The file a word of the command names (a script, a config), relative to `base` (the
    folder ablate runs in, as for a shell) unless absolute; None for any other word."""
    p = Path(word) if Path(word).is_absolute() else base / word
    return p.absolute() if p.is_file() else None  # not resolve(): a venv's python is a link


def _named_files(method: CommandMethod, base: Path) -> dict[str, str]:
    """sha256 of each file the command names: what changes the method's result when no
    `version` says so."""
    out = {}
    for word in shlex.split(method.run):
        p = None if "{" in word else named_file(word, base)
        if p is not None:
            out[word] = hashlib.sha256(p.read_bytes()).hexdigest()[:16]
    return out


def method_identity(method: CommandMethod, base: Path) -> dict[str, Any]:
    """What a command run's id hashes beside the scene and the seed: the command text, the
    export format, the mesh name and the version (or the contents of the files the command
    names, relative to `base`, the folder ablate runs in)."""
    ident: dict[str, Any] = {"kind": method.kind, "run": method.run, "format": method.format,
                             "mesh": method.mesh}  # fmt: skip
    if method.version is not None:
        ident["version"] = method.version
    else:
        ident["files"] = _named_files(method, base)
    return ident
