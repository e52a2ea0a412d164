# The source paper's pull / push experiment, force-controlled, on two shear moduli (variants soft and stiff).
# A grasper (5 mm sphere, jaws = 6 mm around its tip) takes the top of the kidney at x = +2 cm and the hand pulls it
# up with 0.2 N; it lowers it again and lets go. Then a probe (8 mm sphere) at x = -2 cm is pushed down with the same
# 0.2 N and lifted off. Both instruments are dynamic bodies of 10 g driven only by their `force` keys (gravity is off
# so the imposed force is exactly the scripted one), guided along z as through a trocar (a free frictionless sphere
# would slide off the sloping top). Under the same force the stiffer organ moves proportionally less:
# a grasped patch is linear (u ~ F / G), a pushing sphere follows Hertz (u ~ (F / G)^(2/3), the contact grows).
#   organbem run scenes/kidney_pull_push.yaml --out out/pull_push      (writes out/pull_push/soft and .../stiff)
description: kidney pulled by a grasper and pushed by a probe with 0.2 N each, G = 10 kPa and 30 kPa
organ:
  mesh: {generate: kidney}
  material: {shear_modulus: 1.0e4, poisson_ratio: 0.45}
  fixed: [{half_space: {point: [0, 0, -0.018], normal: [0, 0, -1]}}]
  loadable: [{sphere: {center: [0.019, 0.0, 0.0236], radius: 0.015}},
             {sphere: {center: [-0.019, 0.0, 0.0235], radius: 0.015}}]
instruments:
  - name: grasper
    shape: {sphere: {radius: 0.005}}
    motion: {dynamic: {mass: 0.01, linear_factor: [0, 0, 1], angular_factor: [0, 0, 0]}}   # guided along z
    contact: grasp
    jaws: {sphere: {center: [0, 0, -0.005], radius: 0.006}}   # tool frame: around the tip
    script:
      - {t: 0.0, position: [0.01869, -0.00219, 0.02861]}          # touching the top vertex (0.01869, -0.00219, 0.02361)
      - {t: 0.02, event: grasp}
      - {t: 0.05, force: [0, 0, 0]}
      - {t: 0.25, force: [0, 0, 0.2]}                          # pull with 0.2 N ...
      - {t: 0.50, force: [0, 0, 0.2]}                          # ... held (equilibrium)
      - {t: 0.60, force: [0, 0, 0]}                            # lowered
      - {t: 0.65, event: release}
  - name: probe
    shape: {sphere: {radius: 0.008}}
    motion: {dynamic: {mass: 0.01, linear_factor: [0, 0, 1], angular_factor: [0, 0, 0]}}   # guided along z
    contact: frictionless
    script:
      - {t: 0.0, position: [-0.01869, 0.00053, 0.032023]}        # 0.5 mm above the top vertex
      - {t: 0.70, force: [0, 0, 0]}
      - {t: 0.90, force: [0, 0, -0.2]}                         # push with 0.2 N ...
      - {t: 1.15, force: [0, 0, -0.2]}                         # ... held (equilibrium)
      - {t: 1.25, force: [0, 0, 0.01]}                         # lifted off
restoring: {frequency_hz: 8, damping_ratio: 1}
simulation: {dt: 0.001, substeps: 1, duration: 1.5, gravity: [0, 0, 0]}
output: {every: 10, vtk: false}
variants:
  - {name: soft, material: {shear_modulus: 1.0e4}}
  - {name: stiff, material: {shear_modulus: 3.0e4}}
cache: false
