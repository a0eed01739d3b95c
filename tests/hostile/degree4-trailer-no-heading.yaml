# expect-field: plot\.trailers
# expect: give plot.heading
name: hostile
states: [x1, x2, x3, x4, x5]
vector_fields:
  f1: [1, 0, x2, x3, x4]
  f2: [0, 1, 0, 0, 0]
potential: (x1**2 + x2**2 + x3**2 + x4**2 + x5**2) / 2
controller: {gamma: 1.0, epsilon: 0.1}
simulation: {x0: [1, -1, 0.5, 0.8, -0.4], t0: 0, t_final: 1}
plot: {position: [x1, x2], trailers: [{heading: x3, hitch: 1}]}
