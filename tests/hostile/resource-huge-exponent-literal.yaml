# expect-field: potential
# expect: beyond a double's range
name: hostile
states: [x1, x2, x3]
vector_fields:
  f1: [cos(x3), sin(x3), 0]
  f2: [0, 0, 1]
potential: 0e30000000*x1 + 0e30000000*x2 + 0e30000000*x3 + 0e30000000 + x1**2
