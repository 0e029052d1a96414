# MegaSurf's airborne setting in miniature: a 16 x 16 block of buildings seen by a drone grid
# (nadir + four oblique views per stop), textureless roofs, hard shadows and per-view exposure
# and sun changes. The bbox is the scene box, not [-1, 1]^3.
name: city-block
description: >-
  airborne: buildings on a ground plane from a drone grid, textureless roofs, shadows, exposure changes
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
  sun: {azimuth_deg: 120.0, elevation_deg: 45.0, intensity: 0.8, shadows: true}
  variation: {exposure_std: 0.15, sun_jitter_deg: 5.0}
background: {type: sky}
bbox: [[-8.0, -8.0, -0.5], [8.0, 8.0, 5.0]]
materials:
  asphalt: {type: noise, color: [0.42, 0.42, 0.4], amplitude: 0.12, frequency: 3.0}
  facade: {type: checker, color_a: [0.75, 0.7, 0.62], color_b: [0.3, 0.35, 0.42], size: 0.5}
  roof: {type: constant, color: [0.62, 0.6, 0.58]}
objects:
  - {type: plane, normal: [0.0, 0.0, 1.0], offset: 0.0, material: asphalt}
  - type: union
    material: facade
    children:
      - {type: box, half_size: [1.37, 1.58, 1.250], translate: [-5.0, -5.0, 1.250]}
      - {type: box, half_size: [1.62, 1.64, 0.840], translate: [-5.0, 0.0, 0.840]}
      - {type: box, half_size: [1.21, 1.79, 1.100], translate: [-5.0, 5.0, 1.100]}
      - {type: box, half_size: [1.36, 1.9, 1.385], translate: [0.0, -5.0, 1.385]}
      - {type: box, half_size: [1.79, 1.53, 1.615], translate: [0.0, 5.0, 1.615]}
      - {type: box, half_size: [1.31, 1.64, 1.920], translate: [5.0, -5.0, 1.920]}
      - {type: box, half_size: [1.57, 1.72, 1.655], translate: [5.0, 0.0, 1.655]}
      - {type: box, half_size: [1.24, 1.73, 1.550], translate: [5.0, 5.0, 1.550]}
      - {type: cylinder, radius: 1.2, height: 4.4, translate: [0.0, 0.0, 2.2]}
  - type: union
    material: roof
    children:
      - {type: box, half_size: [1.37, 1.58, 0.05], translate: [-5.0, -5.0, 2.550]}
      - {type: box, half_size: [1.62, 1.64, 0.05], translate: [-5.0, 0.0, 1.730]}
      - {type: box, half_size: [1.21, 1.79, 0.05], translate: [-5.0, 5.0, 2.250]}
      - {type: box, half_size: [1.36, 1.9, 0.05], translate: [0.0, -5.0, 2.820]}
      - {type: box, half_size: [1.79, 1.53, 0.05], translate: [0.0, 5.0, 3.280]}
      - {type: box, half_size: [1.31, 1.64, 0.05], translate: [5.0, -5.0, 3.890]}
      - {type: box, half_size: [1.57, 1.72, 0.05], translate: [5.0, 0.0, 3.360]}
      - {type: box, half_size: [1.24, 1.73, 0.05], translate: [5.0, 5.0, 3.150]}
      - {type: cylinder, radius: 1.2, height: 0.1, translate: [0.0, 0.0, 4.45]}
gt: {mesh_resolution: 512, points: 100000}
