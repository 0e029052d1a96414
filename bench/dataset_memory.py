"""`python -m bench dataset_memory [--views 49] [--width 1600] [--height 1200] [--data DIR]
[--baseline-views 8] [--keep DIR]`: peak memory of a DTU-sized dataset read from disk.

Renders the sphere scene (no shadows, a quick render) at DTU's size with `synth render --format
idr` into a temporary folder, made a foreign NeuS folder like DTU's (or takes `--data`), then
measures peak RSS (ru_maxrss) in fresh processes:
- `imports`: the process with data, recon and torch imported, nothing read (the floor);
- `load`: data.load_dataset (8-bit images and masks);
- `bank`: load + the training ray bank of recon (PixelRays: one int32 row per ray).
Side by side, on a dataset of `--baseline-views` views at the same size (the full-size baseline
needs ~10 GB): the same `bank` against the float path the harness had before, images as float32
and every ray precomputed (`float-bank`), as a ratio.
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any


def _rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # KiB on Linux


def _stage(stage: str, folder: str) -> dict[str, Any]:
    """Run one stage in this process; its figures (peak RSS at the end)."""
    import dataclasses

    import data
    import data.formats  # noqa: F401 - what load_dataset imports (pycolmap), in the floor too
    from data.dataset import to_float
    from recon.fields import Frame
    from recon.rays import RayBank

    out: dict[str, Any] = {"stage": stage}
    if stage != "imports":
        ds = data.load_dataset(folder)
        out.update(views=ds.num_views, hw=list(ds.hw), images_mb=ds.images.nbytes / 2**20)
        if stage == "float-bank":
            ds = dataclasses.replace(ds, images=to_float(ds.images))
        if stage in ("bank", "float-bank"):
            bank = RayBank.from_dataset(ds, ds.train_ids, Frame.for_dataset(ds, 0.05))
            out["rays"] = len(bank)
    out["peak_rss_mb"] = _rss_mb()
    return out


def _child(stage: str, folder: Path) -> dict[str, Any]:
    cmd = [sys.executable, "-m", "bench.dataset_memory", "--stage", stage, str(folder)]
    done = subprocess.run(cmd, check=True, capture_output=True, text=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def _render(out: Path, views: int, width: int, height: int) -> float:
    """`synth render --format idr` of the sphere at width x height, made a foreign NeuS folder
    as DTU's are: no surfbench.json, no gt/ (its per-pixel depth and normals, 1.9 GB at DTU's
    size, are no part of a real capture)."""
    import shutil
    import time

    sets = [
        f"image.width={width}", f"image.height={height}", f"cameras.views={views}",
        "cameras.test_views=0", "lights.sun.shadows=false", "gt.mesh_resolution=64",
        "gt.points=1000",
    ]  # fmt: skip
    cmd = [sys.executable, "-m", "synthetic.cli", "render", "--scene", "sphere", "--format", "idr"]
    t0 = time.perf_counter()
    subprocess.run([*cmd, "--out", str(out), "--set", *sets], check=True, capture_output=True)
    (out / "surfbench.json").unlink()
    shutil.rmtree(out / "gt")
    return time.perf_counter() - t0


def run(argv: list[str]) -> dict[str, Any]:
    ap = argparse.ArgumentParser(prog="python -m bench dataset_memory")
    ap.add_argument("--views", type=int, default=49)
    ap.add_argument("--width", type=int, default=1600)
    ap.add_argument("--height", type=int, default=1200)
    ap.add_argument("--baseline-views", type=int, default=8)
    ap.add_argument("--data", type=Path, help="measure this dataset folder instead of rendering")
    ap.add_argument("--keep", type=Path, help="render into this folder and keep it")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="surfbench-mem-") as tmp:
        root = args.keep or Path(tmp)
        full, small = args.data, root / f"small{args.baseline_views}"
        figures: dict[str, Any] = {}
        if full is None:
            full = root / f"dtu-sized{args.views}"
            figures["render_s"] = _render(full, args.views, args.width, args.height)
        _render(small, args.baseline_views, args.width, args.height)
        for stage in ("imports", "load", "bank"):
            figures[stage] = _child(stage, full)
        small_bank, float_bank = _child("bank", small), _child("float-bank", small)
        figures["small_bank"], figures["small_float_bank"] = small_bank, float_bank
        figures["float_over_8bit_bank_rss"] = float_bank["peak_rss_mb"] / small_bank["peak_rss_mb"]
        figures["bank_peak_gb"] = figures["bank"]["peak_rss_mb"] / 1024.0
    for key in ("imports", "load", "bank", "small_bank", "small_float_bank"):
        f = figures[key]
        print(f"{key:>18}: peak RSS {f['peak_rss_mb']:8.0f} MB  {f.get('views', '')} views "
              f"{f.get('hw', '')} {f.get('rays', '')} rays")  # fmt: skip
    return figures


if __name__ == "__main__":
    if len(sys.argv) == 4 and sys.argv[1] == "--stage":
        print(json.dumps(_stage(sys.argv[2], sys.argv[3])))
    else:
        raise SystemExit("run it as: python -m bench dataset_memory [options]")
