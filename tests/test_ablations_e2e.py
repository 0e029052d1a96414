"""End to end with the real trainer: the bundled smoke matrix (2 variants, a 16×16 sphere)
through synthetic -> recon -> eval -> store -> report, on CPU.

Fast tier: 13.6 s on the 2-core machine once smoke.yaml scored 2e4 points per surface instead of
the protocol's 10^6 (it took 310 s before, most of it in the geometry evaluation).
"""

from __future__ import annotations

import json
import math

from ablations.cli import main
from ablations.store import Store


def test_smoke_matrix_end_to_end(tmp_path):
    out = tmp_path / "out"
    assert main(["--matrix", "smoke", "--out", str(out), "--no-progress"]) == 0
    with Store(out / "results.sqlite", readonly=True) as store:
        rows = list(store.runs().values())
    assert sorted(r.variant for r in rows) == ["AG", "NG+P"]
    for r in rows:
        assert r.status == "ok", r.reason
        assert math.isfinite(r.metrics["chamfer"]) and r.metrics["chamfer"] > 0
        assert r.metrics["protocol"] == "synthetic"
        assert r.cost["steps"] == 30 and r.cost["train_s"] > 0
        folder = out / r.run_dir
        assert (folder / "mesh.ply").is_file() and (folder / "metrics.json").is_file()
        log = [json.loads(x) for x in (folder / "log.jsonl").read_text().splitlines()]
        log = [r for r in log if "losses" in r]  # curve points are lines of their own
        assert log and all("active_levels" in rec for rec in log)
    md = (out / "tables" / "main.md").read_text()
    assert "| NG+P | " in md and "| ref | 0/1 |" in md
    key = rows[0].scene_key
    assert (out / "pictures" / f"{key}.png").is_file() and (out / "gt" / f"{key}.ply").is_file()
    assert (out / "index.html").is_file()
