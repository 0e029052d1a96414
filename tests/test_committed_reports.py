"""The committed-report rule (docs/ablations.md, "What a committed report keeps") as .gitignore
implements it, for each report the repository commits."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).parent.parent
KEPT = ["results.sqlite", "index.html", "index.md", "NOTES.md", "claims.md", "tables/main.md",
        "charts/time.png", "pictures/csg-object/gt.png", "vendor/three/three.min.js",
        "viewer.js", "runs/abc/metrics.json", "runs/abc/config.yaml", "runs/abc/log.jsonl",
        "runs/abc/traceback.txt", "runs/abc/mesh.preview.js", "runs/abc/mesh.errors.js",
        "runs/abc/method/mesh.preview.js", "runs/abc/method/mesh.errors.js",
        "gt/k.preview.js", "gt/k.points.js"]  # fmt: skip
DROPPED = ["runs/abc/mesh.ply", "runs/abc/checkpoint.pt", "runs/abc/run.json",
           "runs/abc/method/mesh.ply", "runs/abc/method/method.json", "runs/abc/method.stdout",
           "runs/abc/mesh.preview.ply", "runs/.partial-abc/metrics.json",
           "runs/.old-abc/metrics.json", "gt/k.ply", ".lock", "results.sqlite-wal",
           "tables/.main.md.tmp"]  # fmt: skip


def _ignored(paths: list[str]) -> set[str]:
    done = subprocess.run(["git", "check-ignore", "--no-index", *paths], cwd=ROOT,
                          capture_output=True, text=True, check=False)  # fmt: skip
    assert done.returncode in (0, 1), done.stderr  # 1: none of them is ignored
    return set(done.stdout.split())


@pytest.mark.skipif(
    shutil.which("git") is None or not (ROOT / ".git").exists(), reason="needs a git checkout"
)
@pytest.mark.parametrize("report", ["paper", "capacity"])
def test_gitignore_keeps_what_a_committed_report_needs(report):
    kept = [f"reports/{report}/{p}" for p in KEPT]
    dropped = [f"reports/{report}/{p}" for p in DROPPED]
    assert _ignored(kept + dropped) == set(dropped)
    assert _ignored(["reports/quick/results.sqlite"]) == {"reports/quick/results.sqlite"}
