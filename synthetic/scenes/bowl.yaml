# A deep concave shell: the curvature loss penalises the concave inside, so a full-weight
# curvature term from step 0 tends to fill it in; the warm-up should keep it open.
name: bowl
description: >-
  concavity: a thin-walled hemispherical bowl with a ball inside (curvature warm-up)
seed: 0
image: {width: 128, height: 128}
cameras: {rig: hemisphere, views: 48, test_views: 8, radius: 3.0, fov_deg: 45.0, min_elevation_deg: -30.0}
lights:
  ambient: 0.3
  sun: {azimuth_deg: 60.0, elevation_deg: 60.0, intensity: 0.75, shadows: true}
background: {type: sky}
materials:
  glaze: {type: checker, color_a: [0.9, 0.85, 0.7], color_b: [0.25, 0.35, 0.55], size: 0.12}
  ball: {type: noise, color: [0.7, 0.3, 0.3], amplitude: 0.3, frequency: 12.0}
objects:
  - type: intersection         # (sphere minus smaller sphere) below the rim plane
    material: glaze
    translate: [0.0, 0.0, 0.25]
    children:
      - type: subtraction
        children:
          - {type: sphere, radius: 0.85}
          - {type: sphere, radius: 0.77}
      - {type: plane, normal: [0.0, 0.0, 1.0], offset: 0.15}
  - {type: sphere, radius: 0.22, translate: [0.1, 0.05, -0.3], material: ball}
gt: {mesh_resolution: 512, points: 100000}
