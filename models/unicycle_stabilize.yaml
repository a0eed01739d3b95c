# yaml-language-server: $schema=../schema/model.schema.json
name: unicycle_stabilize
description: >
  Unicycle, exponential stabilization at x* = (1, -1, pi) with P = |x - x*|^2
  (Grushkovskaya and Zuyev, section 5.1).
states: [x1, x2, x3]
parameters: {xs1: 1, xs2: -1, xs3: pi}
definitions:
  e2: (x1 - xs1)**2 + (x2 - xs2)**2 + (x3 - xs3)**2
vector_fields:
  f1: [cos(x3), sin(x3), 0]
  f2: [0, 0, 1]
potential: e2
target: [xs1, xs2, xs3]          # what sweeps measure final_distance against
basis:
  fields: [f1, f2]
  brackets: [[f1, f2]]
  kappa: [1]
controller: {gamma: 1.0, epsilon: 0.1}
simulation: {x0: [0, 0, 0], t0: 0, t_final: 6, substeps: 50}
