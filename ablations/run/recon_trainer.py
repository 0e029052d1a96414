"""The real trainer: a synthetic scene (rendered) or a dataset folder (read, with its GT) ->
recon.train.train -> metrics.

Per worker process the last Dataset is cached (keyed by scene + scene overrides, or by the
dataset entry's data): the runner orders runs scene-major, so a worker renders or reads each
scene once. Imports of recon, synthetic and data are lazy so that the harness (and its tests
with a stub) never pays for torch.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np
import trimesh

from ablations.run.trainer import RunOutcome, RunSpec

__all__ = ["ReconTrainer", "eval_settings", "save_gt", "scene_dataset"]

_CACHE: dict[str, Any] = {}  # {key: Dataset}, at most one entry per process


def _synthetic() -> tuple[Any, Any, Any]:
    """(load_scene, render, scene names) from the synthetic package."""
    from synthetic.library import load_scene, scene_names
    from synthetic.render import render

    return load_scene, render, scene_names


def scene_dataset(scene: str, overrides: dict[str, Any], data: dict[str, Any] | None = None) -> Any:
    """The Dataset of a run: a bundled scene rendered, or a dataset entry read (cached, one per
    process)."""
    key = json.dumps([scene, overrides, data], sort_keys=True, default=str)
    if key not in _CACHE:
        _CACHE.clear()
        if data is not None:
            _CACHE[key] = _read(data)
        else:
            load_scene, render, _ = _synthetic()
            _CACHE[key] = render(load_scene(scene, overrides))
    return _CACHE[key]


def _read(data: dict[str, Any]) -> Any:
    """A dataset entry's Dataset (RunSpec.data): read and downscaled, its GT attached to be
    measured with the entry's protocol (DTU: the points in mm, ObsMask and plane as files)."""
    from data import load_dataset
    from eval.meshio import load_geometry

    ds = load_dataset(data["path"], data["fmt"], data["downscale"], data["max_side"])
    gt = data["gt"]
    if "points" in gt:  # a point cloud (a mesh file's vertices count as its points)
        geom = load_geometry(gt["points"], "GT points")
        ds.gt_points = np.asarray(geom.vertices if isinstance(geom, trimesh.Trimesh) else geom[0])
    if "mesh" in gt:
        ds.gt_mesh = load_geometry(gt["mesh"], "GT mesh")
    ds.gt_protocol = data["protocol"]
    ds.gt_params = {k: gt[k] for k in ("obs_mask", "plane") if k in gt}
    return ds


def save_gt(dataset: Any, path: Path | None) -> None:
    """Write the GT mesh once (atomically: a temporary name, then rename)."""
    if path is None or path.exists() or getattr(dataset, "gt_mesh", None) is None:
        return
    _export(dataset.gt_mesh, path)


def _export(mesh: Any, path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.{os.getpid()}.tmp.ply")
    mesh.export(tmp)
    os.replace(tmp, path)


def eval_settings() -> Any:
    """recon's default evaluation settings (EvalConfig): how every run's mesh is scored, also a
    command method's (ablations/run/command_trainer.py)."""
    from recon.config import make_config

    return make_config({}).eval


class ReconTrainer:
    """Implements ablations.run.trainer.Trainer with recon (config, train) and synthetic
    (scenes)."""

    def known_scenes(self) -> list[str]:
        return list(_synthetic()[2]())

    def validate_config(self, overrides: dict[str, Any]) -> None:
        from recon.config import make_config

        make_config(overrides)

    def validate_scene(self, scene: str, overrides: dict[str, Any]) -> None:
        _synthetic()[0](scene, overrides)

    def budget_overrides(self, overrides: dict[str, Any], steps: int) -> dict[str, Any]:
        """The overrides that run `overrides` for `steps` steps, schedules scaled
        (recon/budget.py)."""
        from recon.budget import budget_overrides
        from recon.config import make_config

        return budget_overrides(make_config(overrides), steps)

    def scene_value(self, scene: str, overrides: dict[str, Any], key: str) -> Any:
        """The value of a scene key (defaults included): a stress axis's clean level."""
        from synthetic.stress import stress_value

        load_scene, _, _ = _synthetic()
        return stress_value(load_scene(scene, overrides), key)

    def write_gt(self, spec: RunSpec) -> None:
        """A bundled scene's GT mesh at spec.gt_path where it is missing (a committed report
        keeps only its preview), from the GT cache without rendering the views: the mesh
        `render` attaches to the scene's dataset. A dataset entry's GT is its own files."""
        if spec.data is not None or spec.gt_path is None or spec.gt_path.exists():
            return
        from synthetic.groundtruth import ground_truth

        load_scene, _, _ = _synthetic()
        mesh, _, _ = ground_truth(load_scene(spec.scene, spec.scene_overrides))
        _export(mesh, spec.gt_path)

    def validate_data(self, data: dict[str, Any]) -> None:
        """A dataset folder's layout can be told (or is the one named), before anything runs."""
        from data.formats import detect_format

        if data["fmt"] is None:
            detect_format(data["path"])

    def resolve(self, overrides: dict[str, Any]) -> dict[str, Any]:
        from recon.config import make_config
        from schema import to_dict

        return to_dict(make_config(overrides))

    def identity(self, resolved: dict[str, Any]) -> dict[str, Any]:
        """The resolved config without the knobs at their neutral value (the run id's input)."""
        from recon.config import Config
        from schema import from_dict, identity_dict

        return identity_dict(from_dict(Config, resolved))

    def context(self, resolved: dict[str, Any]) -> dict[str, Any]:
        """What changes a run's result outside its config: a MegaSurf run's prior comes from
        the prior cache, whose builds differ between versions (recon/prior/cache.py
        PRIOR_VERSION), and a model.size=auto run's sizes come from a rule that reads the data
        (recon/capacity.py CAPACITY_RULE_VERSION), so those versions join the run id; so do the
        compiled kernels where they run (recon.train.kernel_context)."""
        from recon.train import kernel_context

        out: dict[str, Any] = dict(kernel_context())
        if (resolved.get("prior") or {}).get("enabled"):
            from recon.prior.cache import PRIOR_VERSION

            out["prior_version"] = PRIOR_VERSION
        if (resolved.get("model") or {}).get("size") == "auto":
            from recon.capacity import CAPACITY_RULE_VERSION

            out["capacity_rule"] = CAPACITY_RULE_VERSION
        return out

    def views_context(self) -> dict[str, Any]:
        """What changes a scene's rendered views outside the scene (a command method's input):
        the compiled tracer renders them where the kernels load."""
        from recon.train import kernel_context

        return dict(kernel_context())

    def run(self, spec: RunSpec, out_dir: Path) -> RunOutcome:
        from recon.config import make_config
        from recon.train import train

        dataset = scene_dataset(spec.scene, spec.scene_overrides, spec.data)
        save_gt(dataset, spec.gt_path)
        cfg = make_config({**spec.overrides, "seed": spec.seed})
        result = train(cfg, dataset, out_dir, progress=spec.progress)
        # The checkpoint only serves a resume after a kill (the run is over now); dropping it
        # keeps a matrix's output small (a few MB per run otherwise).
        (out_dir / "checkpoint.pt").unlink(missing_ok=True)
        return RunOutcome(
            status=result.status,
            reason=result.reason,
            metrics=dict(result.metrics),
            mesh=str(result.mesh_path) if result.mesh_path else None,
            log=str(result.log_path) if result.log_path else None,
        )
