# The seed's map (point masses, 25 s) with the chaos indicators beside the flip time: why the
# buds never flip. About a minute on 2 cores (every cell integrated over the whole 25 s, state
# and tangent; mirror pairs once).
#   dpfractal run configs/buds-chaos.yaml
#   dpfractal render out/buds-chaos.zarr --zoom upper-bud --metric megno
#   dpfractal buds out/buds-chaos.zarr
physics: {model: point, g: 9.81, length: 1.0, mass: 1.0}
flip: {pendulum: second, angle: pi, t_max: 25.0}
grid: {theta1: [-pi, pi], theta2: [-pi, pi], resolution: [720, 720], tile: 120}
integrator: {}
metrics: [flip_time, lyapunov, megno, flips]
chaos: {}   # optional: rtol, atol (default 3e-10), renormalise (s; default sqrt(l/g))
store: ../out/buds-chaos.zarr
cluster: {workers: 2}
zooms:
  upper-bud: {theta1: [1.1, 2.2], theta2: [0.8, 1.7]}
  lower-bud: {theta1: [-2.2, -1.1], theta2: [-1.7, -0.8]}
