# Neuralangelo's claims along the training budget: the paper trains 500,000 iterations, the
# paper matrix 1500 steps. Each variant runs at 1500, 3000 and 6000 steps with its schedule
# lengths scaled with the budget (docs/recon.md, "Budgets"); the claims table gives one verdict
# per claim and budget and charts each claim's Δ against the budget.
name: budget
description: >-
  NG+P, AG+P, NG and NG+P without curvature on csg-object and thin-rods at three budgets, the
  largest 4x the paper matrix's, to see whether Neuralangelo's claims turn with the budget.
base: {}
variants:
  - {id: NG+P, label: NG+P (Neuralangelo), overrides: {}}
  - {id: AG+P, label: AG+P (analytic gradients), overrides: {grad.mode: analytic}}
  - {id: NG, label: NG (no coarse-to-fine), overrides: {schedule.progressive: false}}
  - {id: NG+P-curv, label: NG+P without curvature loss, overrides: {loss.curvature_weight: 0}}
reference: NG+P
scenes: [csg-object, thin-rods]
seeds: [0, 1, 2]
metrics: [chamfer, acc, comp, f1, normal_consistency, psnr]
budgets: [1500, 3000, 6000]
timeout_s: 14400
