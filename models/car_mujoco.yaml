# yaml-language-server: $schema=../schema/model.schema.json
name: car_mujoco
description: >
  Parallel parking of the MuJoCo car in examples/car/ (wheelbase L = 0.4 m): from rest with
  straight wheels to the pose 0.2 m to its left, same heading. The controls are the rear
  axle's speed (m/s) and the steering rate (rad/s): limits and rate limits the car can
  honour (its tyres give about 4.9 m/s^2 of traction and its drive servos 4.4 m/s^2; the
  tight bounds use about 0.97 of the rate limit, so 2.5 m/s^2 leaves the servos a margin;
  the steering servos follow 30 rad/s^2), met by local time scaling with smooth controls
  (docs/method.md, rate limits), at the model's own eps and gamma, with adaptive sampling.
states: [x, y, theta, phi]
parameters: {L: 0.4, xs: 0, ys: 0.2, thetas: 0}
vector_fields:
  drive: [cos(theta), sin(theta), tan(phi) / L, 0]
  steer: [0, 0, 0, 1]
potential: (x - xs)**2 + (y - ys)**2 + 2 - 2*cos(theta - thetas) + phi**2
angles: [theta]
target: [xs, ys, thetas, 0]
plot: {position: [x, y], heading: theta}
units:
  states: {x: m, y: m, theta: rad, phi: rad}
  controls: {drive: m/s, steer: rad/s}
controller:
  gamma: 1.0
  epsilon: 0.1
  limits: {drive: 0.9, steer: 3.0}
  rate_limits: {drive: 2.5, steer: 30.0}
  hold: 0.03
  sampling: adaptive
simulation: {x0: [0, 0, 0, 0], t0: 0, t_final: 80, substeps: 100}
