# Bars of the quick matrix (ablations/matrices/quick.yaml, the README's main job), proposed by
# `ablate --propose-bars` on 2026-12-17 from a store of that matrix run at seeds 0 to 5 (its
# seeds line set to [0, 1, 2, 3, 4, 5]; `ablate --matrix quick6.yaml --out DIR --workers 1
# --propose-bars tests/thresholds/quick.yaml`), 24 ok runs at 1 torch thread each on the
# project's 2-core CPU machine, torch 2.13.0, recon at commit c63336c (sampling with empty-space
# skipping, 4 + 12 samples per ray; the chamfer is the unclamped mean). The quick matrix runs
# seeds 0 and 1 and the bars hold their mean, so each bar is 3 single-seed standard deviations
# beyond the 6-seed mean: a 2-seed mean has 1/sqrt(2) of that spread. Check a store:
#   ablate --matrix quick --report-only --check tests/thresholds/quick.yaml
# Rule: per (variant, scene, metric), over the seeds that ran ok, a bar sits
# 3 seed standard deviations beyond the mean in the metric's bad direction
# (max = mean + 3σ where lower is better, min = mean − 3σ where higher is better),
# rounded outward to 4 significant digits. σ is the sample std (ddof 1), floored at
# 2 % of |mean| (cost figures: 50 %) and at half a unit of the metric's last
# table digit, so that a zero spread or a single seed never puts a bar on a run's exact
# figure. A metric at its worst bound (F1 0, a distance at the clamp) gets no bar.
matrix: "quick"
aggregate: mean
provisional: false
bars:
  # NG+P on csg-object-7fdf50e1, seeds 0,1,2,3,4,5:
  #   chamfer mean 0.057461, std 0.001254, σ used 0.00125 -> max 0.06123
  #   f1 mean 0.1552, std 0.008642, σ used 0.00864 -> min 0.1292
  #   normal_consistency mean 0.7687, std 0.004835, σ used 0.0154 (floored) -> min 0.7225
  #   psnr mean 20.211, std 0.1194, σ used 0.404 (floored) -> min 18.99
  - variant: "NG+P"
    scene: "csg-object-7fdf50e1"
    chamfer: {max: 0.06123}
    f1: {min: 0.1292}
    normal_consistency: {min: 0.7225}
    psnr: {min: 18.99}
  # NG on csg-object-7fdf50e1, seeds 0,1,2,3,4,5:
  #   chamfer mean 0.059043, std 0.0008764, σ used 0.00118 (floored) -> max 0.06259
  #   f1 mean 0.14776, std 0.007424, σ used 0.00742 -> min 0.1254
  #   normal_consistency mean 0.76519, std 0.007548, σ used 0.0153 (floored) -> min 0.7192
  #   psnr mean 20.184, std 0.09802, σ used 0.404 (floored) -> min 18.97
  - variant: "NG"
    scene: "csg-object-7fdf50e1"
    chamfer: {max: 0.06259}
    f1: {min: 0.1254}
    normal_consistency: {min: 0.7192}
    psnr: {min: 18.97}
  # AG+P on csg-object-7fdf50e1, seeds 0,1,2,3,4,5:
  #   chamfer mean 0.057416, std 0.001038, σ used 0.00115 (floored) -> max 0.06087
  #   f1 mean 0.15762, std 0.006509, σ used 0.00651 -> min 0.138
  #   normal_consistency mean 0.76462, std 0.007456, σ used 0.0153 (floored) -> min 0.7187
  #   psnr mean 20.212, std 0.05617, σ used 0.404 (floored) -> min 18.99
  - variant: "AG+P"
    scene: "csg-object-7fdf50e1"
    chamfer: {max: 0.06087}
    f1: {min: 0.138}
    normal_consistency: {min: 0.7187}
    psnr: {min: 18.99}
  # NG+P-curv on csg-object-7fdf50e1, seeds 0,1,2,3,4,5:
  #   chamfer mean 0.055155, std 0.001656, σ used 0.00166 -> max 0.06013
  #   f1 mean 0.16462, std 0.004977, σ used 0.00498 -> min 0.1496
  #   normal_consistency mean 0.76936, std 0.00527, σ used 0.0154 (floored) -> min 0.7231
  #   psnr mean 20.301, std 0.1118, σ used 0.406 (floored) -> min 19.08
  - variant: "NG+P-curv"
    scene: "csg-object-7fdf50e1"
    chamfer: {max: 0.06013}
    f1: {min: 0.1496}
    normal_consistency: {min: 0.7231}
    psnr: {min: 19.08}
