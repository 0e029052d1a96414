# MegaSurf's second difficulty: low texture under changing light. A wide plaza of nearly
# uniform paving, flat constant-albedo roofs on low buildings around it, and strong per-view
# exposure changes (sigma 0.3 of log exposure) with 10 degrees of sun jitter, as between the
# flights of a drone survey.
name: city-plaza
description: >-
  airborne: a wide low-texture plaza and flat roofs under strong per-view exposure changes
seed: 0
image: {width: 160, height: 120}
cameras:
  rig: airborne
  views: 72
  test_views: 8
  fov_deg: 60.0
  height: 14.0
  center: [0.0, 0.0]
  area: [6.0, 6.0]
  oblique_deg: 35.0
lights:
  ambient: 0.3
  sun: {azimuth_deg: 150.0, elevation_deg: 50.0, intensity: 0.8, shadows: true}
  variation: {exposure_std: 0.3, sun_jitter_deg: 10.0}
background: {type: sky}
bbox: [[-8.0, -8.0, -0.5], [8.0, 8.0, 3.0]]
materials:
  paving: {type: noise, color: [0.62, 0.6, 0.56], amplitude: 0.03, frequency: 2.0}
  facade: {type: noise, color: [0.7, 0.66, 0.6], amplitude: 0.08, frequency: 4.0}
  roof: {type: constant, color: [0.58, 0.57, 0.55]}
objects:
  - {type: plane, normal: [0.0, 0.0, 1.0], offset: 0.0, material: paving}
  - type: union
    material: facade
    children:
      - {type: box, half_size: [1.6, 1.2, 0.80], translate: [-5.6, -5.6, 0.80]}
      - {type: box, half_size: [1.2, 2.4, 0.60], translate: [-6.0, 0.5, 0.60]}
      - {type: box, half_size: [2.0, 1.2, 1.00], translate: [0.5, -6.0, 1.00]}
      - {type: box, half_size: [1.4, 1.4, 0.70], translate: [5.6, 5.6, 0.70]}
      - {type: box, half_size: [1.2, 2.0, 0.90], translate: [6.0, -1.0, 0.90]}
      - {type: cylinder, radius: 0.5, height: 0.9, translate: [0.0, 0.0, 0.45]}
  - type: union
    material: roof
    children:
      - {type: box, half_size: [1.6, 1.2, 0.05], translate: [-5.6, -5.6, 1.65]}
      - {type: box, half_size: [1.2, 2.4, 0.05], translate: [-6.0, 0.5, 1.25]}
      - {type: box, half_size: [2.0, 1.2, 0.05], translate: [0.5, -6.0, 2.05]}
      - {type: box, half_size: [1.4, 1.4, 0.05], translate: [5.6, 5.6, 1.45]}
      - {type: box, half_size: [1.2, 2.0, 0.05], translate: [6.0, -1.0, 1.85]}
gt: {mesh_resolution: 512, points: 100000}
