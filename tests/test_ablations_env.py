"""Provenance: the git state recorded with every run."""

from __future__ import annotations

import shutil
import subprocess

import pytest

from ablations.run import env


def _git(root, *args):
    subprocess.run(["git", "-C", str(root), *args], check=True, capture_output=True)


@pytest.mark.skipif(shutil.which("git") is None, reason="needs git")
def test_git_state_is_dirty_for_code_changes_but_not_for_generated_reports(tmp_path, monkeypatch):
    (tmp_path / "reports").mkdir()
    (tmp_path / "reports" / "results.sqlite").write_text("store v1")
    (tmp_path / "code.py").write_text("x = 1\n")
    _git(tmp_path, "init", "-q")
    _git(tmp_path, "add", ".")
    _git(tmp_path, "-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qm", "init")
    monkeypatch.setattr(env, "REPO_ROOT", tmp_path)

    def state():
        env.git_state.cache_clear()
        return env.git_state()

    try:
        clean = state()
        assert len(clean["git_rev"]) == 40 and clean["git_dirty"] is False
        (tmp_path / "reports" / "results.sqlite").write_text("store v2")  # a matrix wrote it
        assert state()["git_dirty"] is False
        (tmp_path / "code.py").write_text("x = 2\n")
        assert state()["git_dirty"] is True
    finally:
        env.git_state.cache_clear()
