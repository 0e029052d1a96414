# Large constant-albedo planes: photometric loss cannot tell where they are (shape-radiance
# ambiguity); only shading and shadow edges carry geometric information.
name: textureless-planes
description: >-
  shape-radiance ambiguity: large uniform floor and walls with hard shadows, little texture
seed: 0
image: {width: 128, height: 128}
cameras: {rig: hemisphere, views: 48, test_views: 8, radius: 3.0, fov_deg: 45.0, min_elevation_deg: 10.0}
lights:
  ambient: 0.25
  sun: {azimuth_deg: 35.0, elevation_deg: 40.0, intensity: 0.8, shadows: true}
background: {type: sky}
materials:
  plaster: {type: constant, color: [0.8, 0.8, 0.78]}
  wall: {type: constant, color: [0.7, 0.72, 0.75]}
  block: {type: noise, color: [0.5, 0.4, 0.3], amplitude: 0.3, frequency: 10.0}
  ball: {type: constant, color: [0.75, 0.55, 0.4]}
objects:
  - {type: box, half_size: [0.95, 0.95, 0.05], translate: [0.0, 0.0, -0.75], material: plaster}
  - type: union
    material: wall
    children:
      - {type: box, half_size: [0.05, 0.95, 0.6], translate: [-0.9, 0.0, -0.1]}
      - {type: box, half_size: [0.85, 0.05, 0.6], translate: [0.1, -0.9, -0.1]}
  - {type: box, half_size: [0.2, 0.2, 0.2], rotate: [0.0, 0.0, 25.0], translate: [-0.2, -0.1, -0.5], material: block}
  - {type: sphere, radius: 0.2, translate: [0.35, 0.35, -0.5], material: ball}
gt: {mesh_resolution: 512, points: 100000}
