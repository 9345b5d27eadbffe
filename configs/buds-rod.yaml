# The rod-model (Heyl's compound pendulum) counterpart of buds-point.yaml. The rods' island,
# 3 cos θ1 + cos θ2 > 2, is narrower in θ1, and its buds sit closer in: near ±(1.4, 1.0),
# located on a 240 x 240 map at t_max 25 s.
#   dpfractal run configs/buds-rod.yaml
#   dpfractal render out/buds-rod.zarr --zoom upper-bud --island
#   dpfractal zoom out/buds-rod.zarr upper-bud --resolution 1024
physics: {model: rod, g: 9.81, length: 1.0, mass: 1.0}
flip: {pendulum: second, angle: pi, t_max: 25.0}
grid: {theta1: [-pi, pi], theta2: [-pi, pi], resolution: [1024, 1024], tile: 128}
integrator: {}
store: ../out/buds-rod.zarr
cluster: {workers: 2}
zooms:
  upper-bud: {theta1: [0.9, 2.0], theta2: [0.5, 1.5]}
  lower-bud: {theta1: [-2.0, -0.9], theta2: [-1.5, -0.5]}
