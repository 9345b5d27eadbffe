# The seed's map (point masses) at 1024 x 1024, with its two buds as zoom windows: the regular,
# never-flipping lobes that branch off the energy island near (θ1, θ2) = ±(1.6, 1.3).
#   dpfractal run configs/buds-point.yaml
#   dpfractal render out/buds-point.zarr --zoom upper-bud --island     # at the stored resolution
#   dpfractal zoom out/buds-point.zarr upper-bud --resolution 1024     # computed afresh, finer
physics: {model: point, g: 9.81, length: 1.0, mass: 1.0}
flip: {pendulum: second, angle: pi, t_max: 25.0}
grid: {theta1: [-pi, pi], theta2: [-pi, pi], resolution: [1024, 1024], tile: 128}
integrator: {}
store: ../out/buds-point.zarr
cluster: {workers: 2}
zooms:
  upper-bud: {theta1: [1.1, 2.2], theta2: [0.8, 1.7]}
  # The map is symmetric under (θ1, θ2) -> (-θ1, -θ2): the lower bud mirrors the upper one.
  lower-bud: {theta1: [-2.2, -1.1], theta2: [-1.7, -0.8]}
