# yaml-language-server: $schema=../schema/model.schema.json
name: unicycle_track_kink
description: >
  Unicycle tracking x*(t) = (t, 0.5 |t - 10|, 0): unbounded, not differentiable at t = 10,
  but Lipschitz (paper section 5.2), so the tracking error stays bounded.
states: [x1, x2, x3]
definitions:
  r1: t
  r2: 0.5*abs(t - 10)
vector_fields:
  f1: [cos(x3), sin(x3), 0]
  f2: [0, 0, 1]
potential: (x1 - r1)**2 + (x2 - r2)**2 + x3**2
basis: {fields: [f1, f2], brackets: [[f1, f2]], kappa: [1]}
controller: {gamma: 1.0, epsilon: 0.25}
simulation: {x0: [0, 0, 0], t0: 0, t_final: 20, substeps: 50}
