# Rods from 0.015 to 0.05 radius (0.5 to 2 pixels wide at 128 px): coarse-to-fine hash levels
# must recover them; coarse levels alone smooth them away.
name: thin-rods
description: >-
  thin structures: rods and a wire ring 1-4 pixels wide on a base (coarse-to-fine)
seed: 0
image: {width: 128, height: 128}
cameras: {rig: sphere, views: 48, test_views: 8, radius: 3.0, fov_deg: 45.0}
lights:
  ambient: 0.35
  sun: {azimuth_deg: 30.0, elevation_deg: 55.0, intensity: 0.7, shadows: true}
background: {type: sky}
materials:
  base: {type: checker, color_a: [0.8, 0.8, 0.75], color_b: [0.3, 0.3, 0.35], size: 0.2}
  metal: {type: noise, color: [0.75, 0.35, 0.2], amplitude: 0.25, frequency: 14.0}
objects:
  - {type: box, half_size: [0.75, 0.75, 0.06], translate: [0.0, 0.0, -0.74], material: base}
  - type: union
    material: metal
    children:
      - {type: capsule, a: [-0.5, -0.5, -0.68], b: [-0.5, -0.5, 0.7], radius: 0.05}
      - {type: capsule, a: [0.5, -0.5, -0.68], b: [0.5, -0.5, 0.7], radius: 0.035}
      - {type: capsule, a: [0.5, 0.5, -0.68], b: [0.5, 0.5, 0.7], radius: 0.025}
      - {type: capsule, a: [-0.5, 0.5, -0.68], b: [-0.5, 0.5, 0.7], radius: 0.015}
      - {type: capsule, a: [-0.5, -0.5, 0.7], b: [0.5, 0.5, 0.7], radius: 0.02}
      - {type: capsule, a: [0.5, -0.5, 0.7], b: [-0.5, 0.5, 0.7], radius: 0.03}
      - {type: capsule, a: [-0.5, -0.5, -0.68], b: [0.5, 0.5, 0.2], radius: 0.02}
      - {type: torus, major_radius: 0.3, minor_radius: 0.02, translate: [0.0, 0.0, -0.2]}
gt: {mesh_resolution: 512, points: 100000}
