# The README's main job: the seed's map at 512 x 512, about half a minute on 2 cores.
# Run it with:  dpfractal run configs/quickstart.yaml
physics: {model: point, g: 9.81, length: 1.0, mass: 1.0}
flip: {pendulum: second, angle: pi, t_max: 25.0}
grid: {theta1: [-pi, pi], theta2: [-pi, pi], resolution: [512, 512], tile: 128}
integrator: {}            # the kernel's default tolerances
store: ../out/quickstart.zarr
cluster: {workers: 2}
zooms:
  spiral: {theta1: [1.6, 2.4], theta2: [-1.2, -0.4]}
