# yaml-language-server: $schema=../schema/model.schema.json
name: car_parallel_park
description: >
  Parallel parking of the kinematic car (wheelbase L): from the origin, straight wheels, to
  the pose 0.5 L to its left with the same heading. No path of the fields alone moves the car
  sideways; the brackets [drive, steer] (a sideways turn) and [drive, [drive, steer]] (the
  sideways shift) do: the manoeuvre that shows why brackets matter (docs/method.md, degree 3).
states: [x, y, theta, phi]
parameters: {L: 1.0, xs: 0, ys: 0.5, thetas: 0}
vector_fields:
  drive: [cos(theta), sin(theta), tan(phi) / L, 0]
  steer: [0, 0, 0, 1]
potential: (x - xs)**2 + (y - ys)**2 + 2 - 2*cos(theta - thetas) + phi**2
angles: [theta]
target: [0, 0.5, 0, 0]
plot: {position: [x, y], heading: theta}
controller: {gamma: 1.0, epsilon: 0.1}
simulation: {x0: [0, 0, 0, 0], t0: 0, t_final: 15, substeps: 100}
