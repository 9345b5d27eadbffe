# expect: sweep: physics.mass2: spacing: log needs from and to above 0
physics: {model: point}
flip: {pendulum: second, angle: pi, t_max: 3.0}
grid: {theta1: [-pi, pi], theta2: [-pi, pi], resolution: [16, 16], tile: 8}
store: out.zarr
sweep: {physics.mass2: {from: 0, to: 2, count: 3, spacing: log}}
