# Demo (the default of `organbem run`): a spherical probe presses 5 mm into the top of a kidney-shaped organ
# (11 x 6 x 5 cm, centred at the origin, top at z = 0.025 m), holds, lets go; the organ restores to rest.
# States: rest -> deforming (first contact) -> restoring (release) -> rest (settled).
#   organbem run                                   (runs this scene into ./out/kidney_palpation)
#   organbem run scenes/kidney_palpation.yaml --out out/palpation
description: kidney supported below z = -0.018 m, palpated on top by a 8 mm probe
organ:
  mesh: {generate: kidney}
  material: {shear_modulus: 1.0e4, poisson_ratio: 0.45}
  fixed: [{half_space: {point: [0, 0, -0.018], normal: [0, 0, -1]}}]   # every vertex with z <= -0.018 m
  loadable: {sphere: {center: [0, 0, 0.025], radius: 0.02}}             # where the probe may touch
instruments:
  - name: probe
    shape: {sphere: {radius: 0.008}}
    motion: kinematic
    contact: frictionless
    script:
      - {t: 0.0, position: [0, 0, 0.035]}      # 2 mm above the top
      - {t: 0.3, position: [0, 0, 0.028]}      # 5 mm into the organ
      - {t: 0.4, position: [0, 0, 0.028]}      # hold
      - {t: 0.5, position: [0, 0, 0.040]}      # let go
restoring: {frequency_hz: 8, damping_ratio: 1}  # critically damped return
simulation: {dt: 0.001, substeps: 1, duration: 1.0, gravity: [0, 0, -9.81]}
output: {every: 20, vtk: true, snapshots: [0.35, 0.6]}
cache: false
