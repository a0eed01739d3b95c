# yaml-language-server: $schema=../schema/model.schema.json
name: car_trailer_park
description: >
  A kinematic car (rear-axle position x, y, heading theta0, steering angle phi, wheelbase L)
  pulling one trailer hitched at its rear axle (heading theta1, hitch-to-axle length d),
  parked 0.5 sideways with the car and the trailer aligned. Drive f1 = (cos theta0,
  sin theta0, tan(phi) / L, 0, sin(theta0 - theta1) / d), steer f2 = (0, 0, 0, 1, 0): the
  fields span R^5 only with [f1, f2], [f1, [f1, f2]] and the degree-4 bracket
  [f1, [f1, [f1, f2]]] (docs/method.md, degree 4).
states: [x, y, theta0, phi, theta1]
parameters: {L: 1.0, d: 1.0, xs: 0, ys: 0.5}
vector_fields:
  drive: [cos(theta0), sin(theta0), tan(phi) / L, 0, sin(theta0 - theta1) / d]
  steer: [0, 0, 0, 1, 0]
potential: >
  (x - xs)**2 + (y - ys)**2 + 2 - 2*cos(theta0) + phi**2 + 2 - 2*cos(theta1)
angles: [theta0, theta1]
target: [xs, ys, 0, 0, 0]
plot: {position: [x, y], heading: theta0, trailers: [{heading: theta1, hitch: 1.0}]}
controller: {gamma: 1.0, epsilon: 0.1}
simulation: {x0: [0, 0, 0, 0, 0], t0: 0, t_final: 20}
