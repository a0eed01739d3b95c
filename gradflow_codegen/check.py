"""`gradflow-gen check`: the rank condition (paper Assumption 2) and the basis, as text."""

from __future__ import annotations

import numpy as np
import sympy

from .basis import SINGULAR_RATIO, sample_points
from .derive import Derivation


def check_text(derivation: Derivation) -> str:
    """The check report: n, m, basis, det F, where F is singular, sigma_min of F."""
    model, basis = derivation.model, derivation.basis
    names = basis.names(model.controls)
    columns = names["fields"] + [f"[{a}, {b}]" for a, b in names["brackets"]]
    lines = [
        f"model: {model.name} ({model.file})",
        f"n = {model.n} states, m = {model.m} inputs"
        + (" (fully actuated: no brackets, no dithers)" if derivation.fully_actuated else ""),
        f"basis ({'chosen by the tool' if basis.chosen else 'from the model'}): "
        f"S1 = {names['fields']}, S2 = {names['brackets']}, kappa = {names['kappa']}",
        f"F = ({' | '.join(columns)})",
    ]
    determinant = derivation.determinant
    if determinant is None:
        lines.append(f"det F: not formed symbolically (n = {model.n} or F too large); "
                     "F is solved numerically")
        lines.append("singular set of F: see the sampled values below")
    else:
        lines.append(f"det F = {sympy.sstr(determinant)}")
        if determinant.is_number and determinant != 0:
            lines.append("singular set of F (det F = 0): nowhere")
        else:
            lines.append(f"singular set of F: where {sympy.sstr(determinant)} = 0")
    smallest, ratio, where = sampled_singular_values(derivation)
    lines.append(f"smallest singular value of F over {len(where)} sample points: "
                 f"{smallest:.6g} (worst sigma_min/sigma_max {ratio:.3g})")
    singular = [point for point, value in where if value < SINGULAR_RATIO]
    if singular:
        lines.append(f"F is numerically singular at {len(singular)} sample point(s), e.g. "
                     f"x = {np.array2string(singular[0], precision=4)}")
    lines.append("rank condition: " + ("holds at every sample point" if not singular
                                       else "FAILS at some sample points"))
    return "\n".join(lines)


def sampled_singular_values(derivation: Derivation):
    """sigma_min of F and the worst sigma_min/sigma_max over the basis sample points."""
    model = derivation.model
    evaluate = sympy.lambdify([list(derivation.x), derivation.t, list(derivation.p)],
                              derivation.F, modules="numpy", dummify=True)
    rng = np.random.default_rng(7)
    smallest, worst, where = np.inf, np.inf, []
    for point, time, params in sample_points(model, rng):
        with np.errstate(all="ignore"):
            matrix = np.broadcast_to(np.asarray(evaluate(point, time, params), dtype=float),
                                     derivation.F.shape)
        if not np.all(np.isfinite(matrix)):
            where.append((point, 0.0))
            worst = 0.0
            continue
        sigma = np.linalg.svd(matrix, compute_uv=False)
        smallest = min(smallest, sigma[-1])
        ratio = sigma[-1] / sigma[0] if sigma[0] > 0 else 0.0
        worst = min(worst, ratio)
        where.append((point, ratio))
    return float(smallest), float(worst), where
