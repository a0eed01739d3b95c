# expect-field: actuators
# expect: 65 actuators; the limit is 64
name: hostile
states: [x1, x2, x3]
parameters: {xs1: 1, xs2: -1, xs3: pi, r: 0.05}
vector_fields:
  f1: [cos(x3), sin(x3), 0]
  f2: [0, 0, 1]
potential: (x1 - xs1)**2 + (x2 - xs2)**2 + (x3 - xs3)**2
basis: {fields: [f1, f2], brackets: [[f1, f2]], kappa: [1]}
simulation: {x0: [0, 0, 0], t0: 0, t_final: 1, substeps: 20}
actuators:
  a0: {value: f1/r, limit: 5}
  a1: {value: f1/r, limit: 5}
  a2: {value: f1/r, limit: 5}
  a3: {value: f1/r, limit: 5}
  a4: {value: f1/r, limit: 5}
  a5: {value: f1/r, limit: 5}
  a6: {value: f1/r, limit: 5}
  a7: {value: f1/r, limit: 5}
  a8: {value: f1/r, limit: 5}
  a9: {value: f1/r, limit: 5}
  a10: {value: f1/r, limit: 5}
  a11: {value: f1/r, limit: 5}
  a12: {value: f1/r, limit: 5}
  a13: {value: f1/r, limit: 5}
  a14: {value: f1/r, limit: 5}
  a15: {value: f1/r, limit: 5}
  a16: {value: f1/r, limit: 5}
  a17: {value: f1/r, limit: 5}
  a18: {value: f1/r, limit: 5}
  a19: {value: f1/r, limit: 5}
  a20: {value: f1/r, limit: 5}
  a21: {value: f1/r, limit: 5}
  a22: {value: f1/r, limit: 5}
  a23: {value: f1/r, limit: 5}
  a24: {value: f1/r, limit: 5}
  a25: {value: f1/r, limit: 5}
  a26: {value: f1/r, limit: 5}
  a27: {value: f1/r, limit: 5}
  a28: {value: f1/r, limit: 5}
  a29: {value: f1/r, limit: 5}
  a30: {value: f1/r, limit: 5}
  a31: {value: f1/r, limit: 5}
  a32: {value: f1/r, limit: 5}
  a33: {value: f1/r, limit: 5}
  a34: {value: f1/r, limit: 5}
  a35: {value: f1/r, limit: 5}
  a36: {value: f1/r, limit: 5}
  a37: {value: f1/r, limit: 5}
  a38: {value: f1/r, limit: 5}
  a39: {value: f1/r, limit: 5}
  a40: {value: f1/r, limit: 5}
  a41: {value: f1/r, limit: 5}
  a42: {value: f1/r, limit: 5}
  a43: {value: f1/r, limit: 5}
  a44: {value: f1/r, limit: 5}
  a45: {value: f1/r, limit: 5}
  a46: {value: f1/r, limit: 5}
  a47: {value: f1/r, limit: 5}
  a48: {value: f1/r, limit: 5}
  a49: {value: f1/r, limit: 5}
  a50: {value: f1/r, limit: 5}
  a51: {value: f1/r, limit: 5}
  a52: {value: f1/r, limit: 5}
  a53: {value: f1/r, limit: 5}
  a54: {value: f1/r, limit: 5}
  a55: {value: f1/r, limit: 5}
  a56: {value: f1/r, limit: 5}
  a57: {value: f1/r, limit: 5}
  a58: {value: f1/r, limit: 5}
  a59: {value: f1/r, limit: 5}
  a60: {value: f1/r, limit: 5}
  a61: {value: f1/r, limit: 5}
  a62: {value: f1/r, limit: 5}
  a63: {value: f1/r, limit: 5}
  a64: {value: f1/r, limit: 5}
