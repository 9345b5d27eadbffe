# expect: grid.resolutoin: unknown key; did you mean resolution?
physics: {model: point, g: 9.81, length: 1.0, mass: 1.0}
flip: {pendulum: second, angle: pi, t_max: 3.0}
grid: {theta1: [-pi, pi], theta2: [-pi, pi], resolutoin: [16, 16], tile: 8}
store: out.zarr
cluster: {workers: -1}
