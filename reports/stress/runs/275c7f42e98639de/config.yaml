seed: 0
device: auto
encoding:
  levels: 8
  features: 2
  log2_table_size: 15
  base_resolution: 16
  finest_resolution: 256
  impl: auto
sdf:
  hidden: 64
  layers: 1
  feature_dim: 15
  init_radius: 0.2
  softplus_beta: 100.0
  bbox_padding: 0.05
color:
  hidden: 64
  layers: 2
  view_dependent: true
  grid_levels: 8
  grid_features: 2
  grid_log2_table_size: 15
  grid_finest_resolution: 256
  grid_progressive: false
background:
  kind: mlp
  hidden: 32
render:
  density: neus
  init_inv_s: 20.0
  inv_s_lr: 0.01
  anneal_end: 500
sampling:
  mode: grid
  uniform_samples: 4
  importance_samples: 12
  march_steps: 128
  grid_resolution: 64
  grid_every: 25
  grid_max_inv_s: 512.0
  coarse_samples: 32
  upsample_rounds: 2
  occupancy: true
  occupancy_start: 100
  occupancy_sharpness: 8.0
  occupancy_dilation: 1
grad:
  mode: analytic
  taps: 4
  eps_cells: 1.0
  analytic_impl: forward
schedule:
  progressive: true
  start_levels: 4
  level_every: 150
  curvature_warmup: 300
  curvature_eps_decay: false
  lr_warmup: 50
  lr_decay: cosine
  lr_final: 0.1
loss:
  rgb: l1
  eikonal_weight: 0.1
  curvature_weight: 0.0005
  box_points: 256
  mask_weight: 0.0
optim:
  lr_encoding: 0.01
  lr_mlp: 0.002
  lr_background: 0.01
  weight_decay: 0.01
  weight_decay_encoding: 0.0
  grad_clip: null
  fused: true
train:
  steps: 600
  rays_per_batch: 512
  error_sampling: 0.0
  time_limit_s: null
  log_every: 25
  checkpoint_every: 250
  surface_check_every: 100
  deterministic: false
extract:
  resolution: 96
  largest_component: false
  chunk: 65536
eval:
  render_test_views: true
  chunk_rays: 4096
  test_views: 4
  downscale: 1.0
  geometry_points: 200000
  parts: true
  parts_points: 50000
curve:
  enabled: true
  times:
  - 10.0
  - 20.0
  - 40.0
  - 80.0
  - 160.0
  - 320.0
  - 640.0
  - 1280.0
  - 2560.0
  steps: []
  resolution: 64
  points: 50000
prior:
  enabled: false
  stage1_steps: 300
  epsilon: 0.02
  prop_weight: 1.0
  stage1_eikonal: true
  nocc_weight: 0.1
  interlevel_weight: 1.0
  freeze_proposal: false
  proposal_samples:
  - 64
  - 32
  proposal_levels: 5
  proposal_finest: 128
  proposal_log2_table: 14
  proposal_hidden: 16
  lr_proposal: 0.01
  grid_samples: 0
  mvs_view_every: 2
  mvs_min_consistent: 0
  mvs_method: light
  mvs_patch: 5
  mvs_dilation: 2
  mvs_distinct_range: 0.0
  mvs_sigma_color: 0.0
model:
  size: manual
  cell_footprints: 1.0
  footprint_quantile: 0.5
  table_load: 16.0
  level_growth: 1.5
  hull_resolution: 64
