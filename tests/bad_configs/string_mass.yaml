# expect: physics.mass: Input should be a valid number
physics: {model: point, mass: heavy}
flip: {pendulum: second, angle: pi, t_max: 3.0}
grid: {theta1: [-pi, pi], theta2: [-pi, pi], resolution: [16, 16], tile: 8}
store: out.zarr
