# city-block twice: the same layout again 16 units along +x, so twice the footprint (32 x 16) and
# twice the surface, flown by a drone grid of the same density (36 stops over 28 x 12 instead of
# 16 over 12 x 12) at the same height. Its normalised cube has twice the edge, eight times the
# volume: model.size=auto should pick about twice the table, not eight times (docs/capacity.md).
name: city-block-wide
description: >-
  airborne, twice city-block: its layout repeated along x (twice the footprint), the same flight
seed: 0
image: {width: 160, height: 120}
cameras:
  rig: airborne
  views: 144
  test_views: 16
  fov_deg: 60.0
  height: 14.0
  center: [8.0, 0.0]
  area: [14.0, 6.0]
  oblique_deg: 35.0
lights:
  ambient: 0.3
  sun: {azimuth_deg: 120.0, elevation_deg: 45.0, intensity: 0.8, shadows: true}
  variation: {exposure_std: 0.15, sun_jitter_deg: 5.0}
background: {type: sky}
bbox: [[-8.0, -8.0, -0.5], [24.0, 8.0, 5.0]]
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
  - type: union
    translate: [16.0, 0.0, 0.0]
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
    translate: [16.0, 0.0, 0.0]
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
