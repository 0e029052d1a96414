"""The trainer contract: the harness drives any method through this small Protocol.

The harness never imports a method directly; it talks to a `Trainer` (nerfbaselines' design;
docs/ablations.md, "The trainer contract"): the real adapter is
`ablations.run.recon_trainer.ReconTrainer`, tests pass a stub. A trainer must be picklable (it
travels to spawned worker processes and Ray workers).
"""

from __future__ import annotations

import importlib
import inspect
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, Protocol, runtime_checkable

__all__ = ["RunSpec", "RunOutcome", "Trainer", "TrainerLoadError", "load_trainer", "STATUSES"]

Status = Literal["ok", "failed", "diverged", "timeout"]
STATUSES: tuple[str, ...] = ("ok", "failed", "diverged", "timeout")


@dataclass(frozen=True)
class RunSpec:
    """One run of the matrix: a variant's overrides on one scene with one seed."""

    run_id: str  # hash of the resolved config + scene + scene overrides + seed
    variant: str  # variant id in the matrix (e.g. "NG+P")
    label: str  # the variant's display label
    scene: str  # scene name for the trainer
    scene_key: str  # unique, file-name-safe key of (scene, scene overrides)
    scene_overrides: dict[str, Any]
    seed: int
    overrides: dict[str, Any]  # base + variant + --set overrides (dotted keys), without the seed
    config: dict[str, Any]  # the fully resolved config (trainer.resolve) — provenance
    timeout_s: float | None = None
    gt_path: Path | None = None  # where the trainer may save the ground-truth mesh (once)
    progress: bool = False  # show the trainer's own progress bar
    # What changes the result but is not in the config (torch threads, the prior's version,
    # a dataset's identity): part of the run id (ablations/matrix/plan.py run_id), recorded
    # with the run.
    context: dict[str, Any] = field(default_factory=dict)
    # A dataset entry's data (ablations/matrix/plan.py data_spec): {path, fmt, downscale, max_side,
    # protocol, gt: {points, mesh, obs_mask, plane}}; None for a bundled scene
    data: dict[str, Any] | None = None
    # the ids of this run computed on the other implementation (ablations/matrix/plan.py
    # IMPLEMENTATION): shown where this one is not recorded, never taken for it by a resume
    alias_ids: tuple[str, ...] = ()


@dataclass(frozen=True)
class RunOutcome:
    """What one run produced. The trainer fills status/reason/metrics/paths; the executor the rest.

    `mesh` and `log` are file names relative to the run folder (None when absent).
    """

    status: Status
    reason: str = ""
    metrics: dict[str, Any] = field(default_factory=dict)  # metrics.json contents, with "cost"
    mesh: str | None = None
    log: str | None = None
    env: dict[str, Any] = field(default_factory=dict)
    started: float | None = None  # unix time
    finished: float | None = None
    wall_s: float | None = None  # wall time of the whole run (data + train + extract + eval)
    run_dir: str | None = None  # relative to the output folder, e.g. "runs/<id>"


@runtime_checkable
class Trainer(Protocol):
    """What the harness needs from a reconstruction method."""

    def known_scenes(self) -> list[str]:
        """Names of the scenes this trainer can load."""
        ...

    def validate_config(self, overrides: dict[str, Any]) -> None:
        """Raise ValueError (e.g. ConfigError) naming the bad key when `overrides` do not apply."""
        ...

    def validate_scene(self, scene: str, overrides: dict[str, Any]) -> None:
        """Raise ValueError naming the bad key when the scene overrides do not apply.

        A trainer that reads datasets (a matrix's entries with `data`) also defines
        `validate_data(data) -> None`, raising ValueError when the folder (RunSpec.data) cannot
        be read; the plan calls it once per entry whose data is there. A trainer whose
        scenes take stress axes may define `scene_value(scene, overrides, key) -> value`, the
        scene's value at a dotted key, against which the plan checks each axis's clean level."""
        ...

    def resolve(self, overrides: dict[str, Any]) -> dict[str, Any]:
        """The fully resolved config as a plain dict (hashed into the run id).

        A trainer may also define `identity(resolved) -> dict`, the part of it the run id is
        hashed from (recon leaves out knobs at their neutral value, schema.Neutral), so
        that a new knob that changes nothing keeps the ids of finished runs, and
        `context(resolved) -> dict`, what else changes the run's result (recon: the MVS prior's
        version for MegaSurf runs), which joins the id and the run's record, and
        `views_context() -> dict`, what changes a scene's rendered views (the input of a
        command variant, docs/methods.md), and `write_gt(spec) -> None`, which writes the
        scene's ground-truth mesh to `spec.gt_path` where it is missing, for a report built from
        a store whose run folders no longer hold it."""
        ...

    def run(self, spec: RunSpec, out_dir: Path) -> RunOutcome:
        """Train and evaluate one run, writing its files into `out_dir`.

        Returns status ok / failed / diverged; may raise (the executor records "failed"). May
        write the ground-truth mesh to `spec.gt_path` when that file does not exist yet.
        """
        ...


class TrainerLoadError(ValueError):
    """A --trainer spec that does not name an importable trainer."""


def load_trainer(spec: str) -> Trainer:
    """Load a trainer from "module:attr" (a class or factory called without arguments, or an
    instance). For tests and plugins; the default is the real ReconTrainer."""
    module_name, sep, attr = spec.partition(":")
    if not sep or not module_name or not attr:
        raise TrainerLoadError(f"--trainer {spec!r}: expected the form module:attr")
    try:
        module = importlib.import_module(module_name)
    except ImportError as e:
        raise TrainerLoadError(f"--trainer {spec!r}: cannot import {module_name!r} ({e})") from e
    if not hasattr(module, attr):
        raise TrainerLoadError(f"--trainer {spec!r}: module {module_name!r} has no {attr!r}")
    obj = getattr(module, attr)
    # A class object also "has" the Protocol's methods, so test for a class/function first.
    trainer = obj() if isinstance(obj, type) or inspect.isfunction(obj) else obj
    if not isinstance(trainer, Trainer):
        raise TrainerLoadError(f"--trainer {spec!r}: {attr!r} does not implement the Trainer API")
    return trainer
