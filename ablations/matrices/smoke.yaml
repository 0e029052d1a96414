# The CI matrix: two variants on a small sphere at a budget where a real surface forms (chamfer
# about 0.017 and F1@0.01 about 0.2 after 150 steps, where 30 steps had left every metric at its
# clamp), so that its bars (tests/thresholds/smoke.yaml) see a core that got worse. Small
# encodings and fast schedules, chosen for CI time: not the papers' settings.
name: smoke
description: >-
  NG+P and AG on a 24x24, 8-view sphere, 150 steps with small hash grids and fast schedules;
  checks the pipeline and, with tests/thresholds/smoke.yaml, that the core still forms the surface.
base:
  train.steps: 150
  train.rays_per_batch: 256
  train.log_every: 25
  sampling.march_steps: 32
  sampling.grid_resolution: 32
  sampling.importance_samples: 16
  encoding.levels: 6
  encoding.log2_table_size: 12
  encoding.finest_resolution: 64
  color.grid_levels: 4
  color.grid_log2_table_size: 12
  color.grid_finest_resolution: 32
  schedule.start_levels: 2
  schedule.level_every: 20        # all six levels on by step 80
  schedule.lr_warmup: 10
  schedule.curvature_warmup: 50
  render.anneal_end: 50
  sdf.init_radius: 0.5            # the sphere's radius is 0.8: less to grow in 150 steps
  extract.resolution: 48
  eval.geometry_points: 20000     # the protocol's 10^6 points took most of the time
  eval.parts_points: 20000
variants:
  - {id: NG+P, label: NG+P, overrides: {}}
  - {id: AG, label: AG, overrides: {grad.mode: analytic, schedule.progressive: false}}
reference: NG+P
scenes:
  - name: sphere
    overrides:
      image.width: 24
      image.height: 24
      cameras.views: 8
      cameras.test_views: 2
      gt.mesh_resolution: 128
      gt.points: 5000
seeds: [0]  # the bars (tests/thresholds/smoke.yaml) were set from the spread of seeds 0-3
metrics: [chamfer, f1, normal_consistency, psnr]
timeout_s: 900
pictures: {size: 128}
