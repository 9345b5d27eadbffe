# expect: metrics[1]: Input should be 'flip_time', 'lyapunov', 'megno' or 'flips'
physics: {model: point, g: 9.81, length: 1.0, mass: 1.0}
flip: {t_max: 3.0}
grid: {theta1: [-pi, pi], theta2: [-pi, pi], resolution: [16, 16], tile: 8}
metrics: [flip_time, entropy]
store: out.zarr
