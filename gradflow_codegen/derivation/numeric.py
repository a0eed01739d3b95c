"""P and grad_x P of a model as one numeric CasADi function, for the stages that evaluate
the potential before a package exists (the basis's sample points, ``check``'s warnings).

The gradient is CasADi's reverse-mode derivative of the translated P, as in the generated
functions (:mod:`.functions`): linear in P's size where sympy's would not be.
"""

from __future__ import annotations

import functools

import casadi as ca
import numpy as np
import sympy

from ..translate import matrix_to_casadi


@functools.lru_cache(maxsize=8)
def potential_function(model) -> ca.Function:
    """(x, t, p) -> (P, grad_x P) of a :class:`~.model.Model`."""
    x, t = ca.SX.sym("x", model.n), ca.SX.sym("t")
    p = ca.SX.sym("p", len(model.parameters))
    symbols = {model.time_symbol: t,
               **{symbol: x[k] for k, symbol in enumerate(model.state_symbols)},
               **{symbol: p[k] for k, symbol in enumerate(model.parameter_symbols)}}
    potential = matrix_to_casadi(sympy.Matrix([[model.potential]]), symbols)
    return ca.Function("potential_and_gradient", [x, t, p],
                       [potential, ca.densify(ca.gradient(potential, x))])


def potential_and_gradient(model, x, t: float, params) -> tuple[float, np.ndarray]:
    """P(x, t) and grad_x P(x, t) at one point, with the parameter values ``params``."""
    value, gradient = potential_function(model)(np.asarray(x, dtype=float), t,
                                                np.asarray(params, dtype=float))
    return float(value), np.asarray(gradient, dtype=float).reshape(-1)
