# yaml-language-server: $schema=../schema/model.schema.json
# Written by models/kitty_curve.py: edit that script, not this file.
name: unicycle_track_kitty
description: >
  Unicycle tracking the kitty curve x*(t) = (0.01 xc(0.1 t), 0.01 yc(0.1 t), 0), t in [0, 20 pi] (paper section 5.2, non-feasible: x3* = 0 while x2* moves).
states: [x1, x2, x3]
parameters: {scale: 0.01, speed: 0.1}
definitions:
  s: speed*t
  xc: "(-721/4)*sin(1*s) + (2337/8)*cos(1*s) + (196/3)*sin(2*s) + (-43/5)*cos(2*s) + (-86/3)*sin(3*s) + (322/5)*cos(3*s) + (-131/2)*sin(4*s) + (-117/5)*cos(4*s) + (477/14)*sin(5*s) + (-26/5)*cos(5*s) + (27)*sin(6*s) + (-23/3)*cos(6*s) + (-29/2)*sin(7*s) + (143/4)*cos(7*s) + (68/5)*sin(8*s) + (-11/4)*cos(8*s) + (1/10)*sin(9*s) + (-31/3)*cos(9*s) + (23/4)*sin(10*s) + (-13/4)*cos(10*s) + (-9/2)*cos(11*s) + (-19/2)*sin(12*s) + (41/20)*cos(12*s) + (-85/21)*sin(13*s) + (8)*cos(13*s) + (2/3)*sin(14*s) + (2/3)*cos(14*s) + (27/5)*sin(15*s) + (6)*cos(15*s) + (7/4)*sin(16*s) + (17/4)*cos(16*s) + (17/9)*sin(17*s) + (-3/2)*cos(17*s) + (-4)*sin(18*s) + (-29/10)*cos(18*s) + (-1/2)*sin(19*s) + (11/6)*cos(19*s) + (1/6)*sin(20*s) + (12/5)*cos(20*s) + (6/7)*sin(21*s) + (3/2)*cos(21*s) + (-1/8)*sin(22*s) + (11/12)*cos(22*s) + (1/3)*sin(23*s) + (-4/5)*cos(23*s) + (3/2)*sin(24*s) + (1)*cos(24*s) + (13/5)*sin(25*s) + (17/8)*cos(25*s) + (1)*sin(26*s) + (-7/2)*cos(26*s) + (-2)*sin(27*s) + (-5/6)*cos(27*s) + (3/5)*sin(28*s) + (-11/10)*cos(28*s) + (-1/5)*sin(29*s) + (1/2)*cos(29*s) + (1/5)*sin(30*s) + (-1/5)*cos(30*s)"
  yc: "(-637/2)*sin(1*s) + (-125/2)*cos(1*s) + (-188/5)*sin(2*s) + (-521/9)*cos(2*s) + (-11/7)*sin(3*s) + (-359/3)*cos(3*s) + (-12/5)*sin(4*s) + (47/3)*cos(4*s) + (11/3)*sin(5*s) + (-33/2)*cos(5*s) + (-37/4)*sin(6*s) + (-5/4)*cos(6*s) + (8/3)*sin(7*s) + (31/8)*cos(7*s) + (65/6)*sin(8*s) + (9/10)*cos(8*s) + (-32/5)*sin(9*s) + (-119/4)*cos(9*s) + (-41/4)*sin(10*s) + (-17/2)*cos(10*s) + (-38/3)*sin(11*s) + (22/3)*cos(11*s) + (-47/8)*sin(12*s) + (15/4)*cos(12*s) + (5/4)*sin(13*s) + (-5/2)*cos(13*s) + (-41/7)*sin(14*s) + (19/6)*cos(14*s) + (-7/3)*sin(15*s) + (7/4)*cos(15*s) + (-13/7)*sin(16*s) + (31/4)*cos(16*s) + (17/4)*sin(17*s) + (-1)*cos(17*s) + (-9/4)*sin(18*s) + (11/10)*cos(18*s) + (8/9)*sin(19*s) + (-2/3)*cos(19*s) + (3/5)*sin(20*s) + (13/3)*cos(20*s) + (-2/5)*sin(21*s) + (-5/4)*cos(21*s) + (4/3)*sin(22*s) + (2/3)*cos(22*s) + (1/3)*sin(23*s) + (1/4)*cos(23*s) + (3/5)*sin(24*s) + (5/6)*cos(24*s) + (-3/5)*sin(25*s) + (6/5)*sin(26*s) + (3/4)*cos(26*s) + (-1/5)*sin(27*s) + (-1/2)*cos(27*s) + (10/9)*sin(28*s) + (-1/10)*cos(28*s) + (1/3)*sin(29*s) + (-1/3)*cos(29*s) + (-3/4)*sin(30*s) + (-1/19)*cos(30*s)"
vector_fields:
  f1: [cos(x3), sin(x3), 0]
  f2: [0, 0, 1]
potential: (x1 - scale*xc)**2 + (x2 - scale*yc)**2 + x3**2
basis: {fields: [f1, f2], brackets: [[f1, f2]], kappa: [1]}
controller: {gamma: 1.0, epsilon: 0.25}
simulation: {x0: [-4, 0, 0], t0: 0, t_final: 20*pi, substeps: 50}
