# expect-field: potential
# expect: too large to be a finite double
name: hostile
states: [x1, x2, x3]
vector_fields:
  f1: [cos(x3), sin(x3), 0]
  f2: [0, 0, 1]
potential: (cosh(800) - sinh(800))*x1**2
