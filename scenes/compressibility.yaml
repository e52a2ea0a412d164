# The source paper's compressibility experiment (nu = 0.45, nearly incompressible): a plate pushes the top of a soft
# block 2 mm down (the sides bulge out, the volume shrinks a little), comes back, grasps the whole top and pulls it
# 2 mm up (the sides draw in, the volume grows a little), lets go; the block restores.
#   organbem run scenes/compressibility.yaml --out out/compressibility
description: 6 x 6 x 4 cm block, bottom fixed, pushed and pulled 2 mm by a plate covering its top
organ:
  mesh: {generate: box, size: [0.06, 0.06, 0.04], divisions: [8, 8, 6]}   # x, y in +-0.03, z in [0, 0.04]
  material: {shear_modulus: 5.0e3, poisson_ratio: 0.45}
  fixed: [{half_space: {point: [0, 0, 0.0005], normal: [0, 0, -1]}}]      # the bottom face
  loadable: {half_space: {point: [0, 0, 0.0395], normal: [0, 0, 1]}}      # the top face
instruments:
  - name: plate
    shape: {box: {size: [0.07, 0.07, 0.01]}}      # wider than the top; its bottom face is 5 mm below its origin
    motion: kinematic
    contact: grasp
    jaws: {box: {min: [-0.035, -0.035, -0.006], max: [0.035, 0.035, -0.004]}}   # tool frame: +-1 mm of the bottom face
    script:
      - {t: 0.0, position: [0, 0, 0.0455]}        # 0.5 mm above the top
      - {t: 0.2, position: [0, 0, 0.043]}         # push: 2 mm into the block
      - {t: 0.3, position: [0, 0, 0.043]}         # hold
      - {t: 0.45, position: [0, 0, 0.0451]}       # back, 0.1 mm above the rest surface (no touching tie)
      - {t: 0.5, position: [0, 0, 0.0451], event: grasp}   # the top is 0.1 mm below the plate: inside the jaws
      - {t: 0.7, position: [0, 0, 0.0471]}        # pull: 2 mm up
      - {t: 0.8, position: [0, 0, 0.0471]}        # hold
      - {t: 0.85, event: release}
restoring: {frequency_hz: 8, damping_ratio: 1}
simulation: {dt: 0.002, substeps: 1, duration: 1.2, gravity: [0, 0, -9.81]}
output: {every: 25, vtk: true, snapshots: [0.3, 0.8]}
cache: false
