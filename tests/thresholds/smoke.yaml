# Bars of the CI matrix (ablations/matrices/smoke.yaml), proposed by `ablate --propose-bars`
# on 2026-12-17 from a store of that matrix run at seeds 0, 1, 2, 3 (its seeds line set to
# [0, 1, 2, 3]; `ablate --matrix smoke4.yaml --workers 2 --out DIR`, then `ablate --matrix
# smoke4.yaml --out DIR --report-only --propose-bars tests/thresholds/smoke.yaml`), 8 ok runs at
# 1 torch thread each on the project's 2-core CPU machine, torch 2.13.0, with recon at commit
# 80bdd14 (the tree was dirty with harness changes only). The CI matrix runs seed 0 alone, so each
# bar is 3 single-seed standard deviations beyond the 4-seed mean. Seed 0 scored chamfer 0.0171 /
# F1 0.220 (NG+P) and 0.0176 / 0.202 (AG); a core with the eikonal term's sign flipped scored
# 0.0887 / 0.009 (NG+P, tests/test_ablations_e2e.py).
# Rule: per (variant, scene, metric), over the seeds that ran ok, a bar sits
# 3 seed standard deviations beyond the mean in the metric's bad direction
# (max = mean + 3σ where lower is better, min = mean − 3σ where higher is better),
# rounded outward to 4 significant digits. σ is the sample std (ddof 1), floored at
# 2 % of |mean| (cost figures: 50 %) and at half a unit of the metric's last
# table digit, so that a zero spread or a single seed never puts a bar on a run's exact
# figure. A metric at its worst bound (F1 0, a distance at the clamp) gets no bar.
# Review before committing: a bar is a promise that the method does at least this well.
matrix: "smoke"
aggregate: mean
provisional: false
bars:
  # NG+P on sphere-40c1b404, seeds 0,1,2,3:
  #   chamfer mean 0.016175, std 0.0006678, σ used 0.000668 -> max 0.01818
  #   f1 mean 0.22601, std 0.008453, σ used 0.00845 -> min 0.2006
  #   normal_consistency mean 0.98912, std 0.0002885, σ used 0.0198 (floored) -> min 0.9297
  #   psnr mean 25.202, std 0.2624, σ used 0.504 (floored) -> min 23.68
  - variant: "NG+P"
    scene: "sphere-40c1b404"
    chamfer: {max: 0.01818}
    f1: {min: 0.2006}
    normal_consistency: {min: 0.9297}
    psnr: {min: 23.68}
  # AG on sphere-40c1b404, seeds 0,1,2,3:
  #   chamfer mean 0.016779, std 0.0005774, σ used 0.000577 -> max 0.01852
  #   f1 mean 0.20585, std 0.004247, σ used 0.00425 -> min 0.1931
  #   normal_consistency mean 0.97931, std 0.001472, σ used 0.0196 (floored) -> min 0.9205
  #   psnr mean 25.418, std 0.2897, σ used 0.508 (floored) -> min 23.89
  - variant: "AG"
    scene: "sphere-40c1b404"
    chamfer: {max: 0.01852}
    f1: {min: 0.1931}
    normal_consistency: {min: 0.9205}
    psnr: {min: 23.89}
