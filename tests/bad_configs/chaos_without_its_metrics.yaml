# expect: config: chaos: settings for the lyapunov, megno and flips metrics, but metrics names none of them
physics: {model: point, g: 9.81, length: 1.0, mass: 1.0}
flip: {t_max: 3.0}
grid: {theta1: [-pi, pi], theta2: [-pi, pi], resolution: [16, 16], tile: 8}
chaos: {rtol: 1.0e-9}
store: out.zarr
