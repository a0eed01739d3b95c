# yaml-language-server: $schema=../schema/model.schema.json
name: diffdrive
description: >
  Differential-drive robot (the MuJoCo example in examples/diffdrive/): drive from the origin
  to the pose (1, -1, pi/2) along P = |p - p*|^2 + 2 - 2 cos(theta - theta*), periodic in the
  heading so that a measured heading in any branch steers the same way. The wheels share one
  budget: |(v -+ b omega) / r| <= 10 rad/s and |d/dt| <= 100 rad/s^2 per wheel (an actuators
  block, docs/method.md, actuators), met by local time scaling with smooth controls; within
  0.02 of the target the controls hold at zero, so measurement noise does not keep it moving.
states: [x, y, theta]
parameters: {xs: 1, ys: -1, thetas: pi/2, r: 0.05, b: 0.15}
vector_fields:
  v: [cos(theta), sin(theta), 0]
  omega: [0, 0, 1]
potential: (x - xs)**2 + (y - ys)**2 + 2 - 2*cos(theta - thetas)
angles: [theta]
target: [xs, ys, thetas]
plot: {position: [x, y], heading: theta}
actuators:
  left: {value: (v - b*omega)/r, limit: 10, rate_limit: 100}
  right: {value: (v + b*omega)/r, limit: 10, rate_limit: 100}
units:
  states: {x: m, y: m, theta: rad}
  controls: {v: m/s, omega: rad/s, left: rad/s, right: rad/s}
controller: {gamma: 1.0, epsilon: 0.1, hold: 0.02}
simulation: {x0: [0, 0, 0], t0: 0, t_final: 60, substeps: 50}
