# The seed's 10-million-point map with the certainty layer (issue 15): which cells to trust.
# The same map as seed-10M.yaml (its flip_time and status chunks are byte for byte the same),
# plus `certainty` (bit flags: 1 start-sensitive, 2 integration-limited, 4 energy).
physics: {model: point, g: 9.81, length: 1.0, mass: 1.0}
flip: {pendulum: second, angle: pi, t_max: 25.0}
grid: {theta1: [-pi, pi], theta2: [-pi, pi], resolution: [3162, 3162], tile: 186}
integrator: {}
metrics: [flip_time, certainty]
certainty: {epsilon: 1.0e-6, loose_factor: 20.0}
store: ../out/seed-10M-certainty.zarr
cluster: {workers: 2}
zooms:
  upper-bud: {theta1: [1.1, 2.2], theta2: [0.8, 1.7]}
  lower-bud: {theta1: [-2.2, -1.1], theta2: [-1.7, -0.8]}
