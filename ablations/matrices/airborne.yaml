# MegaSurf's claims in their own regime: airborne captures with shadows, exposure changes and
# low-texture surfaces (MegaSurf, Secs. 1 and 4), scored with UrbanScene3D's p % Averages and an
# F-score at a scene-scaled τ (docs/metrics.md, "Scene-scaled τ": 0.005 of the scene's extent).
# 3000 steps, twice the paper matrix's budget: hours per scene on two cores (`ablate --matrix
# airborne --dry-run --workers 2` estimates it from a store).
name: airborne
description: >-
  NG+P against MegaSurf (MS), its ablations (frozen proposal, no L_nocc) and its heavy
  PatchMatch prior on five airborne-style scenes: the city blocks, a city under a low sun, a
  low-texture plaza under changing exposure, and the csg-object under varying light.
base:
  train.steps: 3000
variants:
  - {id: NG+P, label: NG+P (Neuralangelo), overrides: {}}
  - id: MS
    label: MS (MegaSurf, light MVS prior)
    overrides: {prior.enabled: true, sampling.mode: proposal}
  - id: MS-frozen
    label: MS with the proposal frozen in stage 2
    overrides: {prior.enabled: true, sampling.mode: proposal, prior.freeze_proposal: true}
  - id: MS-nocc
    label: MS without L_nocc
    overrides: {prior.enabled: true, sampling.mode: proposal, prior.nocc_weight: 0}
  - id: MS-full
    label: MS with the heavy PatchMatch prior
    overrides: {prior.enabled: true, sampling.mode: proposal, prior.mvs_method: full}
reference: NG+P
scenes:
  - {name: city-block, overrides: {gt.tau: 0.08}}
  - {name: city-block-wide, overrides: {gt.tau: 0.08}}
  - {name: city-shadows, overrides: {gt.tau: 0.08}}
  - {name: city-plaza, overrides: {gt.tau: 0.08}}
  - {name: varying-light, overrides: {gt.tau: 0.01}}
seeds: [0, 1, 2]
metrics: [overall50, overall95, chamfer, f1, psnr]
timeout_s: 14400
