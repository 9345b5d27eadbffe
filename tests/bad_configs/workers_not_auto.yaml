# expect: cluster.workers: expected auto or a number of worker processes >= 0, got 'all'
physics: {model: point, g: 9.81, length: 1.0, mass: 1.0}
flip: {pendulum: second, angle: pi, t_max: 3.0}
grid: {theta1: [-pi, pi], theta2: [-pi, pi], resolution: [16, 16], tile: 8}
store: out.zarr
cluster: {workers: all}
