# yaml-language-server: $schema=../../schema/model.schema.json
# A plain potential that ignores the obstacle between x0 and the target: the gradient flow
# and the classical solution drive straight into the disk (the loop stops them there with a
# collision); pi_eps with safe sampling stops short of it.
name: unicycle_through_disk
states: [x1, x2, x3]
vector_fields:
  f1: [cos(x3), sin(x3), 0]
  f2: [0, 0, 1]
obstacles:
  coordinates: [x1, x2]
  workspace: {center: [0, 0], radius: 5}
  disks:
    - {center: [5, 5], radius: 0.5}
    - {center: [0, 0.05], radius: 0.5}
potential: (x1 + 2)**2 + x2**2 + x3**2
target: [-2, 0, 0]
basis: {fields: [f1, f2], brackets: [[f1, f2]]}
controller: {gamma: 1.0, epsilon: 0.1}
simulation: {x0: [2, 0, 0], t0: 0, t_final: 20, substeps: 20}
