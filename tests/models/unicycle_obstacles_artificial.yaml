# yaml-language-server: $schema=../../schema/model.schema.json
name: unicycle_obstacles_artificial
description: >
  The paper's obstacle scene with the artificial potential |x - x*|^2 (1 + K / phi), K = 0.1.
states: [x1, x2, x3]
vector_fields:
  f1: [cos(x3), sin(x3), 0]
  f2: [0, 0, 1]
obstacles:
  coordinates: [x1, x2]
  workspace: {center: [0, 0], radius: 3.5}
  disks:
    - {center: [2, 1], radius: 1}
    - {center: [0, -0.25], radius: 0.5}
    - {center: [-1.5, 2], radius: 0.75}
    - {center: [-2, 0], radius: 0.75}
    - {center: [1.5, -2], radius: 0.75}
    - {center: [0.5, 2.5], radius: 0.5}
    - {center: [-1, -2], radius: 1}
potential: {artificial: {target: [-2, 1, 0], K: 0.1}}
basis: {fields: [f1, f2], brackets: [[f1, f2]], kappa: [1]}
controller: {gamma: 1.0, epsilon: 0.25}
simulation: {x0: [1, -1, 0], t0: 0, t_final: 100, substeps: 50}
