# Heyl's map ("The Double Pendulum Fractal", 2008): uniform rods, the flip of either rod,
# g = l = 1 so that sqrt(l/g) = 1 s, 1024 x 1024 over [-pi, pi]^2, to t = 10,000 sqrt(l/g).
# Built by extension, each rung going on from the last (docs/how-to/extension.md):
#   dpfractal run configs/heyl-rods.yaml                      # t_max 10
#   dpfractal extend out/heyl-rods.zarr --t-max 100
#   dpfractal extend out/heyl-rods.zarr --t-max 1000
#   dpfractal extend out/heyl-rods.zarr --t-max 10000
#   dpfractal render out/heyl-rods.zarr --scheme heyl
#   dpfractal evolution out/heyl-rods.zarr --scheme heyl --spacing log
# or all of it, timed: python scripts/heyl_ladder.py
physics: {model: rod, g: 1.0, length: 1.0, mass: 1.0}
flip: {pendulum: either, angle: pi, t_max: 10.0}
grid: {theta1: [-pi, pi], theta2: [-pi, pi], resolution: [1024, 1024], tile: 128}
integrator: {}
store: ../out/heyl-rods.zarr
cluster: {workers: 2}
zooms:
  upper-bud: {theta1: [0.9, 2.0], theta2: [0.5, 1.5]}
  lower-bud: {theta1: [-2.0, -0.9], theta2: [-1.5, -0.5]}
