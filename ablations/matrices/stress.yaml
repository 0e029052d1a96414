# Where each idea breaks: one stress axis at a time from the clean scene, on the training views
# only (docs/stress.md). The budget is a small one (64×64 images, 600 steps) so that the whole
# matrix (225 runs) fits an afternoon on two cores: the breaking points are those of this budget.
name: stress
description: >-
  NG+P, AG+P, NG, MegaSurf (MS) and a classical baseline (light MVS + TSDF) on csg-object along
  six stress axes: training views, pose noise, exposure changes, sun jitter, image noise and
  vanishing texture.
base:
  train.steps: 600
  train.rays_per_batch: 512
  extract.resolution: 96
  eval.geometry_points: 200000
  eval.parts_points: 50000
  eval.test_views: 4
  curve.points: 50000
  curve.resolution: 64
variants:
  - {id: NG+P, label: NG+P (Neuralangelo), overrides: {}}
  - {id: AG+P, label: AG+P (analytic gradients), overrides: {grad.mode: analytic}}
  - {id: NG, label: NG (no coarse-to-fine), overrides: {schedule.progressive: false}}
  - id: MS
    label: MS (MegaSurf, MVS prior)
    overrides: {prior.enabled: true, sampling.mode: proposal}
  - id: tsdf-light
    label: light MVS + TSDF (classical)
    method: {kind: command, run: "python -m classical tsdf --mvs light --data {data} --out {out}",
             format: nerf, version: classical-1}
reference: NG+P
scenes:
  - {name: csg-object, overrides: {image.width: 64, image.height: 64}}
seeds: [0, 1, 2]
metrics: [chamfer, acc, comp, f1, psnr]
timeout_s: 3600
stress:
  views: [48, 24, 12, 6]
  pose_rot_deg: [0.0, 1.0, 2.0, 4.0]
  lights.variation.exposure_std: [0.0, 0.25, 0.5]
  lights.variation.sun_jitter_deg: [0.0, 10.0, 20.0]
  image_noise: [0.0, 10.0, 20.0]
  texture: [scene, faint, constant]
