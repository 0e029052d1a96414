"""Runs of a variant whose `method` is a command (ablations/matrix/methods.py; the contract is
docs/methods.md): export the scene's training views, run the command, evaluate its mesh with the
scene's protocol exactly as recon's own runs are evaluated.

`MethodRouter` is the trainer the runner hands to its executors: runs of command variants go to
`CommandTrainer`, every other run to the matrix's trainer (recon by default). Both are picklable,
so the local and the Ray executors run them alike.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from ablations.matrix.methods import METHOD_KEY, CommandMethod, argv, named_file
from ablations.run.trainer import RunOutcome, RunSpec, Trainer

__all__ = ["CommandTrainer", "MethodRouter", "TAIL_CHARS"]

TAIL_CHARS = 2000  # of the command's stdout and stderr, kept in metrics.json
DATA_DIR, OUT_DIR = "views", "method"  # {data} and {out}, inside the run's folder (a folder
# named after a package, e.g. data/, would shadow it for `python -m`, which puts the cwd first)
OWN_FIGURES = "method.json"  # optional, written by the command into {out}: its own train_s...


def _train_views(dataset: Any) -> Any:
    """The dataset as the method may see it: the training views and their cameras only, no
    held-out view and no ground truth (data.save_dataset writes a GT folder when there is one)."""
    from data import Dataset

    ids = list(dataset.train_ids)
    return Dataset(
        name=dataset.name,
        images=dataset.images[ids],
        K=dataset.K[ids],
        c2w=dataset.c2w[ids],
        train_ids=list(range(len(ids))),
        test_ids=[],
        bbox=dataset.bbox,
        masks=None if dataset.masks is None else dataset.masks[ids],
        sphere=dataset.sphere,
    )


def _tail(path: Path) -> str:
    text = path.read_text(errors="replace") if path.exists() else ""
    return text[-TAIL_CHARS:]


def _environment(threads: Any) -> dict[str, str]:
    """The worker's environment, with the run's thread count for the command's OpenMP/BLAS (and
    torch) pools: a command runs on the cores its run was given, as the core's runs do."""
    env = dict(os.environ)
    if isinstance(threads, int) and threads > 0:
        env.update({k: str(threads) for k in ("OMP_NUM_THREADS", "MKL_NUM_THREADS",
                                              "OPENBLAS_NUM_THREADS")})  # fmt: skip
    return env


def _run_command(
    words: list[str], cwd: Path, timeout_s: float | None, log: Path, env: dict[str, str]
) -> dict:
    """Run `words` (no shell) in its own process group, stdout and stderr to files; on a timeout
    the whole group is killed. Returns {exit, wall_s, timed_out, peak_mem_mb} (the peak of the
    command and the children it waited for: wait4's ru_maxrss)."""
    t0 = time.perf_counter()
    with (
        open(log.with_suffix(".stdout"), "wb") as out,
        open(log.with_suffix(".stderr"), "wb") as err,
    ):
        try:
            proc = subprocess.Popen(words, cwd=cwd, stdout=out, stderr=err, env=env,
                                    stdin=subprocess.DEVNULL, start_new_session=True)  # fmt: skip
        except OSError as e:  # no such program, not executable
            return {"exit": None, "wall_s": 0.0, "timed_out": False, "peak_mem_mb": None,
                    "error": f"cannot start {words[0]!r}: {e.strerror}"}  # fmt: skip
        timed_out, status, usage = False, 0, None
        try:
            while True:
                pid, status, usage = os.wait4(proc.pid, os.WNOHANG)
                if pid:
                    break
                if timeout_s is not None and time.perf_counter() - t0 > timeout_s:
                    timed_out = True
                    os.killpg(proc.pid, signal.SIGKILL)
                    _, status, usage = os.wait4(proc.pid, 0)
                    break
                time.sleep(0.02)
        except BaseException:  # interrupted (Ctrl-C, the worker stopped): the command goes too
            with contextlib.suppress(ProcessLookupError, ChildProcessError):  # already gone
                os.killpg(proc.pid, signal.SIGKILL)
                os.waitpid(proc.pid, 0)
            raise
        proc.returncode = os.waitstatus_to_exitcode(status)
    try:  # what is left of the group (a daemon the command started) goes with it
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    return {
        "exit": proc.returncode,
        "wall_s": time.perf_counter() - t0,
        "timed_out": timed_out,
        "peak_mem_mb": usage.ru_maxrss / 1024.0 if usage is not None else None,  # KiB on Linux
    }


def _own_figures(out: Path) -> dict[str, Any]:
    """{train_s, peak_mem_mb, ...} where the method wrote method.json; numbers only."""
    path = out / OWN_FIGURES
    if not path.exists():
        return {}
    try:
        doc = json.loads(path.read_text())
    except (OSError, ValueError):
        return {}
    if not isinstance(doc, dict):
        return {}
    return {k: float(v) for k, v in doc.items() if isinstance(v, (int, float)) and k != "status"}


def _command_failure(
    ran: dict, stderr_tail: str, timeout: float | None, mesh_path: Path, mesh_name: str
) -> str:
    """Why a command run failed before its mesh is read ("" when it did not)."""
    if ran.get("error"):
        return ran["error"]
    if ran["timed_out"]:
        return f"timeout: the command ran past {timeout:g} s"
    if ran["exit"] != 0:
        last = (stderr_tail.strip().splitlines() or ["no stderr"])[-1]
        return f"the command exited with {ran['exit']}: {last}"
    if not mesh_path.is_file():
        return f"the command wrote no mesh at {OUT_DIR}/{mesh_name}"
    return ""


def _read_mesh(path: Path, name: str) -> tuple[Any, str]:
    """(the mesh, "") or (None, why it cannot be scored: unreadable, points, no faces...)."""
    import trimesh

    from eval.meshio import load_geometry, mesh_problem

    try:
        mesh = load_geometry(path, "the method's mesh")
    except ValueError as e:  # load_geometry's "cannot read" (the file is there)
        return None, f"unreadable mesh: {e}"
    why = mesh_problem(mesh) if isinstance(mesh, trimesh.Trimesh) else "points only"
    return (None, f"{OUT_DIR}/{name}: {why}") if why else (mesh, "")


class CommandTrainer:
    """One run of a command method: the Trainer's `run` for RunSpec.config {"method": ...}."""

    def run(self, spec: RunSpec, out_dir: Path) -> RunOutcome:
        from ablations.run.recon_trainer import eval_settings, save_gt, scene_dataset
        from data import save_dataset
        from eval import run_figures

        method = CommandMethod.model_validate(spec.config[METHOD_KEY])
        out_dir = Path(out_dir)
        dataset = scene_dataset(spec.scene, spec.scene_overrides, spec.data)
        save_gt(dataset, spec.gt_path)  # the report's pictures and viewer read it, as for recon
        data_dir, method_dir = out_dir / DATA_DIR, out_dir / OUT_DIR
        t0 = time.perf_counter()
        save_dataset(_train_views(dataset), data_dir, method.format)
        export_s = time.perf_counter() - t0
        method_dir.mkdir(parents=True, exist_ok=True)
        words = argv(method, data_dir.resolve(), method_dir.resolve(), spec.seed)
        words = _interpreter(_absolute_files(words, Path.cwd()))
        # the matrix's timeout kills the whole worker: the command's own comes first, so that
        # its process group is killed and the failure recorded here
        timeout = method.timeout_s or (0.9 * spec.timeout_s if spec.timeout_s else None)
        env = _environment(spec.context.get("threads"))
        ran = _run_command(words, out_dir, timeout, out_dir / "method", env)
        record = {
            "kind": method.kind, "command": words, "format": method.format,
            "version": method.version, "exit": ran["exit"], "timed_out": ran["timed_out"],
            "wall_s": ran["wall_s"], "stdout_tail": _tail(out_dir / "method.stdout"),
            "stderr_tail": _tail(out_dir / "method.stderr"),
        }  # fmt: skip
        own = _own_figures(method_dir)
        metrics = run_figures.empty_metrics()
        metrics["method"] = record
        cost: dict[str, Any] = {
            "train_s": own.get("train_s", ran["wall_s"]),
            "command_s": ran["wall_s"],
            "export_s": export_s,
            "peak_mem_mb": own.get("peak_mem_mb", ran["peak_mem_mb"]),
            "peak_mem_source": "method.json" if "peak_mem_mb" in own else "command (wait4)",
            "device": "command",
        }
        metrics["cost"] = cost
        mesh_path = method_dir / method.mesh
        reason = _command_failure(ran, record["stderr_tail"], timeout, mesh_path, method.mesh)
        mesh = None
        if not reason:
            mesh, reason = _read_mesh(mesh_path, method.mesh)
        status = "failed" if reason else "ok"
        if status == "ok":
            # the evaluation of recon's own runs, at its default settings
            ev = eval_settings()
            t1 = time.perf_counter()
            metrics.update(run_figures.geometry_figures(mesh, dataset, ev.geometry_points))
            geo_status, geo_reason = metrics.pop("status", "ok"), metrics.pop("reason", "")
            if geo_status != "ok":
                status, reason = "failed", f"geometry evaluation: {geo_reason}"
            elif ev.parts:
                metrics["parts"] = run_figures.part_figures(mesh, dataset, ev.parts_points)
            cost["geometry_s"] = time.perf_counter() - t1
        metrics.update(status=status, reason=reason)
        metrics = run_figures.finite_or_none(metrics)
        (out_dir / "metrics.json").write_text(json.dumps(metrics, indent=1, sort_keys=True))
        shutil.rmtree(data_dir, ignore_errors=True)  # the exported views: the scene makes them
        return RunOutcome(status=status, reason=reason, metrics=metrics,
                          mesh=str(mesh_path) if mesh is not None else None)  # fmt: skip


def _interpreter(words: list[str]) -> list[str]:
    """A command that starts with `python` or `python3` runs in the interpreter ablate runs in
    (its venv), whatever PATH says."""
    if words and words[0] in ("python", "python3"):
        return [sys.executable, *words[1:]]
    return words


def _absolute_files(words: list[str], base: Path) -> list[str]:
    """A word naming a file (methods.named_file) becomes its absolute path: the command itself
    runs in the run's folder."""
    return [str(named_file(w, base) or w) for w in words]


class MethodRouter:
    """The runner's trainer: command runs to CommandTrainer, the rest to `base`. It forwards the
    Trainer API (validation, resolve, identity, context) to `base`, which owns the config."""

    def __init__(self, base: Trainer):
        self.base = base
        self.command = CommandTrainer()

    def __getattr__(self, name: str) -> Any:  # known_scenes, validate_*, resolve, identity...
        if name in ("base", "command"):
            raise AttributeError(name)
        return getattr(self.base, name)

    def run(self, spec: RunSpec, out_dir: Path) -> RunOutcome:
        if METHOD_KEY in spec.config:
            return self.command.run(spec, out_dir)
        return self.base.run(spec, out_dir)
