# yaml-language-server: $schema=../../schema/model.schema.json
name: singular_at_t1
description: A unicycle whose wheel gain (t - 1) vanishes at t = 1, so F is singular there.
states: [x1, x2, x3]
vector_fields:
  f1: [(t - 1)*cos(x3), (t - 1)*sin(x3), 0]
  f2: [0, 0, 1]
potential: (x1 - 1)**2 + (x2 + 1)**2 + (x3 - 1)**2
controller: {gamma: 1.0, epsilon: 0.1}
simulation: {x0: [0, 0, 0], t0: 0, t_final: 2, substeps: 20}
