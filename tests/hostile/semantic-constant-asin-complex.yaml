# expect-field: potential
# expect: not a real number
name: hostile
states: [x1, x2, x3]
vector_fields:
  f1: [cos(x3), sin(x3), 0]
  f2: [0, 0, 1]
potential: asin(2)*x1**2
