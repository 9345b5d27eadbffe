# expect: physics.gravity: unknown key
physics: {model: point, gravity: 9.81}
flip: {pendulum: second, angle: pi, t_max: 3.0}
grid: {theta1: [-pi, pi], theta2: [-pi, pi], resolution: [16, 16], tile: 8}
store: out.zarr
