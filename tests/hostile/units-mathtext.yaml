# expect-field: units\.states\.x1
# expect: a unit is plain text
name: hostile
states: [x1, x2, x3]
parameters: {xs1: 1, xs2: -1, xs3: pi}
vector_fields:
  f1: [cos(x3), sin(x3), 0]
  f2: [0, 0, 1]
potential: (x1 - xs1)**2 + (x2 - xs2)**2 + (x3 - xs3)**2
basis: {fields: [f1, f2], brackets: [[f1, f2]], kappa: [1]}
simulation: {x0: [0, 0, 0], t0: 0, t_final: 1, substeps: 20}
controller: {gamma: 1.0, epsilon: 0.1}
units: {states: {x1: "$\\frac{m}{$"}}
