# yaml-language-server: $schema=../schema/model.schema.json
name: omnidirectional_robot
description: >
  A fully actuated planar robot (m = n = 3: two body-frame velocities and a rotation), so
  S2 is empty, there are no dithers, and u = -gamma (f1 f2 f3)^-1 grad P. The tool chooses
  the basis. Stabilization at (1, 2, pi/4).
states: [px, py, theta]
vector_fields:
  forward: [cos(theta), sin(theta), 0]
  sideways: [-sin(theta), cos(theta), 0]
  turn: [0, 0, 1]
potential: (px - 1)**2 + (py - 2)**2 + (theta - pi/4)**2
controller: {gamma: 0.8, epsilon: 0.1}
simulation: {x0: [0, 0, 0], t0: 0, t_final: 8, substeps: 20}
