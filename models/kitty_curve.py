"""Write the two kitty-curve tracking models from the curve's Fourier coefficients.

The widely reproduced "first kitty curve" (its coefficients are below; whether the paper used exactly
this curve is not confirmed): xc(s) = sum_k a_k sin(k s) + b_k cos(k s), yc likewise with c, d,
k = 1..30, s in [0, 2 pi]. Both models trace it as x*(t) = 0.01 (xc, yc)(0.1 t) on
t in [0, 20 pi], the paper's scaling for the non-feasible curve; the feasible model uses the
same time scaling (the paper's 0.01 t would trace only a tenth of the curve in 20 pi).

Run from the repository root: python models/kitty_curve.py
"""

from __future__ import annotations

import json
from pathlib import Path

A = "-721/4, 196/3, -86/3, -131/2, 477/14, 27, -29/2, 68/5, 1/10, 23/4, 0, -19/2, -85/21, 2/3, 27/5, 7/4, 17/9, -4, -1/2, 1/6, 6/7, -1/8, 1/3, 3/2, 13/5, 1, -2, 3/5, -1/5, 1/5"
B = "2337/8, -43/5, 322/5, -117/5, -26/5, -23/3, 143/4, -11/4, -31/3, -13/4, -9/2, 41/20, 8, 2/3, 6, 17/4, -3/2, -29/10, 11/6, 12/5, 3/2, 11/12, -4/5, 1, 17/8, -7/2, -5/6, -11/10, 1/2, -1/5"
C = "-637/2, -188/5, -11/7, -12/5, 11/3, -37/4, 8/3, 65/6, -32/5, -41/4, -38/3, -47/8, 5/4, -41/7, -7/3, -13/7, 17/4, -9/4, 8/9, 3/5, -2/5, 4/3, 1/3, 3/5, -3/5, 6/5, -1/5, 10/9, 1/3, -3/4"
D = "-125/2, -521/9, -359/3, 47/3, -33/2, -5/4, 31/8, 9/10, -119/4, -17/2, 22/3, 15/4, -5/2, 19/6, 7/4, 31/4, -1, 11/10, -2/3, 13/3, -5/4, 2/3, 1/4, 5/6, 0, 3/4, -1/2, -1/10, -1/3, -1/19"


def coefficients(text: str) -> list[str]:
    return [item.strip() for item in text.split(",")]


def series(sines: list[str], cosines: list[str], derivative: int = 0) -> str:
    """sum_k s_k sin(k s) + c_k cos(k s), differentiated ``derivative`` times in s."""
    terms = []
    for k, (sine, cosine) in enumerate(zip(sines, cosines), start=1):
        # d/ds: sin -> k cos, cos -> -k sin
        for coefficient, function in ((sine, "sin"), (cosine, "cos")):
            if coefficient == "0":
                continue
            sign, name = 1, function
            for _ in range(derivative):
                if name == "sin":
                    name = "cos"
                else:
                    name, sign = "sin", -sign
            factor = f"{k ** derivative}*" if derivative else ""
            terms.append(f"{'-' if sign < 0 else '+'} {factor}({coefficient})*{name}({k}*s)")
    text = " ".join(terms)
    text = text[2:] if text.startswith("+ ") else text
    return json.dumps(text)  # a double-quoted YAML scalar: it may start with "-"


HEADER = """\
# Written by models/kitty_curve.py: edit that script, not this file.
name: {name}
description: >
  {description}
states: [x1, x2, x3]
parameters: {{scale: 0.01, speed: 0.1}}
definitions:
  s: speed*t
  xc: {xc}
  yc: {yc}
"""


def curve(s):
    """(xc(s), yc(s)) as numpy arrays, for plots and tests."""
    from fractions import Fraction

    import numpy as np

    a, b, c, d = (np.array([float(Fraction(v)) for v in coefficients(text)])
                  for text in (A, B, C, D))
    k = np.arange(1, 31)
    phase = np.asarray(s, dtype=float)[:, None] * k
    return ((a * np.sin(phase) + b * np.cos(phase)).sum(axis=1),
            (c * np.sin(phase) + d * np.cos(phase)).sum(axis=1))


def main() -> None:
    a, b, c, d = (coefficients(text) for text in (A, B, C, D))
    folder = Path(__file__).resolve().parent
    common = dict(xc=series(a, b), yc=series(c, d))
    infeasible = HEADER.format(
        name="unicycle_track_kitty",
        description=("Unicycle tracking the kitty curve x*(t) = (0.01 xc(0.1 t), 0.01 yc(0.1 t), 0), "
                     "t in [0, 20 pi] (paper section 5.2, non-feasible: x3* = 0 while x2* moves)."),
        **common) + """\
vector_fields:
  f1: [cos(x3), sin(x3), 0]
  f2: [0, 0, 1]
potential: (x1 - scale*xc)**2 + (x2 - scale*yc)**2 + x3**2
basis: {fields: [f1, f2], brackets: [[f1, f2]], kappa: [1]}
controller: {gamma: 1.0, epsilon: 0.25}
simulation: {x0: [-4, 0, 0], t0: 0, t_final: 20*pi, substeps: 50}
"""
    feasible = HEADER.format(
        name="unicycle_track_kitty_feasible",
        description=("Unicycle tracking the kitty curve made feasible: heading x3* along the "
                     "curve's velocity (cos x3*, sin x3*) = v / |v|, feedforward u1 = |v|, "
                     "u2 = d x3* / dt (paper section 5.2). The heading error is measured as "
                     "|(cos x3, sin x3) - v / |v||^2 = 2 - 2 cos(x3 - x3*), which equals "
                     "(x3 - x3*)^2 to second order and does not jump when x3* wraps at pi."),
        **common) + f"""\
  dxc: {series(a, b, 1)}
  dyc: {series(c, d, 1)}
  ddxc: {series(a, b, 2)}
  ddyc: {series(c, d, 2)}
  vx: scale*speed*dxc
  vy: scale*speed*dyc
  ax: scale*speed**2*ddxc
  ay: scale*speed**2*ddyc
  v: sqrt(vx**2 + vy**2)
vector_fields:
  f1: [cos(x3), sin(x3), 0]
  f2: [0, 0, 1]
potential: (x1 - scale*xc)**2 + (x2 - scale*yc)**2 + (cos(x3) - vx/v)**2 + (sin(x3) - vy/v)**2
basis: {{fields: [f1, f2], brackets: [[f1, f2]], kappa: [1]}}
controller:
  gamma: 1.0
  epsilon: 0.25
  feedforward: [v, (vx*ay - vy*ax)/v**2]
simulation: {{x0: [-4, 0, 0], t0: 0, t_final: 20*pi, substeps: 50}}
"""
    editor = "# yaml-language-server: $schema=../schema/model.schema.json\n"
    (folder / "unicycle_track_kitty.yaml").write_text(editor + infeasible)
    (folder / "unicycle_track_kitty_feasible.yaml").write_text(editor + feasible)


if __name__ == "__main__":
    main()
