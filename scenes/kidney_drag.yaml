# Coulomb friction (issue 10): a spherical probe presses 3 mm into the top of the kidney, drags 6 mm sideways at that
# depth (the surface is dragged along until it slips), holds, and lets go; the organ restores to rest.
#   organbem run scenes/kidney_drag.yaml --out out/drag
description: kidney supported below z = -0.018 m, a 8 mm probe with friction mu = 0.3 presses and drags on top
organ:
  mesh: {generate: kidney}
  material: {shear_modulus: 1.0e4, poisson_ratio: 0.45}
  fixed: [{half_space: {point: [0, 0, -0.018], normal: [0, 0, -1]}}]   # every vertex with z <= -0.018 m
  loadable: {sphere: {center: [0.003, 0, 0.025], radius: 0.022}}        # where the probe may touch
instruments:
  - name: probe
    shape: {sphere: {radius: 0.008}}
    motion: kinematic
    contact: {coulomb: {mu: 0.3}}
    script:
      - {t: 0.0, position: [0, 0, 0.035]}        # 2 mm above the top
      - {t: 0.2, position: [0, 0, 0.030]}        # 3 mm into the organ
      - {t: 0.6, position: [0.006, 0, 0.030]}    # drag 6 mm along x at that depth
      - {t: 0.7, position: [0.006, 0, 0.030]}    # hold
      - {t: 0.8, position: [0.006, 0, 0.042]}    # let go
restoring: {frequency_hz: 8, damping_ratio: 1}  # critically damped return
simulation: {dt: 0.001, substeps: 1, duration: 1.4, gravity: [0, 0, -9.81]}
output: {every: 20, vtk: true, snapshots: [0.4, 0.75]}
cache: false
