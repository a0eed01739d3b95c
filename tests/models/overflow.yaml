# yaml-language-server: $schema=../../schema/model.schema.json
name: overflow
description: A unicycle whose potential overflows a double for x1 > about 6.6 (exp(exp(x1))).
states: [x1, x2, x3]
vector_fields:
  f1: [cos(x3), sin(x3), 0]
  f2: [0, 0, 1]
potential: exp(exp(x1)) + x2**2 + x3**2
controller: {gamma: 1.0, epsilon: 0.1}
simulation: {x0: [0, 0, 0], t0: 0, t_final: 1, substeps: 20}
