# yaml-language-server: $schema=../schema/model.schema.json
name: chained_form_5
description: >
  The 5-state chained form x1' = u1, x2' = u2, x3' = x2 u1, x4' = x3 u1, x5' = x4 u1
  stabilized at the origin. The fields and their brackets up to degree 4 span R^5:
  [f1, f2], [f1, [f1, f2]] and [f1, [f1, [f1, f2]]] (docs/method.md, degree 4).
states: [x1, x2, x3, x4, x5]
vector_fields:
  f1: [1, 0, x2, x3, x4]
  f2: [0, 1, 0, 0, 0]
potential: (x1**2 + x2**2 + x3**2 + x4**2 + x5**2) / 2
target: [0, 0, 0, 0, 0]
controller: {gamma: 1.0, epsilon: 0.1}
simulation: {x0: [1, -1, 0.5, 0.8, -0.4], t0: 0, t_final: 12}
