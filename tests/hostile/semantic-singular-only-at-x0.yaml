# expect-field: simulation\.x0
# expect: F is singular at x0 for every choice of basis
name: hostile
states: [x1, x2, x3]
vector_fields:
  f1: [x1*cos(x3), x1*sin(x3), 0]
  f2: [0, 0, 1]
potential: (x1-1)**2 + x2**2 + x3**2
simulation: {x0: [0, 0.5, 0.5]}
