# A soft box (10 x 10 x 5 cm) clamped on its bottom face, with two static load cases:
# a downward traction on a 2 x 2 cm patch at the top centre, and a pressure on the +x end.
#   organbem solve scenes/box_patch.yaml --out out/box_patch
description: box clamped at the bottom, top patch traction and end pressure
organ:
  mesh: {generate: box, size: [0.1, 0.1, 0.05], divisions: [12, 12, 6]}   # x, y in [-0.05, 0.05], z in [0, 0.05] (m)
  material: {shear_modulus: 1.0e4, poisson_ratio: 0.45}                     # Pa, -
  fixed: [{box: {min: [-1, -1, -1], max: [1, 1, 0.0005]}}]                 # the bottom face z = 0
  loadable: all
loads:
  - name: patch
    traction: [0, 0, -1000]                                                 # Pa
    region: {box: {min: [-0.01, -0.01, 0.0495], max: [0.01, 0.01, 0.0505]}}
  - name: squeeze
    pressure: 500                                                           # Pa, along the inward normal
    region: [{half_space: {point: [0.04, 0, 0], normal: [1, 0, 0]}}]
bem: {feature_angle: 40}
cache: false
