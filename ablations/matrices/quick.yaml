# The README's main job on a fresh machine: four variants on one small scene, about two minutes
# on two cores (scripts/run.sh runs two workers). The budget is tiny: the figures move between
# variants (no metric sits at a bound) and show the harness end to end, not the papers' numbers.
name: quick
description: >-
  NG+P against NG, AG+P and NG+P without curvature on one small scene, tiny budget (a first
  look).
base:
  train.steps: 200
  train.rays_per_batch: 256
  extract.resolution: 64
  # evaluation sized to the scene: 200k points per surface (the protocol's 10^6 took longer than
  # training), 2 held-out views, cheap curve points
  eval.geometry_points: 200000
  eval.parts_points: 50000
  eval.test_views: 2
  curve.points: 50000
  curve.resolution: 64
variants:
  - {id: NG+P, label: NG+P (Neuralangelo), overrides: {}}
  - {id: NG, label: NG (no coarse-to-fine), overrides: {schedule.progressive: false}}
  - {id: AG+P, label: AG+P (analytic gradients), overrides: {grad.mode: analytic}}
  - {id: NG+P-curv, label: NG+P without curvature, overrides: {loss.curvature_weight: 0}}
reference: NG+P
scenes:
  - name: csg-object
    overrides: {image.width: 48, image.height: 48, cameras.views: 12}
seeds: [0, 1]
metrics: [chamfer, f1, normal_consistency, psnr]
timeout_s: 1800
