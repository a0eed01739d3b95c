# yaml-language-server: $schema=../schema/model.schema.json
name: unicycle_moving_obstacles
description: >
  Unicycle from (-3, 0) to (3, 0) while a disk of radius 0.6 crosses the straight path
  (its centre swings along x1 = 0.5, x2 = -2.5 cos(0.6 speed t), speed 1 by default) and a second
  disk sways beside the target; short-range barrier potential with range 0.5 (docs/method.md,
  obstacles; the paper's remark in section 3.5 on moving obstacles). The potential is
  time-varying: the controller steers along the current map's gradient at each sample.
states: [x1, x2, x3]
angles: [x3]
parameters: {speed: 1.0}
vector_fields:
  f1: [cos(x3), sin(x3), 0]
  f2: [0, 0, 1]
obstacles:
  coordinates: [x1, x2]
  workspace: {center: [0, 0], radius: 5}
  disks:
    - {center: [0.5, -2.5*cos(0.6*speed*t)], radius: 0.6}
    - {center: [1.8 + 0.3*sin(0.5*t), 1.2], radius: 0.5}
potential: {barrier: {target: [3, 0, 0], range: 0.5}}
basis: {fields: [f1, f2], brackets: [[f1, f2]]}
controller: {gamma: 0.2, epsilon: 0.05}
simulation: {x0: [-3, 0, 0], t0: 0, t_final: 30, substeps: 10}
