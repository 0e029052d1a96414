# For the end-to-end test: two variants, a tiny sphere, a few dozen steps, one seed.
# Checks the pipeline (scene -> train -> mesh -> metrics -> store -> report), not the numbers.
name: smoke
description: Two variants on a 16x16, 4-view sphere; checks the pipeline, not the numbers.
base:
  train.steps: 30
  train.rays_per_batch: 128
  train.log_every: 5
  sampling.march_steps: 32
  sampling.grid_resolution: 32
  extract.resolution: 32
  eval.geometry_points: 20000  # the protocol's 10^6 points took most of this matrix's time
  eval.parts_points: 20000
variants:
  - {id: NG+P, label: NG+P, overrides: {}}
  - {id: AG, label: AG, overrides: {grad.mode: analytic, schedule.progressive: false}}
reference: NG+P
scenes:
  - name: sphere
    overrides:
      image.width: 16
      image.height: 16
      cameras.views: 4
      cameras.test_views: 2
      gt.mesh_resolution: 128
      gt.points: 5000
seeds: [0]
metrics: [chamfer, f1, psnr]
timeout_s: 900
pictures: {size: 128}
