# expect-field: parameters\.a\\nFAKE\.yaml:1: name: forged second line\\x1b\[1A
# expect: not a valid parameter name
name: hostile
states: [x1, x2, x3]
parameters: {"a\nFAKE.yaml:1: name: forged second line\e[1A": 1}
vector_fields:
  f1: [cos(x3), sin(x3), 0]
  f2: [0, 0, 1]
potential: x1**2 + x2**2 + x3**2
