# expect: sweep: makes 1089 maps; a sweep holds at most 1024
physics: {model: point}
flip: {pendulum: second, angle: pi, t_max: 3.0}
grid: {theta1: [-pi, pi], theta2: [-pi, pi], resolution: [16, 16], tile: 8}
store: out.zarr
sweep:
  physics.mass2: {from: 0.5, to: 2, count: 33}
  physics.length2: {from: 0.5, to: 2, count: 33}
