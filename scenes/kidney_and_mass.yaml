# Two organs in one scene: a kidney (11 x 6 x 5 cm, centred at the origin) and a stiffer tumour-sized mass (12 mm
# radius) beside its +x pole, 13 mm from it. One spherical probe palpates the top of the kidney, then the top of the mass,
# then presses down into the gap between them, touching both. One Bullet world; the probe contacts every organ and
# feels the sum of their forces; the organs do not touch each other. Outputs per organ in OUT/kidney and OUT/mass,
# one OUT/summary.json.
#   organbem run scenes/kidney_and_mass.yaml --out out/kidney_and_mass
description: kidney and a mass beside it, palpated in turn and together by one probe
organs:
  - name: kidney
    mesh: {generate: kidney}
    material: {shear_modulus: 1.0e4, poisson_ratio: 0.45}
    fixed: [{half_space: {point: [0, 0, -0.018], normal: [0, 0, -1]}}]    # every vertex with z <= -0.018 m
    loadable: [{sphere: {center: [0.02, 0, 0.024], radius: 0.014}},      # where the probe touches the top
               {sphere: {center: [0.055, -0.008, 0], radius: 0.014}}]   # and the +x pole
  - name: mass
    mesh: {generate: icosphere, radius: 0.012, center: [0.08, -0.008, 0], subdivisions: 3}
    material: {shear_modulus: 3.0e4, poisson_ratio: 0.45}
    fixed: {half_space: {point: [0, 0, -0.009], normal: [0, 0, -1]}}    # its base
    loadable: {half_space: {point: [0, 0, -0.004], normal: [0, 0, 1]}}  # the upper part
    restoring: {frequency_hz: 12, damping_ratio: 1}
instruments:
  - name: probe
    shape: {sphere: {radius: 0.008}}
    motion: kinematic
    contact: frictionless
    script:
      - {t: 0.00, position: [0.02, 0, 0.036]}     # above the kidney (top at z = 0.0236 there)
      - {t: 0.10, position: [0.02, 0, 0.0286]}    # 3 mm into it
      - {t: 0.15, position: [0.02, 0, 0.0286]}    # hold
      - {t: 0.25, position: [0.02, 0, 0.036]}     # up
      - {t: 0.35, position: [0.08, -0.008, 0.024]}    # above the mass (top at z = 0.012)
      - {t: 0.45, position: [0.08, -0.008, 0.018]}    # 2 mm into it
      - {t: 0.50, position: [0.08, -0.008, 0.018]}    # hold
      - {t: 0.60, position: [0.08, -0.008, 0.024]}    # up
      - {t: 0.70, position: [0.0615, -0.008, 0.024]}  # above the gap (kidney pole x = 0.055, mass x >= 0.068)
      - {t: 0.85, position: [0.0615, -0.008, 0.002]}  # down between them: touches both
      - {t: 0.90, position: [0.0615, -0.008, 0.002]}  # hold
      - {t: 1.00, position: [0.0615, -0.008, 0.024]}  # up
restoring: {frequency_hz: 8, damping_ratio: 1}    # the kidney's (the mass gives its own)
simulation: {dt: 0.002, substeps: 1, duration: 1.2, gravity: [0, 0, -9.81]}
output: {every: 10, vtk: true, snapshots: [0.12, 0.48, 0.88]}
cache: false
