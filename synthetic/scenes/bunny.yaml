# The real scan (Stanford 3D Scanning Repository, bun_zipper.ply) normalised into [-1, 1]^3 and
# turned z-up. Its GT mesh is the scan itself; the scan has 5 holes at its base (see meshsdf.py).
name: bunny
description: >-
  real scanned geometry: the Stanford Bunny mesh (open base, fine ears), mesh-backed SDF
seed: 0
image: {width: 128, height: 128}
cameras: {rig: sphere, views: 48, test_views: 8, radius: 3.0, fov_deg: 45.0}
lights:
  ambient: 0.3
  sun: {azimuth_deg: 45.0, elevation_deg: 50.0, intensity: 0.75, shadows: true}
background: {type: sky}
materials:
  fur: {type: noise, color: [0.6, 0.5, 0.4], amplitude: 0.35, frequency: 10.0}
objects:
  - {type: mesh, path: stanford_bunny/bun_zipper.ply, margin: 0.1, rotate: [90.0, 0.0, 0.0], material: fur}
gt: {points: 100000}
