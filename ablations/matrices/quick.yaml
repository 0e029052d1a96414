# The README's main job on a fresh machine: a few variants on one small scene, minutes on a CPU.
# Budgets are deliberately tiny (to be tuned with recon); they show the harness end to end,
# not the papers' numbers.
name: quick
description: >-
  NG+P against NG and NG+P without curvature on one small scene, tiny budget (a first look).
base:
  train.steps: 200
  train.rays_per_batch: 256
  extract.resolution: 64
variants:
  - {id: NG+P, label: NG+P (Neuralangelo), overrides: {}}
  - {id: NG, label: NG (no coarse-to-fine), overrides: {schedule.progressive: false}}
  # AG / AG+P are left to paper.yaml: with the analytic Laplacian (double backward) an AG run of
  # this matrix had done 150 of its 200 steps after 8 min, where NG+P runs trained in 12-77 s
  # (shared 2-core CPU) -- too slow for a first look of a few minutes.
  - {id: NG+P-curv, label: NG+P without curvature, overrides: {loss.curvature_weight: 0}}
reference: NG+P
scenes:
  - name: csg-object
    overrides: {image.width: 48, image.height: 48, cameras.views: 12}
seeds: [0, 1]
metrics: [chamfer, f1, normal_consistency, psnr]
timeout_s: 1800
