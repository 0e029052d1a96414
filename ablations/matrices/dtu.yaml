# The 15 DTU scans of IDR, NeuS and Neuralangelo, at 1/4 of their 1600x1200 (400x300), with the
# variants of the paper matrix and one masked run. The data is not shipped: put it under
# $SURFBENCH_DATA as docs/formats.md ("DTU") says; `ablate --matrix dtu --dry-run` lists what
# is missing. Geometry: the dtu protocol (mm) against DTU's points, observation masks and planes;
# mask_iou against the NeuS masks of the held-out views.
name: dtu
description: >-
  Neuralangelo's and MegaSurf's variants on the 15 standard DTU scans (NeuS's preprocessed
  folders, 1/4 scale), measured with DTU's protocol in mm. The runs without masks reconstruct the
  table and backdrop too (the papers' unmasked setting); NG+P+mask trains with the NeuS masks
  (loss.mask_weight 0.1), the masked setting the papers also report.
base:
  eval.test_views: 4  # of the 7 held-out views (every 8th of 49): their rendering costs ~ training
variants:
  - id: NG+P
    label: NG+P (Neuralangelo)
    overrides: {}
  - id: NG
    label: NG (no coarse-to-fine)
    overrides: {schedule.progressive: false}
  - id: AG+P
    label: AG+P (analytic gradients)
    overrides: {grad.mode: analytic}
  - id: AG
    label: AG (analytic, no coarse-to-fine)
    overrides: {grad.mode: analytic, schedule.progressive: false}
  - id: NG+P-curv
    label: NG+P without curvature loss
    overrides: {loss.curvature_weight: 0}
  - id: NG+P-warmup
    label: NG+P without curvature warm-up
    overrides: {schedule.curvature_warmup: 0}
  - id: MS
    label: MS (MegaSurf, MVS prior)
    overrides: {prior.enabled: true, sampling.mode: proposal}
  - id: MS-frozen
    label: MS with the proposal frozen in stage 2
    overrides: {prior.enabled: true, sampling.mode: proposal, prior.freeze_proposal: true}
  - id: MS-nocc
    label: MS without L_nocc
    overrides: {prior.enabled: true, sampling.mode: proposal, prior.nocc_weight: 0}
  - id: NG+P+mask
    label: NG+P with masks (loss.mask_weight 0.1)
    overrides: {loss.mask_weight: 0.1}
reference: NG+P
scenes:
  - {name: dtu24, data: dtu/dtu_scan24, format: idr, image: {downscale: 4}, protocol: dtu,
     gt: {points: dtu/Points/stl/stl024_total.ply, obs_mask: dtu/ObsMask/ObsMask24_10.mat,
          plane: dtu/ObsMask/Plane24.mat}}
  - {name: dtu37, data: dtu/dtu_scan37, format: idr, image: {downscale: 4}, protocol: dtu,
     gt: {points: dtu/Points/stl/stl037_total.ply, obs_mask: dtu/ObsMask/ObsMask37_10.mat,
          plane: dtu/ObsMask/Plane37.mat}}
  - {name: dtu40, data: dtu/dtu_scan40, format: idr, image: {downscale: 4}, protocol: dtu,
     gt: {points: dtu/Points/stl/stl040_total.ply, obs_mask: dtu/ObsMask/ObsMask40_10.mat,
          plane: dtu/ObsMask/Plane40.mat}}
  - {name: dtu55, data: dtu/dtu_scan55, format: idr, image: {downscale: 4}, protocol: dtu,
     gt: {points: dtu/Points/stl/stl055_total.ply, obs_mask: dtu/ObsMask/ObsMask55_10.mat,
          plane: dtu/ObsMask/Plane55.mat}}
  - {name: dtu63, data: dtu/dtu_scan63, format: idr, image: {downscale: 4}, protocol: dtu,
     gt: {points: dtu/Points/stl/stl063_total.ply, obs_mask: dtu/ObsMask/ObsMask63_10.mat,
          plane: dtu/ObsMask/Plane63.mat}}
  - {name: dtu65, data: dtu/dtu_scan65, format: idr, image: {downscale: 4}, protocol: dtu,
     gt: {points: dtu/Points/stl/stl065_total.ply, obs_mask: dtu/ObsMask/ObsMask65_10.mat,
          plane: dtu/ObsMask/Plane65.mat}}
  - {name: dtu69, data: dtu/dtu_scan69, format: idr, image: {downscale: 4}, protocol: dtu,
     gt: {points: dtu/Points/stl/stl069_total.ply, obs_mask: dtu/ObsMask/ObsMask69_10.mat,
          plane: dtu/ObsMask/Plane69.mat}}
  - {name: dtu83, data: dtu/dtu_scan83, format: idr, image: {downscale: 4}, protocol: dtu,
     gt: {points: dtu/Points/stl/stl083_total.ply, obs_mask: dtu/ObsMask/ObsMask83_10.mat,
          plane: dtu/ObsMask/Plane83.mat}}
  - {name: dtu97, data: dtu/dtu_scan97, format: idr, image: {downscale: 4}, protocol: dtu,
     gt: {points: dtu/Points/stl/stl097_total.ply, obs_mask: dtu/ObsMask/ObsMask97_10.mat,
          plane: dtu/ObsMask/Plane97.mat}}
  - {name: dtu105, data: dtu/dtu_scan105, format: idr, image: {downscale: 4}, protocol: dtu,
     gt: {points: dtu/Points/stl/stl105_total.ply, obs_mask: dtu/ObsMask/ObsMask105_10.mat,
          plane: dtu/ObsMask/Plane105.mat}}
  - {name: dtu106, data: dtu/dtu_scan106, format: idr, image: {downscale: 4}, protocol: dtu,
     gt: {points: dtu/Points/stl/stl106_total.ply, obs_mask: dtu/ObsMask/ObsMask106_10.mat,
          plane: dtu/ObsMask/Plane106.mat}}
  - {name: dtu110, data: dtu/dtu_scan110, format: idr, image: {downscale: 4}, protocol: dtu,
     gt: {points: dtu/Points/stl/stl110_total.ply, obs_mask: dtu/ObsMask/ObsMask110_10.mat,
          plane: dtu/ObsMask/Plane110.mat}}
  - {name: dtu114, data: dtu/dtu_scan114, format: idr, image: {downscale: 4}, protocol: dtu,
     gt: {points: dtu/Points/stl/stl114_total.ply, obs_mask: dtu/ObsMask/ObsMask114_10.mat,
          plane: dtu/ObsMask/Plane114.mat}}
  - {name: dtu118, data: dtu/dtu_scan118, format: idr, image: {downscale: 4}, protocol: dtu,
     gt: {points: dtu/Points/stl/stl118_total.ply, obs_mask: dtu/ObsMask/ObsMask118_10.mat,
          plane: dtu/ObsMask/Plane118.mat}}
  - {name: dtu122, data: dtu/dtu_scan122, format: idr, image: {downscale: 4}, protocol: dtu,
     gt: {points: dtu/Points/stl/stl122_total.ply, obs_mask: dtu/ObsMask/ObsMask122_10.mat,
          plane: dtu/ObsMask/Plane122.mat}}
seeds: [0]
metrics: [chamfer, acc, comp, mask_iou, psnr, ssim]
timeout_s: 14400
tables:
  - {name: main, kind: metrics, delta: [chamfer]}
  - name: cost
    kind: cost
    metrics: [train_s, prior_s, extract_s, steps_per_s, params, peak_mem_mb]
charts:
  metric: chamfer
  plots: [time, params, curves]
