# yaml-language-server: $schema=../schema/model.schema.json
name: car_obstacles
description: >
  The kinematic car among the paper's seven disks (section 5.3, workspace of radius 3.5) from
  (1, -1) to (-2, 1): the navigation function with K = 5 over the position, the heading and
  the steering angle, plus a barrier w phi^2 / (phi_max^2 - phi^2) that keeps the steering
  inside |phi| < phi_max (it grows without bound at the limit, and its gradient turns the
  steering back long before: the largest |phi| along the path is in the README).
states: [x, y, theta, phi]
parameters: {L: 0.5, phi_max: 1.0, w: 0.05}
definitions:
  e2: (x + 2)**2 + (y - 1)**2 + 2 - 2*cos(theta) + phi**2
  free: (12.25 - x**2 - y**2) * ((x - 2)**2 + (y - 1)**2 - 1) * (x**2 + (y + 0.25)**2 - 0.25) * ((x + 1.5)**2 + (y - 2)**2 - 0.5625) * ((x + 2)**2 + y**2 - 0.5625) * ((x - 1.5)**2 + (y + 2)**2 - 0.5625) * ((x - 0.5)**2 + (y - 2.5)**2 - 0.25) * ((x + 1)**2 + (y + 2)**2 - 1)
vector_fields:
  drive: [cos(theta), sin(theta), tan(phi) / L, 0]
  steer: [0, 0, 0, 1]
potential: e2 / (e2**5 + free)**(1/5) + w * phi**2 / (phi_max**2 - phi**2)
obstacles:
  coordinates: [x, y]
  workspace: {center: [0, 0], radius: 3.5}
  disks:
    - {center: [2, 1], radius: 1}
    - {center: [0, -0.25], radius: 0.5}
    - {center: [-1.5, 2], radius: 0.75}
    - {center: [-2, 0], radius: 0.75}
    - {center: [1.5, -2], radius: 0.75}
    - {center: [0.5, 2.5], radius: 0.5}
    - {center: [-1, -2], radius: 1}
angles: [theta]
target: [-2, 1, 0, 0]
plot: {position: [x, y], heading: theta}
controller: {gamma: 1.0, epsilon: 0.1}
simulation: {x0: [1, -1, 0, 0], t0: 0, t_final: 100, substeps: 100}
