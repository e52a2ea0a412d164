# Demo: a kidney-shaped organ (11 x 6 x 5 cm, centred at the origin) resting on its lower part and
# pressed from above by a round 2000 Pa traction around the top centre.
#   organbem run                  (runs this scene into ./out/kidney_static)
#   organbem solve scenes/kidney_static.yaml --out out/kidney_static --basis
description: kidney supported below z = -0.018 m, pressed on top
organ:
  mesh: {generate: kidney}
  material: {shear_modulus: 1.0e4, poisson_ratio: 0.45}
  fixed: [{half_space: {point: [0, 0, -0.018], normal: [0, 0, -1]}}]      # every vertex with z <= -0.018 m
  loadable: {sphere: {center: [0, 0, 0.025], radius: 0.03}}                # where loads and tools may act
loads:
  - name: press
    traction: [0, 0, -2000]                                                 # Pa
    region: {sphere: {center: [0, 0, 0.025], radius: 0.012}}
cache: false                                                                # true: keep the basis in kidney_static.obemcache
