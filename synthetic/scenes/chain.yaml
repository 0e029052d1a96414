# Three interlocked rings: genus 3 and narrow gaps between links; over-smoothing or an early
# full-weight curvature term closes the holes and fuses the links.
name: chain
description: >-
  topology: three interlocked thin rings with narrow gaps (holes must stay open)
seed: 0
image: {width: 128, height: 128}
cameras: {rig: sphere, views: 48, test_views: 8, radius: 3.0, fov_deg: 45.0}
lights:
  ambient: 0.3
  sun: {azimuth_deg: 45.0, elevation_deg: 50.0, intensity: 0.75, shadows: true}
background: {type: sky}
materials:
  a: {type: noise, color: [0.75, 0.6, 0.3], amplitude: 0.3, frequency: 12.0}
  b: {type: checker, color_a: [0.8, 0.8, 0.8], color_b: [0.3, 0.35, 0.5], size: 0.08}
objects:
  - {type: torus, major_radius: 0.32, minor_radius: 0.07, translate: [-0.45, 0.0, 0.0], material: a}
  - {type: torus, major_radius: 0.32, minor_radius: 0.07, rotate: [90.0, 0.0, 0.0], material: b}
  - {type: torus, major_radius: 0.32, minor_radius: 0.07, translate: [0.45, 0.0, 0.0], material: a}
gt: {mesh_resolution: 512, points: 100000}
