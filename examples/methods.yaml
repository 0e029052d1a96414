# External and classical methods beside the reconstruction core (docs/methods.md):
#   ablate --matrix examples/methods.yaml --workers 2
name: methods
description: >-
  the neural core (NG+P) against classical baselines run as command variants: the visual hull
  of the masks (examples/hull_method.py), and the project's light and heavy PatchMatch depths
  fused by TSDF or screened Poisson (python -m classical)
variants:
  - id: NG+P
    label: NG+P (Neuralangelo)
  - id: hull
    label: visual hull (masks)
    method: {kind: command, run: "python examples/hull_method.py --data {data} --out {out}",
             format: nerf}
  - id: tsdf-light
    label: light MVS + TSDF
    method: {kind: command, run: "python -m classical tsdf --mvs light --data {data} --out {out}",
             format: nerf, version: classical-1}
  - id: tsdf-full
    label: heavy MVS + TSDF
    method: {kind: command, run: "python -m classical tsdf --mvs full --data {data} --out {out}",
             format: nerf, version: classical-1}
  - id: poisson-light
    label: light MVS + Poisson
    method: {kind: command,
             run: "python -m classical poisson --mvs light --data {data} --out {out}",
             format: nerf, version: classical-1}
reference: NG+P
scenes: [csg-object]
seeds: [0]
metrics: [chamfer, f1, overall50]
timeout_s: 3600
