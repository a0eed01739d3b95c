# yaml-language-server: $schema=../schema/model.schema.json
name: nonholonomic_integrator_3
description: >
  The three-input nonholonomic integrator (Brockett): n = 6, m = 3,
  xdot_i = u_i (i = 1..3), xdot_{ij} = x_i u_j - x_j u_i for the three pairs; three brackets
  with distinct kappa. Stabilization at the origin from x0 = (1, -1, 0.5, 0.5, -0.5, 1).
states: [x1, x2, x3, x12, x13, x23]
vector_fields:
  f1: [1, 0, 0, -x2/2, -x3/2, 0]
  f2: [0, 1, 0, x1/2, 0, -x3/2]
  f3: [0, 0, 1, 0, x1/2, x2/2]
potential: x1**2 + x2**2 + x3**2 + x12**2 + x13**2 + x23**2
basis:
  fields: [f1, f2, f3]
  brackets: [[f1, f2], [f1, f3], [f2, f3]]
  kappa: [1, 2, 3]
controller: {gamma: 1.0, epsilon: 0.1}
simulation: {x0: [1, -1, 0.5, 0.5, -0.5, 1], t0: 0, t_final: 8, substeps: 50}
