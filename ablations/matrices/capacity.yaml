# The model's size as a measured quantity (docs/capacity.md): NG+P at five sizes spanning about
# 83x in parameters (85,399 to 7,096,531; `default` is today's 870,907), and the size chosen from
# the data before training (model.size=auto, recon/capacity.py). Every rung sets each size knob
# the ladder moves; features per level (2), the base resolution (16) and the MLP depths stay.
# Level counts follow the same growth as auto's rule (at most 1.5x between levels).
name: capacity
description: >-
  How big a model each scene needs: chamfer against parameters and against training time for a
  ladder of hash-grid and MLP sizes (finest resolution 64 to 512, tables 2^12 to 2^18, MLP width
  32 to 128), and the size model.size=auto picks from the training views.
base: {}  # the recon defaults: NG+P
variants:
  - id: xs
    label: "xs: 64 / 2^12 / 32 wide"
    overrides:
      encoding: {levels: 5, finest_resolution: 64, log2_table_size: 12}
      sdf.hidden: 32
      color: {hidden: 32, grid_levels: 5, grid_finest_resolution: 64, grid_log2_table_size: 12}
  - id: s
    label: "s: 128 / 2^13 / 48 wide"
    overrides:
      encoding: {levels: 7, finest_resolution: 128, log2_table_size: 13}
      sdf.hidden: 48
      color: {hidden: 48, grid_levels: 7, grid_finest_resolution: 128, grid_log2_table_size: 13}
  - id: default
    label: "default: 256 / 2^15 / 64 wide"
    overrides: {}
  - id: l
    label: "l: 384 / 2^16 / 96 wide"
    overrides:
      encoding: {levels: 9, finest_resolution: 384, log2_table_size: 16}
      sdf.hidden: 96
      color: {hidden: 96, grid_levels: 9, grid_finest_resolution: 384, grid_log2_table_size: 16}
  - id: xl
    label: "xl: 512 / 2^18 / 128 wide"
    overrides:
      encoding: {levels: 10, finest_resolution: 512, log2_table_size: 18}
      sdf.hidden: 128
      color: {hidden: 128, grid_levels: 10, grid_finest_resolution: 512, grid_log2_table_size: 18}
  - id: auto
    label: "auto: sized from the data"
    overrides: {model.size: auto}
reference: default
scenes:
  - csg-object          # the four paper scenes
  - thin-rods
  - bowl
  - textureless-planes
  - bunny               # a real scan
  - city-block          # airborne: a large box, most of it empty
seeds: [0, 1]
metrics: [chamfer, f1, acc, comp, normal_consistency, psnr]
timeout_s: 14400
tables:
  - {name: main, kind: metrics, delta: [chamfer, f1]}
  - {name: cost, kind: cost, metrics: [train_s, steps_per_s, params, peak_mem_mb]}
  - {name: capacity, kind: capacity, within_pct: 5}
charts:
  metric: chamfer
  plots: [time, params, seeds, curves]
