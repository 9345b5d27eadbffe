# The seed's 10-million-point map (issue 5): 3162 x 3162 cells over [-pi, pi]^2.
# The tile divides 3162 (= 2 * 3 * 17 * 31) so mirrored tile pairs are computed once.
physics: {model: point, g: 9.81, length: 1.0, mass: 1.0}
flip: {pendulum: second, angle: pi, t_max: 25.0}
grid: {theta1: [-pi, pi], theta2: [-pi, pi], resolution: [3162, 3162], tile: 186}
integrator: {}
store: ../out/seed-10M.zarr
cluster: {workers: 2}
zooms:
  # The two buds: regular, never-flipping lobes beside the island (mirror images of each other).
  upper-bud: {theta1: [1.1, 2.2], theta2: [0.8, 1.7]}
  lower-bud: {theta1: [-2.2, -1.1], theta2: [-1.7, -0.8]}
