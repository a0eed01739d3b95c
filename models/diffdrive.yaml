# yaml-language-server: $schema=../schema/model.schema.json
name: diffdrive
description: >
  Differential-drive robot (the MuJoCo example in examples/diffdrive/): drive from the origin
  to the pose (1, -1, pi/2) along P = |p - p*|^2 + 2 - 2 cos(theta - theta*), periodic in the
  heading so that a measured heading in any branch steers the same way, under the actuator
  limits |v| <= 0.5 m/s and |omega| <= 3 rad/s (local time scaling, docs/method.md, actuator limits).
states: [x, y, theta]
parameters: {xs: 1, ys: -1, thetas: pi/2}
vector_fields:
  v: [cos(theta), sin(theta), 0]
  omega: [0, 0, 1]
potential: (x - xs)**2 + (y - ys)**2 + 2 - 2*cos(theta - thetas)
angles: [theta]
target: [xs, ys, thetas]
plot: {position: [x, y], heading: theta}
controller: {gamma: 1.0, epsilon: 0.1, limits: {v: 0.5, omega: 3}}
simulation: {x0: [0, 0, 0], t0: 0, t_final: 40, substeps: 50}
