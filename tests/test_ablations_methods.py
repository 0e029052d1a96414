"""Command variants (ablations/matrix/methods.py, ablations/run/command_trainer.py): the
schema's rules at load, a command run end to end on a small rendered sphere (export, run,
evaluation with the scene's protocol), its failures recorded without losing other runs, and its
run identity."""

from __future__ import annotations

import json
import os
import re
import sys
from pathlib import Path

import pytest
from test_ablations_stub import StubTrainer

from ablations import run_matrix
from ablations.cli import main
from ablations.matrix.methods import argv, method_identity
from ablations.matrix.model import MatrixError, parse_matrix
from ablations.matrix.plan import build_plan
from ablations.store import Store

METHOD = Path(__file__).parent / "methods" / "sphere_method.py"
# a sphere small enough to render and score in seconds
SCENE = ("{name: sphere, overrides: {image.width: 48, image.height: 48, cameras.views: 10, "
         "cameras.test_views: 2, gt.mesh_resolution: 96, gt.points: 20000}}")  # fmt: skip


def _command(mode: str = "ok", extra: str = "") -> str:
    return (f"{{kind: command, run: '{sys.executable} {METHOD} --data {{data}} --out {{out}} "
            f"--seed {{seed}} --mode {mode}', format: nerf{extra}}}")  # fmt: skip


def _matrix(tmp_path: Path, variants: list[str], seeds: str = "[0]") -> Path:
    text = "name: m\nvariants:\n" + "".join(f"  - {v}\n" for v in variants)
    text += f"scenes: [{SCENE}]\nseeds: {seeds}\nmetrics: [chamfer]\n"
    path = tmp_path / "m.yaml"
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    ("method", "says"),
    [
        ("{kind: command, run: '', format: nerf}", "empty command"),
        ("{kind: command, run: 'prog --out {out}', format: nerf}", "must name {data}"),
        ("{kind: command, run: 'prog {data} {out} {gpu}', format: nerf}", "unknown placeholder"),
        ("{kind: command, run: 'prog {data} {out}', format: blender}", "format"),
        ("{kind: command, run: 'prog {data} {out}', format: nerf, mesh: ../m.ply}", "inside"),
        ("{kind: script, run: 'prog {data} {out}', format: nerf}", "kind"),
        ("{kind: command, run: 'prog {data} {out', format: nerf}", "template"),
    ],
)
def test_a_bad_command_variant_is_refused_at_load(tmp_path, capsys, method, says):
    path = _matrix(tmp_path, [f"{{id: ext, method: {method}}}"])
    with pytest.raises(MatrixError, match="variants") as e:
        parse_matrix(path)
    assert says in str(e.value)
    # and `ablate` says so in one line per problem, exit 2, before anything runs
    assert main(["--matrix", str(path), "--out", str(tmp_path / "o"), "--no-progress"]) == 2
    assert says in capsys.readouterr().err
    assert not (tmp_path / "o" / "results.sqlite").exists()


def test_a_command_variant_takes_no_overrides(tmp_path):
    path = _matrix(
        tmp_path, [f"{{id: ext, overrides: {{grad.mode: analytic}}, method: {_command()}}}"]
    )
    with pytest.raises(MatrixError, match="takes no `overrides`"):
        parse_matrix(path)


def test_the_command_is_split_into_words_before_the_paths_go_in():
    """A path with a space stays one argument: no shell ever sees the command."""
    m = parse_matrix_method("prog --data {data} --out {out} --seed {seed}")
    words = argv(m, Path("/a b/data"), Path("/a b/out"), 3)
    assert words == ["prog", "--data", "/a b/data", "--out", "/a b/out", "--seed", "3"]


def parse_matrix_method(run: str):
    from ablations.matrix.methods import CommandMethod

    return CommandMethod.model_validate({"kind": "command", "run": run, "format": "idr"})


def test_the_run_id_follows_the_command_its_version_and_its_files(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    script = tmp_path / "method.py"
    script.write_text("print(1)\n")

    def rid(run: str, version: str | None = None) -> str:
        extra = f", version: '{version}'" if version else ""
        m = f"{{kind: command, run: '{run}', format: nerf{extra}}}"
        plan = build_plan(_matrix(tmp_path, [f"{{id: ext, method: {m}}}"]), StubTrainer())
        return plan.runs[0].run_id

    base = rid("python method.py {data} {out}")
    assert rid("python method.py {data} {out} --fast") != base
    assert rid("python method.py {data} {out}", "1.0") != base
    assert rid("python method.py {data} {out}", "1.0") == rid(
        "python method.py {data} {out}", "1.0"
    )
    script.write_text("print(2)\n")  # the script changed and no version says which it is
    assert rid("python method.py {data} {out}") != base
    ident = method_identity(parse_matrix_method("python method.py {data} {out}"), tmp_path)
    assert set(ident["files"]) == {"method.py"}


@pytest.fixture(scope="module")
def matrix_run(tmp_path_factory):
    """One matrix: the method that works, one per way of failing, and a stub core variant."""
    tmp = tmp_path_factory.mktemp("methods")
    variants = [
        "{id: NG+P, overrides: {}}",
        f"{{id: ext, method: {_command('ok')}}}",
        f"{{id: crash, method: {_command('exit')}}}",
        f"{{id: nomesh, method: {_command('nomesh')}}}",
        f"{{id: badmesh, method: {_command('badmesh')}}}",
        f"{{id: hang, method: {_command('hang', ', timeout_s: 4')}}}",
    ]
    path = _matrix(tmp, variants)
    out = tmp / "out"
    summary = run_matrix(path, out, trainer=StubTrainer(), progress=False, report=False)
    with Store(out / "results.sqlite", readonly=True) as st:
        records = {r.variant: r for r in st.runs().values()}
    return summary, records, out


def test_a_command_run_is_evaluated_as_the_cores_runs_are(matrix_run):
    _summary, records, out = matrix_run
    rec = records["ext"]
    assert rec.status == "ok", rec.reason
    m = rec.metrics
    # the sphere of radius 0.8 against the scene's exact GT: scored by the synthetic protocol
    assert m["protocol"] == "synthetic" and m["chamfer"] < 0.01 and m["f1"] > 0.9
    assert m["visible"] is not None and m["parts"] is not None
    assert m["method"]["exit"] == 0 and m["method"]["format"] == "nerf"
    assert rec.cost["train_s"] == 1.5  # the method's own figure (method.json)
    assert rec.cost["command_s"] > 0 and rec.cost["peak_mem_mb"] > 1
    assert rec.cost["peak_mem_source"] == "command (wait4)"
    run_dir = out / rec.run_dir
    seen = json.loads((run_dir / "method" / "seen.json").read_text())
    # the 10 training views and no GT, on the run's one thread
    assert seen == {"views": 10, "gt": False, "seed": 0, "threads": "1"}
    assert (run_dir / "method" / "mesh.ply").exists() and not (run_dir / "views").exists()
    assert rec.mesh == "method/mesh.ply"


def test_a_command_runs_mesh_is_recorded_in_its_method_folder_from_a_relative_out(
    tmp_path, monkeypatch
):
    """`ablate` writes to reports/<name>/ by default, a relative folder: the mesh's path in the
    run's record is still the one inside the run folder, not its bare name."""
    from ablations.run.folder import _relative

    monkeypatch.chdir(tmp_path)
    run = Path("reports") / "m" / "runs" / ".partial-abc"
    assert _relative(run / "method" / "mesh.ply", run) == "method/mesh.ply"
    assert _relative(tmp_path / run / "mesh.ply", run) == "mesh.ply"
    assert _relative("/elsewhere/mesh.ply", run) == "mesh.ply"


@pytest.mark.parametrize(
    ("variant", "says"),
    [
        ("crash", "exited with 3: something broke"),
        ("nomesh", "wrote no mesh at method/mesh.ply"),
        ("badmesh", "unreadable mesh"),
        ("hang", "timeout"),
    ],
)
def test_a_failing_command_is_a_recorded_failure(matrix_run, variant, says):
    summary, records, _out = matrix_run
    rec = records[variant]
    assert rec.status == "failed" and says in rec.reason, rec.reason
    assert rec.metrics["method"]["command"][0] == sys.executable
    assert records["NG+P"].status == "ok" and records["ext"].status == "ok"  # nothing else lost
    assert summary.exit_code == 0  # a failed run is a result, not an error of the matrix


def test_a_timeout_kills_the_commands_whole_process_group(matrix_run):
    _summary, records, out = matrix_run
    pid = int((out / records["hang"].run_dir / "method" / "child.pid").read_text())
    stat = Path(f"/proc/{pid}/stat")
    # gone, or a zombie no one has reaped yet (a container's init may not): not running
    assert not stat.exists() or stat.read_text().rsplit(")", 1)[1].split()[0] in ("Z", "X")
    assert records["hang"].metrics["method"]["timed_out"] is True


ROOT = Path(__file__).resolve().parents[1]


def test_the_bundled_example_runs_end_to_end_as_a_user_types_it(tmp_path, monkeypatch):
    """examples/hull_method.py through `ablate`, from the repository root as the docs say, on a
    small sphere: the store holds its scored run, the report its row, and the bundled
    examples/methods.yaml plans."""
    monkeypatch.chdir(ROOT)
    text = (ROOT / "examples" / "methods.yaml").read_text()
    assert "python examples/hull_method.py --data {data} --out {out}" in text
    hull = ("{kind: command, run: 'python examples/hull_method.py --data {data} --out {out} "
            "--resolution 64', format: nerf}")  # fmt: skip
    path = _matrix(tmp_path, ["{id: NG+P, overrides: {}}", f"{{id: hull, method: {hull}}}"])
    out = tmp_path / "out"
    assert main(["--matrix", str(path), "--out", str(out), "--no-progress",
                 "--trainer", "test_ablations_stub:StubTrainer"]) == 0  # fmt: skip
    with Store(out / "results.sqlite", readonly=True) as st:
        rec = {r.variant: r for r in st.runs().values()}["hull"]
    assert rec.status == "ok" and rec.metrics["chamfer"] < 0.05, rec.reason
    assert rec.metrics["method"]["command"][0] == sys.executable  # `python`: ablate's own
    # the report's summary ranks it beside the core's variant, with its figure and its time
    index = (out / "index.md").read_text()
    assert re.search(r"\| \d \| hull \| 0\.\d{4} \|", index), index[:2000]
    plan = build_plan(ROOT / "examples" / "methods.yaml", StubTrainer(), require_data=False)
    assert {r.variant for r in plan.runs} >= {"hull", "tsdf-light", "poisson-light"}


def test_a_command_run_saves_the_scenes_gt_mesh_for_the_report(tmp_path):
    """As recon's runs do: the report's pictures and viewer draw the GT from it."""
    path = _matrix(tmp_path, [f"{{id: ext, method: {_command('ok')}}}"])
    run_matrix(path, tmp_path / "out", trainer=StubTrainer(), progress=False, report=False)
    assert len(list((tmp_path / "out" / "gt").glob("*.ply"))) == 1


def test_an_interrupted_wait_takes_the_command_with_it(tmp_path):
    """Ctrl-C (or a stopped worker) while a command runs: its process group is killed, not left
    running in its own session."""
    import signal
    import threading

    from ablations.run.command_trainer import _run_command

    pidfile = tmp_path / "pid"
    words = [sys.executable, "-c",
             f"import os, time; open({str(pidfile)!r}, 'w').write(str(os.getpid())); "
             "time.sleep(600)"]  # fmt: skip

    def interrupt():
        while not pidfile.exists() or not pidfile.read_text():
            pass
        os.kill(os.getpid(), signal.SIGINT)

    threading.Thread(target=interrupt, daemon=True).start()
    with pytest.raises(KeyboardInterrupt):
        _run_command(words, tmp_path, None, tmp_path / "method", dict(os.environ))
    stat = Path(f"/proc/{pidfile.read_text()}/stat")
    assert not stat.exists() or stat.read_text().rsplit(")", 1)[1].split()[0] in ("Z", "X")
