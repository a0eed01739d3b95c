# yaml-language-server: $schema=../schema/model.schema.json
name: truck_trailer
description: >
  A 1:10 RC truck (rear-axle position x, y, heading theta0, steering angle phi, wheelbase
  L = 0.3 m) pulling a passive trailer hitched at its rear axle (heading theta1, hitch to
  trailer axle d = 0.45 m), parked 0.3 m to its left with truck and trailer aligned, within
  1 m/s and 2.5 m/s^2 of drive and 3 rad/s and 30 rad/s^2 of steering. Degree 4: the fields
  span R^5 only with [f1, f2], [f1, [f1, f2]] and [f1, [f1, [f1, f2]]]. Adaptive sampling
  chooses each interval's length (docs/method.md).
states: [x, y, theta0, phi, theta1]
parameters: {L: 0.3, d: 0.45, xs: 0, ys: 0.3}
vector_fields:
  drive: [cos(theta0), sin(theta0), tan(phi) / L, 0, sin(theta0 - theta1) / d]
  steer: [0, 0, 0, 1, 0]
potential: >
  (x - xs)**2 + (y - ys)**2 + 2 - 2*cos(theta0) + phi**2 + 2 - 2*cos(theta1)
angles: [theta0, theta1]
target: [xs, ys, 0, 0, 0]
plot: {position: [x, y], heading: theta0, trailers: [{heading: theta1, hitch: 0.45}]}
units:
  states: {x: m, y: m, theta0: rad, phi: rad, theta1: rad}
  controls: {drive: m/s, steer: rad/s}
controller:
  gamma: 1.0
  epsilon: 0.1
  limits: {drive: 1.0, steer: 3.0}
  rate_limits: {drive: 2.5, steer: 30.0}
  hold: 0.03
  sampling: adaptive
simulation: {x0: [0, 0, 0, 0, 0], t0: 0, t_final: 150}
