# expect: sweep: physics.length2: -0.5 is not physical
physics: {model: point}
flip: {pendulum: second, angle: pi, t_max: 3.0}
grid: {theta1: [-pi, pi], theta2: [-pi, pi], resolution: [16, 16], tile: 8}
store: out.zarr
sweep: {physics.length2: [1, -0.5]}
