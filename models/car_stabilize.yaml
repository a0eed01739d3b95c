# yaml-language-server: $schema=../schema/model.schema.json
name: car_stabilize
description: >
  Kinematic car (rear-axle position x, y, heading theta, steering angle phi, wheelbase L):
  drive f1 = (cos theta, sin theta, tan(phi) / L, 0), steer f2 = (0, 0, 0, 1). Stabilized at
  the pose (xs, ys, thetas) with straight wheels along P = |p - p*|^2 + 2 - 2 cos(theta -
  thetas) + phi^2. The fields span R^4 only with [f1, f2] and [f1, [f1, f2]] (docs/method.md, degree 3).
states: [x, y, theta, phi]
parameters: {L: 1.0, xs: 0, ys: 0, thetas: 0}
vector_fields:
  drive: [cos(theta), sin(theta), tan(phi) / L, 0]
  steer: [0, 0, 0, 1]
potential: (x - xs)**2 + (y - ys)**2 + 2 - 2*cos(theta - thetas) + phi**2
angles: [theta]
target: [0, 0, 0, 0]
plot: {position: [x, y], heading: theta}
controller: {gamma: 1.0, epsilon: 0.1}
simulation: {x0: [1, 1, 0.3, 0.2], t0: 0, t_final: 15, substeps: 100}
