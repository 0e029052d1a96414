# The acceptance bars of model.size=auto (docs/capacity.md, "Auto against the default at the full
# budget"): on each object scene, auto uses at most 30 % of the default model's parameters, its
# mean chamfer over the seeds stays within 5 % of the default's, and it trains no slower. These
# are the design's targets, not bars set from a seed spread: a failing bar is a finding that
# docs/capacity.md explains scene by scene. Check the committed store:
#   ablate --matrix capacity --out reports/capacity --report-only --check tests/thresholds/capacity.yaml
# train_s comes from the matrix's runs, two side by side on two cores, so machine load moves it
# by more than auto and the default differ; `python -m bench train_pace --scene S` measures the
# ratio side by side in one process. city-block has no bar here: there auto's parameters should
# follow the occupied surface, not the volume (docs/capacity.md, "City-block against its
# twice-as-wide twin").
matrix: "capacity"
aggregate: mean
description: "model.size=auto against the default model: parameters, chamfer, training time"
ratios:
  - {ratio: auto / default, scene: csg-object, params: {max: 0.30}, chamfer: {max: 1.05}, train_s: {max: 1.0}}
  - {ratio: auto / default, scene: thin-rods, params: {max: 0.30}, chamfer: {max: 1.05}, train_s: {max: 1.0}}
  - {ratio: auto / default, scene: bowl, params: {max: 0.30}, chamfer: {max: 1.05}, train_s: {max: 1.0}}
  - {ratio: auto / default, scene: textureless-planes, params: {max: 0.30}, chamfer: {max: 1.05}, train_s: {max: 1.0}}
  - {ratio: auto / default, scene: bunny, params: {max: 0.30}, chamfer: {max: 1.05}, train_s: {max: 1.0}}
