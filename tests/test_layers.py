"""The layer rules of docs/design.md ("Layers and imports"), read from the imports of every module
(ast: imports inside functions count too, relative ones are resolved)."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PROJECT = (
    "schema",
    "data",
    "kernels",
    "synthetic",
    "eval",
    "recon",
    "classical",
    "ablations",
    "bench",
)

# package -> the project packages its modules may import (besides itself)
ALLOWED = {
    "schema": set(),
    "data": {"schema"},
    "kernels": {"data"},  # the compiled CPU kernels; data for the cache folder
    "synthetic": {"data", "kernels", "schema"},
    "eval": {"data", "kernels", "schema", "synthetic"},
    "recon": {"data", "kernels", "schema", "synthetic", "eval"},
    # classical baselines: a dataset in, a mesh out, on recon's MVS prior (run as commands)
    "classical": {"data", "recon"},
    "ablations": {"data", "schema", "synthetic", "eval"},
    "bench": set(PROJECT),
}
# the only modules of a package that may import one more package
EXCEPTIONS = {
    # the ground truth of a synthetic scene: per-part labels, the synthetic-obs camera counts
    ("eval", "synthetic"): {"eval/part_metrics.py", "eval/run_figures.py"},
    # the harness runs recon through this one adapter (and is tested with a stub trainer)
    ("ablations", "recon"): {"ablations/run/recon_trainer.py"},
}
LIMITED = {("eval", "synthetic")}  # allowed, but only in the modules EXCEPTIONS names


def imported_modules(source: str, module: str, is_package: bool = False) -> list[str]:
    """The absolute names of the modules that `source` (the module `module`, e.g.
    'eval.part_metrics') imports; a relative import is resolved against `module`'s package."""
    package = module if is_package else module.rpartition(".")[0]
    names = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            names += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level == 0:
                names.append(node.module or "")
                continue
            base = package.split(".")
            base = base[: len(base) - (node.level - 1)] if node.level > 1 else base
            names.append(".".join([*base, *([node.module] if node.module else [])]))
    return names


def project_imports(path: Path) -> set[str]:
    """The project packages (PROJECT) that the module at `path` imports, itself excluded."""
    rel = path.relative_to(ROOT).with_suffix("")
    parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
    names = imported_modules(path.read_text(), ".".join(parts), rel.name == "__init__")
    tops = {n.split(".")[0] for n in names}
    return {t for t in tops if t in PROJECT and t != rel.parts[0]}


def violations(package: str) -> list[str]:
    found = []
    for path in sorted((ROOT / package).rglob("*.py")):
        rel = path.relative_to(ROOT).as_posix()
        for dep in sorted(project_imports(path)):
            excepted = rel in EXCEPTIONS.get((package, dep), set())
            allowed = dep in ALLOWED[package] and (package, dep) not in LIMITED
            if not (allowed or excepted):
                found.append(f"{rel} imports {dep}")
    return found


@pytest.mark.parametrize("package", PROJECT)
def test_every_package_keeps_its_layer(package):
    files = list((ROOT / package).rglob("*.py"))
    assert len(files) >= 2, f"{package}/: too few modules found, is the root right?"
    assert violations(package) == []


def test_the_exceptions_name_modules_that_exist():
    for (_, dep), paths in EXCEPTIONS.items():
        for rel in paths:
            assert (ROOT / rel).exists(), rel
            assert dep in project_imports(ROOT / rel), f"{rel} no longer imports {dep}: drop it"


def test_imports_are_read_from_functions_and_relative_forms():
    src = (
        "import numpy\nfrom eval.geometry import chamfer\n"
        "def f():\n    import recon.train as t\n    from . import sibling\n"
        "    from ..data import dataset\n    from .deep.mod import x\n"
    )
    assert imported_modules(src, "eval.sub.mod") == [
        "numpy",
        "eval.geometry",
        "recon.train",
        "eval.sub",
        "eval.data",
        "eval.sub.deep.mod",
    ]
    assert imported_modules("from . import a", "eval", is_package=True) == ["eval"]


def test_a_forbidden_import_is_reported(tmp_path, monkeypatch):
    # a copy of the rules over a fake tree: eval importing recon, and synthetic outside the list
    for rel, text in {
        "eval/__init__.py": "",
        "eval/bad.py": "def f():\n    from recon.train import train\n",
        "eval/also.py": "import synthetic.parts\n",
        "eval/part_metrics.py": "from synthetic.parts import part_names\n",
    }.items():
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text(text)
    monkeypatch.setitem(globals(), "ROOT", tmp_path)
    assert violations("eval") == ["eval/also.py imports synthetic", "eval/bad.py imports recon"]
