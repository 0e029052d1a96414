# MegaSurf's first difficulty: heavy shadows. Tall, narrow blocks on a 3 x 3 grid with narrow
# streets between them, a low sun (20 degrees) whose cast shadows fill most of each street, and
# 104 training views from a denser drone grid. The streets' floor is seen mostly in shadow.
name: city-shadows
description: >-
  airborne: tall blocks and narrow streets under a low sun, streets in cast shadow, 104 drone views
seed: 0
image: {width: 160, height: 120}
cameras:
  rig: airborne
  views: 104
  test_views: 12
  fov_deg: 60.0
  height: 14.0
  center: [0.0, 0.0]
  area: [6.0, 6.0]
  oblique_deg: 35.0
lights:
  ambient: 0.2
  sun: {azimuth_deg: 30.0, elevation_deg: 20.0, intensity: 0.9, shadows: true}
  variation: {exposure_std: 0.1, sun_jitter_deg: 3.0}
background: {type: sky}
bbox: [[-8.0, -8.0, -0.5], [8.0, 8.0, 5.5]]
materials:
  asphalt: {type: noise, color: [0.45, 0.44, 0.42], amplitude: 0.15, frequency: 3.0}
  facade: {type: checker, color_a: [0.78, 0.72, 0.64], color_b: [0.32, 0.36, 0.44], size: 0.4}
  roof: {type: noise, color: [0.6, 0.58, 0.56], amplitude: 0.1, frequency: 2.0}
objects:
  - {type: plane, normal: [0.0, 0.0, 1.0], offset: 0.0, material: asphalt}
  - type: union
    material: facade
    children:
      - {type: box, half_size: [1.9, 1.9, 2.20], translate: [-4.6, -4.6, 2.20]}
      - {type: box, half_size: [1.9, 1.9, 1.60], translate: [-4.6, 0.0, 1.60]}
      - {type: box, half_size: [1.9, 1.9, 2.50], translate: [-4.6, 4.6, 2.50]}
      - {type: box, half_size: [1.9, 1.9, 1.90], translate: [0.0, -4.6, 1.90]}
      - {type: box, half_size: [1.9, 1.9, 2.40], translate: [0.0, 0.0, 2.40]}
      - {type: box, half_size: [1.9, 1.9, 1.70], translate: [0.0, 4.6, 1.70]}
      - {type: box, half_size: [1.9, 1.9, 2.30], translate: [4.6, -4.6, 2.30]}
      - {type: box, half_size: [1.9, 1.9, 2.00], translate: [4.6, 0.0, 2.00]}
      - {type: box, half_size: [1.9, 1.9, 2.45], translate: [4.6, 4.6, 2.45]}
  - type: union
    material: roof
    children:
      - {type: box, half_size: [1.9, 1.9, 0.05], translate: [-4.6, -4.6, 4.45]}
      - {type: box, half_size: [1.9, 1.9, 0.05], translate: [-4.6, 0.0, 3.25]}
      - {type: box, half_size: [1.9, 1.9, 0.05], translate: [-4.6, 4.6, 5.05]}
      - {type: box, half_size: [1.9, 1.9, 0.05], translate: [0.0, -4.6, 3.85]}
      - {type: box, half_size: [1.9, 1.9, 0.05], translate: [0.0, 0.0, 4.85]}
      - {type: box, half_size: [1.9, 1.9, 0.05], translate: [0.0, 4.6, 3.45]}
      - {type: box, half_size: [1.9, 1.9, 0.05], translate: [4.6, -4.6, 4.65]}
      - {type: box, half_size: [1.9, 1.9, 0.05], translate: [4.6, 0.0, 4.05]}
      - {type: box, half_size: [1.9, 1.9, 0.05], translate: [4.6, 4.6, 4.95]}
gt: {mesh_resolution: 512, points: 100000}
