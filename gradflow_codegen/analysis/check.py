"""`gradflow-gen check`: the rank condition (paper Assumption 2) and the basis, as text."""

from __future__ import annotations

import numpy as np
import sympy

from ..derivation.basis import sample_points
from ..derivation.derive import Derivation
from ..derivation.numeric import matrix_evaluator, potential_and_gradient
from ..errors import printable
from ..derivation.screen import summary
from ..runtime.constants import SINGULAR_TOL, STEPS_PER_TONE, fastest_tone
from ..runtime.linalg import is_singular


def check(model) -> str:
    """What ``gradflow-gen check`` says of a model before it runs anything: n and m, the basis
    (given or chosen), F, its determinant and where F is singular, the frequency screen of
    degree-3/4 brackets, the smallest singular value of F at sample points.

    Parameters
    ----------
    model : Model, str or PathLike
        A model, or a model file's path.

    Returns
    -------
    str
        The text, one finding per line (the command adds the nominal run's feasibility,
        which needs the compiled package).

    Raises
    ------
    ModelError
        A bad model (BasisError when no basis satisfies the rank condition).

    Examples
    --------
    >>> import gradflow_codegen as g
    >>> print(g.check("models/unicycle_stabilize.yaml").splitlines()[1])  # doctest: +SKIP
    n = 3 states, m = 2 inputs
    """
    from ..derivation.derive import derive
    from ..frontend.model import as_model

    return check_text(derive(as_model(model)))


def check_text(derivation: Derivation) -> str:
    """The check report: n, m, basis, det F, where F is singular, sigma_min of F."""
    model, basis = derivation.model, derivation.basis
    names = basis.names(model.plant.controls)
    columns = names["fields"] + [entry.label(model.plant.controls) for entry in basis.brackets]
    lines = [
        f"model: {model.name} ({printable(model.file)})",
        f"n = {model.n} states, m = {model.m} inputs"
        + (" (fully actuated: no brackets, no dithers)" if derivation.fully_actuated else ""),
        f"basis ({'chosen by the tool' if basis.chosen else 'from the model'}): "
        f"{basis.summary(model.plant.controls)}",
        f"F = ({' | '.join(columns)})",
    ]
    if not derivation.fully_actuated:
        lines += dither_lines(derivation)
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
    singular = [(point, time) for point, time, is_bad in where if is_bad]
    if singular:
        point, time = singular[0]
        lines.append(f"F is singular (a pivot below {SINGULAR_TOL:g} of its largest entry, "
                     f"or not finite) at {len(singular)} of {len(where)} sample points, e.g. "
                     f"x = {np.array2string(point, precision=4)}, t = {time:.4g}")
    lines.append("rank condition: " + ("holds at every sample point" if not singular
                                       else f"FAILS at {len(singular)} of {len(where)} "
                                            "sample points"))
    lines += angle_warnings(derivation)
    return "\n".join(lines)


def dither_lines(derivation: Derivation) -> list[str]:
    """The frequency screen's verdict, and the steps the fastest dither tone needs."""
    model, basis = derivation.model, derivation.basis
    labels = [entry.label(model.plant.controls) for entry in basis.brackets]
    degrees = [entry.degree for entry in basis.brackets]
    fastest = fastest_tone(degrees, basis.kappa)
    wanted = STEPS_PER_TONE * fastest
    substeps = derivation.substeps
    steps = (f"dithers: the fastest tone makes {fastest} period{'s' * (fastest != 1)} per "
             f"interval; RK4 needs about {STEPS_PER_TONE} steps per period, substeps >= "
             f"{wanted}: " + (f"{substeps} (the default)" if model.simulation.substeps is None else
                f"the model gives {substeps}" + ("" if substeps >= wanted else
                                                 " (too few: the dithers are under-resolved)")))
    return [summary(basis.brackets, basis.kappa, model.plant.controls, labels), steps]


def angle_warnings(derivation: Derivation) -> list[str]:
    """A warning per declared angle in which P is not 2 pi-periodic at the sample points
    (a controller fed angles in another branch would then steer elsewhere)."""
    model = derivation.model
    if not model.plant.angles:
        return []
    def evaluate(point, time, params):
        return potential_and_gradient(model, point, time, params)[0]

    warnings = []
    for name in model.plant.angles:
        k = model.plant.states.index(name)
        for point, time, params in sample_points(model):
            shifted = np.array(point, dtype=float)
            shifted[k] += 2 * np.pi
            with np.errstate(all="ignore"):
                here, there = evaluate(point, time, params), evaluate(shifted, time, params)
            if np.isfinite(here) and not abs(there - here) <= 1e-9 * max(abs(here), 1.0):
                warnings.append(
                    f"warning: angles: P is not 2 pi-periodic in {name} (P changes by "
                    f"{there - here:.4g} when {name} grows by 2 pi at x = "
                    f"{np.array2string(np.asarray(point), precision=4)}): measured angles in "
                    f"another branch steer elsewhere; write it with periodic terms, e.g. "
                    f"2 - 2*cos({name} - {name}_target) instead of ({name} - {name}_target)**2")
                break
    return warnings


def sampled_singular_values(derivation: Derivation):
    """sigma_min of F, the worst sigma_min/sigma_max, and (x, t, singular?) at each of the
    basis choice's sample points."""
    evaluate = matrix_evaluator(derivation.F, list(derivation.x), derivation.t,
                                list(derivation.p))
    smallest, worst, where = np.inf, np.inf, []
    for point, time, params in sample_points(derivation.model):
        matrix = evaluate(point, time, params)
        where.append((point, time, is_singular(matrix)))
        if not np.all(np.isfinite(matrix)):
            worst = 0.0
            continue
        sigma = np.linalg.svd(matrix, compute_uv=False)
        smallest = min(smallest, sigma[-1])
        worst = min(worst, sigma[-1] / sigma[0] if sigma[0] > 0 else 0.0)
    return float(smallest), float(worst), where
