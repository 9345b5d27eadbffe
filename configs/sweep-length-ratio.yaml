# A sweep of the length ratio l2/l1 for point masses: five maps at 256 x 256, one store, one job
# (docs/how-to/sweeps.md). About a minute on 2 cores.
# Run it with:  dpfractal run configs/sweep-length-ratio.yaml
#               dpfractal render out/sweep-length-ratio.zarr
#               dpfractal sweep-summary out/sweep-length-ratio.zarr
physics: {model: point, g: 9.81, length: 1.0, mass: 1.0}
flip: {pendulum: second, angle: pi, t_max: 25.0}
grid: {theta1: [-pi, pi], theta2: [-pi, pi], resolution: [256, 256], tile: 64}
store: ../out/sweep-length-ratio.zarr
cluster: {workers: 2}
sweep:
  physics.length2: {from: 0.25, to: 4.0, count: 5, spacing: log}   # 0.25, 0.5, 1, 2, 4 m
