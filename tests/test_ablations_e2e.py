"""End to end with the real trainer: the bundled CI matrix (smoke: NG+P and AG on a 24×24
sphere, 150 steps, seed 0) through synthetic -> recon -> eval -> store -> report, on CPU, held
to its bars (tests/thresholds/smoke.yaml) — and failing them when the core gets worse.

Fast tier, two workers at one torch thread each: 2026-12-17 on the 2-core machine under a load
average of 5-8 from other jobs, the two runs took 51-59 s (NG+P) and 94 s (AG) each, the crippled
NG+P 36 s; a quiet machine is several times faster.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from ablations.cli import main
from ablations.store import Store

BARS = Path(__file__).parent / "thresholds" / "smoke.yaml"


def test_smoke_matrix_end_to_end_holds_its_bars(tmp_path, capsys):
    out = tmp_path / "out"
    args = ["--matrix", "smoke", "--out", str(out), "--no-progress", "--workers", "2"]
    assert main([*args, "--check", str(BARS)]) == 0, (out / "check.md").read_text()
    printed = capsys.readouterr()
    assert "check: fail 0, pass 8, not selected 0" in printed.out
    assert "ablate: warning" not in printed.err  # a real surface formed: no metric at its bound
    with Store(out / "results.sqlite", readonly=True) as store:
        rows = list(store.runs().values())
    assert sorted(r.variant for r in rows) == ["AG", "NG+P"]
    for r in rows:
        assert r.status == "ok", r.reason
        assert math.isfinite(r.metrics["chamfer"]) and 0 < r.metrics["chamfer"] < 0.05
        assert r.metrics["f1"] > 0.1 and r.metrics["protocol"] == "synthetic"
        assert r.cost["steps"] == 150 and r.cost["train_s"] > 0
        assert r.env["threads"] == 1 and r.cost["peak_mem_mb"] > 0
        folder = out / r.run_dir
        assert (folder / "mesh.ply").is_file() and (folder / "metrics.json").is_file()
        log = [json.loads(x) for x in (folder / "log.jsonl").read_text().splitlines()]
        log = [r for r in log if "losses" in r]  # curve points are lines of their own
        assert log and all("active_levels" in rec for rec in log)
    md = (out / "tables" / "main.md").read_text()
    assert "| NG+P | " in md and "| ref | 0/1 |" in md
    key = rows[0].scene_key
    assert (out / "pictures" / key / "gt.png").is_file() and (out / "gt" / f"{key}.ply").is_file()
    assert (out / "index.html").is_file() and (out / "check.md").is_file()


def test_a_core_that_got_worse_fails_the_bars(tmp_path, capsys):
    # test_ablations_check.NegatedEikonalTrainer flips L_eik's sign inside the worker (a worker
    # gets this process's sys.path, so it imports the test module too)
    out = tmp_path / "out"
    crippled = "test_ablations_check:NegatedEikonalTrainer"
    argv = ["--matrix", "smoke", "--out", str(out), "--no-progress", "--only", "NG+P",
            "--trainer", crippled, "--check", str(BARS)]  # fmt: skip
    assert main(argv) == 1
    assert "check: fail 4, pass 0, not selected 4" in capsys.readouterr().out
    with Store(out / "results.sqlite", readonly=True) as store:
        (rec,) = store.runs().values()
    assert rec.status == "ok" and rec.env["test_bug"] == "negated eikonal"
    md = (out / "check.md").read_text()
    # the run is there and ok: the bars fail on its figures, not on a missing run
    for metric in ("chamfer", "f1"):
        assert f"| FAIL | NG+P {metric} on sphere-40c1b404" in md
        assert f"{metric} beyond the bar" in md
    assert "not run" not in md and rec.metrics["chamfer"] > 2 * 0.01818
