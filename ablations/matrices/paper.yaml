# The variants of docs/design.md ("Variants"): Neuralangelo's ablations and MegaSurf's, on the
# scenes built for them, and two classical baselines run as commands.
# The MegaSurf runs build each scene's MVS prior once ($SURFBENCH_CACHE/prior) and report its cost
# as cost.prior_s.
name: paper
description: >-
  Neuralangelo's two ideas (numerical gradients, coarse-to-fine hash levels) and its curvature
  loss, one change at a time against the full method NG+P; MegaSurf's MVS prior (MS) with its
  proposal frozen in stage 2 and without its non-occupancy loss.
base: {}  # the recon defaults are the full method NG+P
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
  # classical baselines at the same views (docs/methods.md): MegaSurf's light MVS depths fused
  - id: tsdf-light
    label: light MVS + TSDF (classical)
    method: {kind: command, run: "python -m classical tsdf --mvs light --data {data} --out {out}",
             format: nerf, version: classical-1}
  - id: poisson-light
    label: light MVS + Poisson (classical)
    method: {kind: command,
             run: "python -m classical poisson --mvs light --data {data} --out {out}",
             format: nerf, version: classical-1}
reference: NG+P
scenes:
  - csg-object          # sharp edges and flat faces: gradient mode
  - thin-rods           # thin structures: coarse-to-fine
  - bowl                # concave smooth surface: curvature warm-up
  - textureless-planes  # no photometric texture: the regularisers carry the geometry
seeds: [0, 1, 2]
metrics: [chamfer, acc, comp, f1, normal_consistency, psnr, ssim]
timeout_s: 14400
tables:
  - {name: main, kind: metrics, delta: [chamfer, f1]}
  - name: cost
    kind: cost
    metrics: [train_s, prior_s, extract_s, steps_per_s, params, peak_mem_mb]
charts:
  metric: chamfer
  plots: [time, params, seeds, curves]
