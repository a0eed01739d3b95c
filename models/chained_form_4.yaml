# yaml-language-server: $schema=../schema/model.schema.json
name: chained_form_4
description: >
  The chained form with n = 4 (f1 = (1, 0, x2, x3), f2 = e2), stabilized at the origin with
  P = |x|^2 / 2: the fields and [f1, f2] span only R^3; [f1, [f1, f2]] supplies the fourth
  direction (degree 3, docs/method.md). The tool chooses the basis and the frequencies.
states: [x1, x2, x3, x4]
vector_fields:
  f1: [1, 0, x2, x3]
  f2: [0, 1, 0, 0]
potential: (x1**2 + x2**2 + x3**2 + x4**2) / 2
controller: {gamma: 1.0, epsilon: 0.1}
simulation: {x0: [1, -1, 0.5, 0.8], t0: 0, t_final: 12, substeps: 100}
