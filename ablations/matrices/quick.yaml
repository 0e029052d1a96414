# The README's main job on a fresh machine: a few variants on one small scene, minutes on a CPU.
# Budgets are deliberately tiny (to be tuned with recon); they show the harness end to end,
# not the papers' numbers.
name: quick
description: >-
  NG+P against NG, AG+P and NG+P without curvature on one small scene, tiny budget (a first
  look).
base:
  train.steps: 200
  train.rays_per_batch: 256
  extract.resolution: 64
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
