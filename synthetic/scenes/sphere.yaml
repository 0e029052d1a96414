name: sphere
description: >-
  sanity check: a textured unit-scale sphere (radius 0.8), the easiest possible surface
seed: 0
image: {width: 128, height: 128}
cameras: {rig: sphere, views: 48, test_views: 8, radius: 3.0, fov_deg: 45.0}
lights:
  ambient: 0.3
  sun: {azimuth_deg: 45.0, elevation_deg: 50.0, intensity: 0.75, shadows: true}
background: {type: sky}
materials:
  paint: {type: noise, color: [0.55, 0.5, 0.45], amplitude: 0.35, frequency: 8.0}
objects:
  - {type: sphere, radius: 0.8, material: paint}
gt: {mesh_resolution: 512, points: 100000}
