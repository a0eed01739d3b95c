# yaml-language-server: $schema=../../schema/model.schema.json
name: blow_up
description: Fully actuated, with a gradient flow that escapes to infinity in finite time.
states: [x1, x2]
vector_fields:
  f1: [1, 0]
  f2: [0, 1]
potential: -exp(x1**2) - x2**2
controller: {gamma: 1.0, epsilon: 0.1}
simulation: {x0: [1, 0], t0: 0, t_final: 5, substeps: 10}
