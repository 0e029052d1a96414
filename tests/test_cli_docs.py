"""docs/design.md's command synopses name every option the parsers take, so they cannot drift
from the code (the parsers are the source; this test reads both)."""

from __future__ import annotations

import argparse
import re
from pathlib import Path

import pytest

DESIGN = Path(__file__).resolve().parents[1] / "docs" / "design.md"


def _parsers() -> dict[str, argparse.ArgumentParser]:
    from ablations.cli import build_parser as ablate
    from eval.cli import build_parser as recon_eval
    from recon.cli import build_parser as recon_train
    from synthetic.cli import build_parser as synth

    render = next(a for a in synth()._actions if isinstance(a, argparse._SubParsersAction)).choices[
        "render"
    ]
    return {"synth render": render, "recon-train": recon_train(), "recon-eval": recon_eval(),
            "ablate": ablate()}  # fmt: skip


def _options(parser: argparse.ArgumentParser) -> set[str]:
    return {s for a in parser._actions for s in a.option_strings
            if s.startswith("--") and s != "--help"}  # fmt: skip


def _synopsis(command: str) -> str:
    rows = [ln for ln in DESIGN.read_text().splitlines() if ln.startswith(f"| `{command} --")]
    assert len(rows) == 1, f"docs/design.md has {len(rows)} synopsis rows for {command}"
    return re.match(r"^\| `(.*?)` \|", rows[0]).group(1)  # the first cell (it holds `\|`)


@pytest.mark.parametrize("command", ["synth render", "recon-train", "recon-eval", "ablate"])
def test_the_synopsis_names_every_option(command):
    named = set(re.findall(r"--[a-z][a-z0-9-]*", _synopsis(command)))
    options = _options(_parsers()[command])
    assert options <= named, f"docs/design.md's {command} lacks {sorted(options - named)}"
    assert named <= options, f"docs/design.md's {command} names {sorted(named - options)}"
