# The csg-object geometry under per-view exposure and sun changes: appearance varies between
# views while the geometry does not (the illumination variation that MegaSurf names as a
# source of shape-radiance ambiguity). Held-out views keep the nominal lighting.
name: varying-light
description: >-
  illumination changes: the csg-object geometry with per-view exposure and sun jitter
seed: 0
image: {width: 128, height: 128}
cameras: {rig: sphere, views: 48, test_views: 8, radius: 3.0, fov_deg: 45.0}
lights:
  ambient: 0.3
  sun: {azimuth_deg: 45.0, elevation_deg: 50.0, intensity: 0.75, shadows: true}
  variation: {exposure_std: 0.25, sun_jitter_deg: 15.0}
background: {type: sky}
materials:
  stone: {type: checker, color_a: [0.85, 0.75, 0.55], color_b: [0.35, 0.25, 0.2], size: 0.15}
  jade: {type: noise, color: [0.3, 0.6, 0.5], amplitude: 0.3, frequency: 10.0}
  clay: {type: noise, color: [0.7, 0.4, 0.3], amplitude: 0.3, frequency: 12.0, seed: 1}
objects:
  - type: subtraction          # box minus a sphere (dent) minus a cylinder (tunnel along x)
    material: stone
    children:
      - {type: box, half_size: [0.55, 0.55, 0.35], translate: [0.0, 0.0, -0.35]}
      - {type: sphere, radius: 0.4, translate: [0.0, 0.0, 0.05]}
      - {type: cylinder, radius: 0.15, height: 2.0, rotate: [0.0, 90.0, 0.0], translate: [0.0, 0.0, -0.45]}
  - type: torus                # thin handle arching over the dent
    material: jade
    major_radius: 0.35
    minor_radius: 0.035
    rotate: [90.0, 0.0, 0.0]
    translate: [0.0, 0.0, 0.3]
  - type: cone
    material: clay
    radius_bottom: 0.22
    radius_top: 0.03
    height: 0.6
    translate: [0.62, -0.62, -0.4]
  - type: smooth_union         # a knob: ball blended into a post
    material: clay
    k: 0.1
    children:
      - {type: sphere, radius: 0.2, translate: [-0.62, 0.62, -0.35]}
      - {type: capsule, a: [-0.62, 0.62, -0.7], b: [-0.62, 0.62, 0.05], radius: 0.07}
gt: {mesh_resolution: 512, points: 100000}
