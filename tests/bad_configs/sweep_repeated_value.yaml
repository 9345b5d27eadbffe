# expect: sweep: physics.mass2: repeats 2.0; each value once
physics: {model: point}
flip: {pendulum: second, angle: pi, t_max: 3.0}
grid: {theta1: [-pi, pi], theta2: [-pi, pi], resolution: [16, 16], tile: 8}
store: out.zarr
sweep: {physics.mass2: [1, 2, 2.0]}
