# expect-field: vector_fields
# expect: not finite at .* sample points
name: hostile
states: [x1, x2, x3]
vector_fields:
  f1: [cos(x3), sin(x3), 0]
  f2: [0, 0, sqrt(x1)]
potential: x1**2 + x2**2 + x3**2
simulation: {x0: [0.5, 0.5, 0.5]}
