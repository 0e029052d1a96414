"""docs/config.md is the output of the command it names, so it cannot go stale."""

from __future__ import annotations

import re
from pathlib import Path

from recon.config import Config
from schema import all_keys
from schema.docs import page

DOC = Path(__file__).resolve().parents[1] / "docs" / "config.md"


def _specs() -> list[str]:
    m = re.search(r"^    python -m schema\.docs (.+) > docs/config\.md$", DOC.read_text(), re.M)
    assert m, "docs/config.md lost the command that generates it"
    return m.group(1).split()


def test_the_committed_reference_is_the_generators_output():
    assert _specs() == [
        "recon.config:Config",
        "synthetic.scene:Scene",
        "ablations.matrix.file:MatrixFile",
    ]
    assert DOC.read_text() == page(_specs()), (
        "docs/config.md is stale: regenerate it with the command at its top"
    )


def test_it_lists_every_key_of_the_three_schemas():
    text = DOC.read_text()
    for key in all_keys(Config):
        assert f"| `{key}` |" in text, key
    expected = [
        "`cameras` with `rig: airborne`", "| `oblique_deg` |", "`objects[i]` with `type: mesh`",
        "| `sign_rays` |", "`materials.<name>` with `type: noise`", "| `render.hit_eps` |",
        "### `variants[i]`", "| `timeout_s` |", "| `pictures.direction` |",
    ]  # fmt: skip
    for key in expected:
        assert key in text, key
    assert (
        "| `optim.lr_mlp` | float >= 0 | `0.002` | learning rate of the SDF and colour MLPs |"
        in text
    )
