# yaml-language-server: $schema=../schema/model.schema.json
name: unicycle_varying_gains
description: >
  A unicycle whose wheel and steering gains vary in time (time-varying vector fields,
  paper section 3): f1 = (1 + c1 sin(w t)) (cos x3, sin x3, 0), f2 = (0, 0, 1 + c2 cos(w t)).
  Stabilization at x* = (1, -1, pi/2).
states: [x1, x2, x3]
parameters: {w: 1.5, c1: 0.5, c2: 0.3, xs1: 1, xs2: -1, xs3: pi/2}
definitions:
  g1: 1 + c1*sin(w*t)
  g2: 1 + c2*cos(w*t)
vector_fields:
  f1: [g1*cos(x3), g1*sin(x3), 0]
  f2: [0, 0, g2]
potential: (x1 - xs1)**2 + (x2 - xs2)**2 + (x3 - xs3)**2
controller: {gamma: 1.0, epsilon: 0.1}
simulation: {x0: [0, 0, 0], t0: 0, t_final: 8, substeps: 50}
