"""An external method in a few lines, as a matrix's command variant runs it (docs/methods.md):
read the exported training views, reconstruct, write the mesh. This one is the classical visual
hull from the masks (classical/hull.py).

    python examples/hull_method.py --data DIR --out DIR [--resolution 128]
"""

import argparse
import json
import time
from pathlib import Path

from classical import visual_hull
from data import load_dataset

p = argparse.ArgumentParser()
p.add_argument("--data", required=True)  # the views, in the layout the variant's `format` names
p.add_argument("--out", required=True)  # write mesh.ply here (and, optionally, method.json)
p.add_argument("--resolution", type=int, default=128)
args = p.parse_args()

t0 = time.perf_counter()
mesh = visual_hull(load_dataset(args.data), args.resolution)
mesh.export(Path(args.out) / "mesh.ply")
# optional: the method's own figures, which the store prefers to the command's wall time
(Path(args.out) / "method.json").write_text(json.dumps({"train_s": time.perf_counter() - t0}))
