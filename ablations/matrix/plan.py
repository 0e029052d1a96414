"""From a matrix file to the list of runs: trainer-backed validation, run ids, narrowing.

The whole matrix is validated before anything runs (config keys through `trainer.validate_config`,
scene names and scene overrides through `trainer.known_scenes` / `validate_scene`, a dataset
entry's folder and files, and its layout through the optional `trainer.validate_data`). A run
id is the hash of the resolved config + scene + scene overrides + seed (docs/ablations.md, "Runs
and their ids"), so the same configuration on the same scene is one run whatever the variant is
called; a dataset entry's run also hashes the data's identity (`data_identity`: the folder's
fingerprint, the read options, the protocol and the GT files).
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ablations.matrix.methods import METHOD_KEY, method_identity
from ablations.matrix.model import (
    DataSource,
    Matrix,
    MatrixError,
    SceneEntry,
    parse_matrix,
    resolve_matrix_path,
)
from ablations.run.trainer import RunSpec, Trainer
from schema import ConfigError, config_hash, did_you_mean, parse_override_args

__all__ = [
    "Plan",
    "build_plan",
    "parse_sets",
    "run_id",
    "run_context",
    "data_identity",
    "NEUTRAL_THREADS",
    "NO_DATA_ID",
    "IMPLEMENTATION",
    "other_implementation",
]

# the id shown for a run whose dataset is not there (--dry-run only: it cannot be hashed)
NO_DATA_ID = "(no data)"


@dataclass(frozen=True)
class Plan:
    matrix: Matrix
    sets: dict[str, Any]  # --set overrides applied to every variant
    runs: tuple[RunSpec, ...]  # the whole matrix: what the report covers
    selected: tuple[RunSpec, ...]  # after --only / --scenes / --seeds: what may run
    missing: tuple[str, ...] = ()  # dataset folders and files not found (runs: NO_DATA_ID)


# The thread count at which it is left out of the run id: every committed store was made at
# one thread per worker, so those runs keep the ids they were stored under.
NEUTRAL_THREADS = 1


# The context entry that names how a run is computed, not what it computes: the compiled kernels
# (recon.train.kernel_context) sum in another order than the PyTorch paths. A run recorded on the
# other implementation keeps its own id: a resumed matrix does not take it for this run. The
# report and the gates show it where this one is not recorded (docs/ablations.md,
# "Implementations"), so a store made across the kernels' arrival reads whole.
IMPLEMENTATION = ("kernels", "compiled")


def other_implementation(context: Mapping[str, Any]) -> dict[str, Any]:
    """`context` on the other implementation: the IMPLEMENTATION entry added or taken away."""
    key, value = IMPLEMENTATION
    out = dict(context)
    if out.get(key) == value:
        del out[key]
    else:
        out[key] = value
    return out


def run_context(trainer: Trainer, resolved: Mapping[str, Any], threads: int) -> dict[str, Any]:
    """What changes a run's result outside its config: the torch threads of its worker (they
    change the order of float sums) and whatever the trainer's optional `context(resolved)`
    adds (recon: the MVS prior's version for MegaSurf runs)."""
    ctx: dict[str, Any] = {"threads": int(threads)}
    extra = getattr(trainer, "context", None)  # optional (Trainer.resolve's docstring)
    if extra is not None:
        ctx.update(extra(dict(resolved)))
    return ctx


def run_id(
    config: Mapping[str, Any],
    scene: str,
    scene_overrides: Mapping[str, Any],
    seed: int,
    context: Mapping[str, Any] | None = None,
) -> str:
    """16 hex digits: config_hash(resolved config, {scene, scene_overrides, seed[, context]}).

    `context` (run_context) joins the hash without its neutral entries (threads at
    NEUTRAL_THREADS), so a run at one thread and without trainer context has the id of a run
    stored before the context joined the hash."""
    extra: dict[str, Any] = {"scene": scene, "scene_overrides": dict(scene_overrides), "seed": seed}
    ctx = {k: v for k, v in (context or {}).items() if (k, v) != ("threads", NEUTRAL_THREADS)}
    if ctx:
        extra["context"] = ctx
    return config_hash(dict(config), extra)


def parse_sets(sets: Iterable[str] | Mapping[str, Any] | None) -> dict[str, Any]:
    """--set items ("key=value") or a mapping -> {key: value}; raises ConfigError on bad items."""
    if sets is None:
        return {}
    if isinstance(sets, Mapping):
        return dict(sets)
    return parse_override_args(list(sets))


def _message(e: Exception) -> str:
    return str(e.args[0]) if isinstance(e, KeyError) and e.args else str(e)


def _attempt(problems: list[str], path: str, fn: Callable[..., Any], *args: Any) -> Any:
    try:
        return fn(*args)
    except (ValueError, KeyError) as e:  # ConfigError is a ValueError
        problems.append(f"{path}: {_message(e)}")
        return _FAILED


_FAILED = object()


def _variant_configs(m: Matrix, trainer: Trainer, sets: dict, problems: list[str]) -> dict:
    """Validate base, --set and each variant; return {variant id: combined overrides}."""
    base_ok = _attempt(problems, "base", trainer.validate_config, m.base) is not _FAILED
    sets_ok = True
    if "seed" in sets:
        problems.append("--set: 'seed' comes from the matrix's `seeds` (use --seeds)")
        sets_ok = False
    elif sets:
        sets_ok = _attempt(problems, "--set", trainer.validate_config, sets) is not _FAILED
    combined: dict[str, dict] = {}
    resolved: dict[str, str] = {}
    for v in m.variants:
        path = f"variants[{v.index}]"
        if v.method is not None:  # another program: the core's config does not apply
            combined[v.id] = {}
            continue
        if _attempt(problems, f"{path}.overrides", trainer.validate_config, v.overrides) is _FAILED:
            continue
        if not (base_ok and sets_ok):
            continue
        ov = {**m.base, **v.overrides, **sets}
        if v.budget is not None:
            scaled = _budget(problems, path, trainer, ov, v.budget)
            if scaled is _FAILED:
                continue
            ov = {**ov, **scaled}
        cfg = _attempt(problems, f"{path} (with base and --set)", trainer.resolve, ov)
        if cfg is _FAILED:
            continue
        blob = json.dumps(cfg, sort_keys=True, default=str)
        if blob in resolved:
            other = resolved[blob]
            why = " after --set" if sets else ""
            problems.append(f"{path}: {v.id!r} resolves to the same config as {other!r}{why}")
            continue
        resolved[blob] = v.id
        combined[v.id] = ov
    return combined


def _budget(problems: list[str], path: str, trainer: Trainer, ov: dict, steps: int) -> Any:
    """The overrides of a variant at a budget, through the trainer's optional
    `budget_overrides(overrides, steps)` (the core's: recon/budget.py)."""
    scale = getattr(trainer, "budget_overrides", None)
    if scale is None:
        problems.append(
            f"budgets: this trainer cannot scale a config to a budget "
            f"(it has no budget_overrides); {path} cannot run at {steps} steps"
        )
        return _FAILED
    return _attempt(problems, f"{path} at {steps} steps", scale, ov, steps)


def data_identity(src: DataSource) -> dict[str, Any]:
    """What a dataset entry's run id knows of its data: the folder's fingerprint (data/
    fingerprint.py: camera files by content, the others by size), the read options, the
    protocol and each GT file's fingerprint."""
    from data.fingerprint import file_fingerprint, fingerprint

    return {
        "fingerprint": fingerprint(src.path), "format": src.format, "downscale": src.downscale,
        "max_side": src.max_side, "protocol": src.protocol,
        "gt": {k: file_fingerprint(p) for k, p in sorted(src.gt.items())},
    }  # fmt: skip


def data_spec(src: DataSource) -> dict[str, Any]:
    """A dataset entry's data as RunSpec.data (plain types, for any executor): the folder, the
    read options, the protocol and the GT files."""
    return {
        "path": str(src.path), **src.read_options(), "protocol": src.protocol,
        "gt": {k: str(p) for k, p in src.gt.items()},
    }  # fmt: skip


def _check_data(s: SceneEntry, trainer: Trainer, problems: list[str]) -> None:
    """A dataset entry whose data is there: its layout, through the optional
    `trainer.validate_data(RunSpec.data)`; a trainer without it cannot take datasets."""
    check = getattr(trainer, "validate_data", None)
    if check is None:
        problems.append(f"scenes[{s.index}] ({s.name}): this trainer does not read datasets")
        return
    _attempt(problems, f"scenes[{s.index}].data", check, data_spec(s.data))


def _check_scenes(m: Matrix, trainer: Trainer, problems: list[str]) -> None:
    known = list(trainer.known_scenes())
    for s in m.scenes:
        path = f"scenes[{s.index}]"
        if s.data is not None:
            if not s.data.missing():
                _check_data(s, trainer, problems)
            continue
        if s.name not in known:
            problems.append(f"{path}: unknown scene {s.name!r}.{did_you_mean(s.name, known)}")
            continue
        where = f"{path}.overrides" if s.overrides else path
        if s.stress is not None:
            where = f"stress.{s.stress.axis.name} level {s.stress.level!r} on {path}"
        if _attempt(problems, where, trainer.validate_scene, s.name, s.overrides) is _FAILED:
            continue
        if s.stress is None and m.stress:
            _check_clean_levels(m, s, trainer, problems)


def _check_clean_levels(m: Matrix, s: SceneEntry, trainer: Trainer, problems: list[str]) -> None:
    """Each stress axis's first level is the clean scene's value (through the optional
    `trainer.scene_value(scene, overrides, key)`; a trainer without it is not checked)."""
    value_of = getattr(trainer, "scene_value", None)
    if value_of is None:
        return
    for axis in m.stress:
        value = _attempt(problems, f"stress.{axis.name}", value_of, s.name, s.overrides, axis.key)
        if value is not _FAILED and value != axis.levels[0]:
            problems.append(
                f"stress.{axis.name}: the first level is the clean value, and "
                f"scenes[{s.index}] ({s.label}) has {axis.key} = {value!r}, not "
                f"{axis.levels[0]!r}; start the levels with {value!r}"
            )


def _narrow(
    m: Matrix,
    only: list[str] | None,
    scenes: list[str] | None,
    seeds: list[int] | None,
    problems: list[str],
) -> tuple[set, set, set]:
    ids = [v.id for v in m.variants]
    # a variant as written names all its budgets (`--only NG+P`: NG+P@1500, NG+P@6000, ...)
    written = {w: {v.id for v in m.variants if v.written_id == w} for w in
               dict.fromkeys(v.written_id for v in m.variants)}  # fmt: skip
    for vid in only or []:
        if vid not in ids and vid not in written:
            known = list(dict.fromkeys([*ids, *written]))
            problems.append(f"--only: no variant {vid!r} in the matrix.{did_you_mean(vid, known)}")
    names = [s.name for s in m.scenes] + [s.key for s in m.scenes]
    for sc in scenes or []:
        if sc not in names:
            problems.append(f"--scenes: no scene {sc!r} in the matrix.{did_you_mean(sc, names)}")
    for sd in seeds or []:
        if sd not in m.seeds:
            problems.append(f"--seeds: {sd} is not in the matrix's seeds {list(m.seeds)}")
    keep_v = set().union(*({o} | written.get(o, set()) for o in only)) if only else set(ids)
    keep_s = {s.key for s in m.scenes if not scenes or s.name in scenes or s.key in scenes}
    keep_seed = set(seeds) if seeds else set(m.seeds)
    return keep_v, keep_s, keep_seed


def _expand(m: Matrix, trainer: Trainer, combined: dict[str, dict], threads: int) -> list[RunSpec]:
    """Scene-major (scene, variant, seed), so that a worker reuses its rendered scene."""
    runs = []
    identity = getattr(trainer, "identity", None)  # optional (Trainer.identity)
    for s in m.scenes:
        there = s.data is not None and not s.data.missing()
        data = data_identity(s.data) if there else None
        for v in m.variants:
            for seed in m.seeds:
                if v.method is not None:
                    # a command run: its id hashes the method (command text, version or the
                    # files it names), the scene, the seed, the threads and the renderer
                    cfg = {METHOD_KEY: v.method.model_dump(), "seed": seed}
                    views = getattr(trainer, "views_context", None)  # optional: the renderer
                    ctx = {"threads": int(threads), **(views() if views else {})}
                    body = {METHOD_KEY: method_identity(v.method, Path.cwd())}
                else:
                    cfg = trainer.resolve({**combined[v.id], "seed": seed})
                    ctx = run_context(trainer, cfg, threads)
                    body = identity(cfg) if identity else cfg
                if data is not None:
                    ctx["data"] = data
                rid = run_id(body, s.name, s.overrides, seed, ctx)
                alias = run_id(body, s.name, s.overrides, seed, other_implementation(ctx))
                runs.append(
                    RunSpec(
                        run_id=rid if s.data is None or there else NO_DATA_ID,
                        variant=v.id,
                        label=v.label,
                        scene=s.name,
                        scene_key=s.key,
                        scene_overrides=dict(s.overrides),
                        seed=seed,
                        overrides=dict(combined[v.id]),
                        config=cfg,
                        timeout_s=m.timeout_s,
                        context=ctx,
                        data=data_spec(s.data) if there else None,
                        alias_ids=(alias,) if s.data is None or there else (),
                    )  # fmt: skip
                )
    return runs


def build_plan(
    matrix: str | Path,
    trainer: Trainer,
    *,
    sets: Iterable[str] | Mapping[str, Any] | None = None,
    only: Iterable[str] | None = None,
    scenes: Iterable[str] | None = None,
    seeds: Iterable[int] | None = None,
    threads: int = NEUTRAL_THREADS,
    require_data: bool = True,
) -> Plan:
    """Parse, validate (everything, before any run) and expand a matrix into runs.

    Runs are ordered scene-major (scene, variant, seed) so that a worker reuses its rendered
    scene; `threads` is the torch thread count of the workers that will run them (part of the
    ids). Raises MatrixError listing every problem with its YAML path or command-line option;
    a dataset folder or GT file that is not there is one for a selected scene when
    `require_data` (else, and outside the selection, it is listed in `Plan.missing` and its
    runs get the id NO_DATA_ID).
    """
    m = parse_matrix(resolve_matrix_path(matrix))
    problems: list[str] = []
    try:
        set_map = parse_sets(sets)
    except ConfigError as e:
        raise MatrixError(str(m.path), [f"--set: {e}"]) from e
    combined = _variant_configs(m, trainer, set_map, problems)
    _check_scenes(m, trainer, problems)
    only, scenes, seeds = (list(x) if x else None for x in (only, scenes, seeds))
    keep_v, keep_s, keep_seed = _narrow(m, only, scenes, seeds, problems)
    missing = []
    for s in m.scenes:
        for line in s.data.missing() if s.data is not None else []:
            where = f"scenes[{s.index}] ({s.name}): {line}"
            (problems if require_data and s.key in keep_s else missing).append(where)
    if problems:
        raise MatrixError(str(m.path), problems)
    runs = _expand(m, trainer, combined, threads)
    selected = tuple(
        r for r in runs if r.variant in keep_v and r.scene_key in keep_s and r.seed in keep_seed
    )
    return Plan(m, set_map, tuple(runs), selected, tuple(missing))
