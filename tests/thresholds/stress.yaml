# Holds bars proposed by `ablate --matrix stress --propose-bars` on 2026-12-22 from the store
# reports/stress/results.sqlite (matrix stress, sha256 d5b5fb4fc184f288; 225 runs; git revisions:
# 676681dcb245 (150), 996172543364 (75)). Rule: per variant and axis, the bar asks the variant to
# hold the axis to the last level below the low end of its breaking point's seed-bootstrap
# interval (docs/stress.md), the level every resample holds. Review before committing.
# Reviewed and committed 2026-12-22: each bar is the level the breaking-point rule held on every
# seed resample of the committed store; check it with
#   ablate --matrix stress --report-only --check tests/thresholds/stress.yaml
# (tests/test_ablations_check.py does, without rebuilding the report). The rule is on chamfer:
# F1 falls far sooner (reports/stress/NOTES.md).
matrix: "stress"
holds:
  # NG+P on csg-object-a516d1f4, views: holds (interval holds–holds, 3 seeds)
  - {variant: "NG+P", scene: "csg-object-a516d1f4", axis: "views", to: 6}
  # AG+P on csg-object-a516d1f4, views: holds (interval holds–holds, 3 seeds)
  - {variant: "AG+P", scene: "csg-object-a516d1f4", axis: "views", to: 6}
  # NG on csg-object-a516d1f4, views: holds (interval holds–holds, 3 seeds)
  - {variant: "NG", scene: "csg-object-a516d1f4", axis: "views", to: 6}
  # MS on csg-object-a516d1f4, views: holds (interval holds–holds, 3 seeds)
  - {variant: "MS", scene: "csg-object-a516d1f4", axis: "views", to: 6}
  # tsdf-light on csg-object-a516d1f4, views: breaks at 12 (interval 12–12, 3 seeds)
  - {variant: "tsdf-light", scene: "csg-object-a516d1f4", axis: "views", to: 24}
  # NG+P on csg-object-a516d1f4, pose_rot_deg: breaks at 4 (interval 4–4, 3 seeds)
  - {variant: "NG+P", scene: "csg-object-a516d1f4", axis: "pose_rot_deg", to: 2.0}
  # AG+P on csg-object-a516d1f4, pose_rot_deg: breaks at 4 (interval 2–4, 3 seeds)
  - {variant: "AG+P", scene: "csg-object-a516d1f4", axis: "pose_rot_deg", to: 1.0}
  # NG on csg-object-a516d1f4, pose_rot_deg: breaks at 4 (interval 4–4, 3 seeds)
  - {variant: "NG", scene: "csg-object-a516d1f4", axis: "pose_rot_deg", to: 2.0}
  # MS on csg-object-a516d1f4, pose_rot_deg: breaks at 2 (interval 2–2, 3 seeds)
  - {variant: "MS", scene: "csg-object-a516d1f4", axis: "pose_rot_deg", to: 1.0}
  # tsdf-light on csg-object-a516d1f4, pose_rot_deg: breaks at 1 (interval 1–1, 3 seeds)
  #   no bar: some resample breaks at the first stressed level
  # NG+P on csg-object-a516d1f4, lights.variation.exposure_std: holds (interval holds–holds, 3 seeds)
  - {variant: "NG+P", scene: "csg-object-a516d1f4", axis: "lights.variation.exposure_std", to: 0.5}
  # AG+P on csg-object-a516d1f4, lights.variation.exposure_std: holds (interval holds–holds, 3 seeds)
  - {variant: "AG+P", scene: "csg-object-a516d1f4", axis: "lights.variation.exposure_std", to: 0.5}
  # NG on csg-object-a516d1f4, lights.variation.exposure_std: holds (interval holds–holds, 3 seeds)
  - {variant: "NG", scene: "csg-object-a516d1f4", axis: "lights.variation.exposure_std", to: 0.5}
  # MS on csg-object-a516d1f4, lights.variation.exposure_std: holds (interval holds–holds, 3 seeds)
  - {variant: "MS", scene: "csg-object-a516d1f4", axis: "lights.variation.exposure_std", to: 0.5}
  # tsdf-light on csg-object-a516d1f4, lights.variation.exposure_std: holds (interval holds–holds, 3 seeds)
  - {variant: "tsdf-light", scene: "csg-object-a516d1f4", axis: "lights.variation.exposure_std", to: 0.5}
  # NG+P on csg-object-a516d1f4, lights.variation.sun_jitter_deg: holds (interval holds–holds, 3 seeds)
  - {variant: "NG+P", scene: "csg-object-a516d1f4", axis: "lights.variation.sun_jitter_deg", to: 20.0}
  # AG+P on csg-object-a516d1f4, lights.variation.sun_jitter_deg: holds (interval holds–holds, 3 seeds)
  - {variant: "AG+P", scene: "csg-object-a516d1f4", axis: "lights.variation.sun_jitter_deg", to: 20.0}
  # NG on csg-object-a516d1f4, lights.variation.sun_jitter_deg: holds (interval holds–holds, 3 seeds)
  - {variant: "NG", scene: "csg-object-a516d1f4", axis: "lights.variation.sun_jitter_deg", to: 20.0}
  # MS on csg-object-a516d1f4, lights.variation.sun_jitter_deg: holds (interval holds–holds, 3 seeds)
  - {variant: "MS", scene: "csg-object-a516d1f4", axis: "lights.variation.sun_jitter_deg", to: 20.0}
  # tsdf-light on csg-object-a516d1f4, lights.variation.sun_jitter_deg: holds (interval holds–holds, 3 seeds)
  - {variant: "tsdf-light", scene: "csg-object-a516d1f4", axis: "lights.variation.sun_jitter_deg", to: 20.0}
  # NG+P on csg-object-a516d1f4, image_noise: holds (interval holds–holds, 3 seeds)
  - {variant: "NG+P", scene: "csg-object-a516d1f4", axis: "image_noise", to: 20.0}
  # AG+P on csg-object-a516d1f4, image_noise: holds (interval holds–holds, 3 seeds)
  - {variant: "AG+P", scene: "csg-object-a516d1f4", axis: "image_noise", to: 20.0}
  # NG on csg-object-a516d1f4, image_noise: holds (interval holds–holds, 3 seeds)
  - {variant: "NG", scene: "csg-object-a516d1f4", axis: "image_noise", to: 20.0}
  # MS on csg-object-a516d1f4, image_noise: holds (interval holds–holds, 3 seeds)
  - {variant: "MS", scene: "csg-object-a516d1f4", axis: "image_noise", to: 20.0}
  # tsdf-light on csg-object-a516d1f4, image_noise: holds (interval holds–holds, 3 seeds)
  - {variant: "tsdf-light", scene: "csg-object-a516d1f4", axis: "image_noise", to: 20.0}
  # NG+P on csg-object-a516d1f4, texture: holds (interval holds–holds, 3 seeds)
  - {variant: "NG+P", scene: "csg-object-a516d1f4", axis: "texture", to: "constant"}
  # AG+P on csg-object-a516d1f4, texture: holds (interval holds–holds, 3 seeds)
  - {variant: "AG+P", scene: "csg-object-a516d1f4", axis: "texture", to: "constant"}
  # NG on csg-object-a516d1f4, texture: holds (interval holds–holds, 3 seeds)
  - {variant: "NG", scene: "csg-object-a516d1f4", axis: "texture", to: "constant"}
  # MS on csg-object-a516d1f4, texture: holds (interval holds–holds, 3 seeds)
  - {variant: "MS", scene: "csg-object-a516d1f4", axis: "texture", to: "constant"}
  # tsdf-light on csg-object-a516d1f4, texture: holds (interval holds–holds, 3 seeds)
  - {variant: "tsdf-light", scene: "csg-object-a516d1f4", axis: "texture", to: "constant"}
