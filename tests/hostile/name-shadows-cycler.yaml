# expect-field: name
# expect: the name of a module
name: cycler
states: [x1, x2, x3]
vector_fields:
  f1: [cos(x3), sin(x3), 0]
  f2: [0, 0, 1]
potential: x1**2 + x2**2 + x3**2
