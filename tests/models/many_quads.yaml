# yaml-language-server: $schema=../../schema/model.schema.json
name: many_quads
states: [x1, x2, x3, x4, x5, x6, x7, x8]
vector_fields:
  f1: [1, 0, 0, 0, x2, 0, 0, 0]
  f2: [0, 1, 0, 0, 0, x3, 0, 0]
  f3: [0, 0, 1, 0, 0, 0, x4, 0]
  f4: [0, 0, 0, 1, 0, 0, 0, x1]
potential: x1**2 + x2**2 + x3**2 + x4**2 + x5**2 + x6**2 + x7**2 + x8**2
basis:
  fields: [f1, f2, f3, f4]
  brackets: [[f1, [f1, [f1, f2]]], [f2, [f2, [f2, f3]]], [f3, [f3, [f3, f4]]], [f4, [f4, [f4, f1]]]]
