"""A stand-in external method for the command-trainer tests (tests/test_ablations_methods.py):
it checks what the harness handed it and writes the sphere of radius 0.8, or misbehaves as
--mode says (exit 3, no mesh, an unreadable mesh, a hang with a child process)."""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import trimesh

p = argparse.ArgumentParser()
p.add_argument("--data", required=True)
p.add_argument("--out", required=True)
p.add_argument("--seed", type=int, default=0)
p.add_argument("--mode", default="ok", choices=["ok", "exit", "nomesh", "badmesh", "hang"])
args = p.parse_args()
data, out = Path(args.data), Path(args.out)
frames = json.loads((data / "transforms.json").read_text())["frames"]
seen = {
    "views": len(frames),
    "gt": (data / "gt").exists(),
    "seed": args.seed,
    "threads": os.environ.get("OMP_NUM_THREADS"),
}
(out / "seen.json").write_text(json.dumps(seen))
if args.mode == "exit":
    print("something broke", file=sys.stderr)
    sys.exit(3)
if args.mode == "hang":  # a child in the same process group, then wait forever
    child = subprocess.Popen(["sleep", "600"])
    (out / "child.pid").write_text(str(child.pid))
    time.sleep(600)
if args.mode == "badmesh":
    (out / "mesh.ply").write_text("ply\nthis is not a mesh\n")
elif args.mode == "ok":
    trimesh.creation.icosphere(subdivisions=4, radius=0.8).export(out / "mesh.ply")
    (out / "method.json").write_text(json.dumps({"train_s": 1.5, "note": "own figures"}))
