# expect: sweep: physics.g: must hold numbers
physics: {model: point}
flip: {pendulum: second, angle: pi, t_max: 3.0}
grid: {theta1: [-pi, pi], theta2: [-pi, pi], resolution: [16, 16], tile: 8}
store: out.zarr
sweep: {physics.g: [9.81, earth]}
