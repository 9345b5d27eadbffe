# expect: grid.theta1: the window [-4.0, 4.0] must lie within [-pi, pi]
physics: {model: point, g: 9.81, length: 1.0, mass: 1.0}
flip: {pendulum: second, angle: pi, t_max: 3.0}
grid: {theta1: [-4, 4], theta2: [-pi, pi], resolution: [16, 16], tile: 8}
store: out.zarr
