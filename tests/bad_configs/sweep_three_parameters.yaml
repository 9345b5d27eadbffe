# expect: sweep: varies 3 parameters; a sweep varies one or two
physics: {model: point}
flip: {pendulum: second, angle: pi, t_max: 3.0}
grid: {theta1: [-pi, pi], theta2: [-pi, pi], resolution: [16, 16], tile: 8}
store: out.zarr
sweep: {physics.mass2: [1, 2], physics.length2: [1, 2], physics.g: [9.81, 1.62]}
