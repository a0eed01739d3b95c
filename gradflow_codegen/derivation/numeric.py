"""Numbers before a package exists, through CasADi: the same translation of the model's
expressions that the package's functions use. P and grad_x P (the basis's sample points,
``check``'s warnings) and any matrix of the derivation (F and its candidate columns for the
basis choice and ``check``).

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
    p = ca.SX.sym("p", len(model.plant.parameters))
    symbols = {model.time_symbol: t,
               **{symbol: x[k] for k, symbol in enumerate(model.state_symbols)},
               **{symbol: p[k] for k, symbol in enumerate(model.parameter_symbols)}}
    potential = matrix_to_casadi(sympy.Matrix([[model.objective.potential]]), symbols)
    return ca.Function("potential_and_gradient", [x, t, p],
                       [potential, ca.densify(ca.gradient(potential, x))])


def potential_and_gradient(model, x, t: float, params) -> tuple[float, np.ndarray]:
    """P(x, t) and grad_x P(x, t) at one point, with the parameter values ``params``."""
    value, gradient = potential_function(model)(np.asarray(x, dtype=float), t,
                                                np.asarray(params, dtype=float))
    return float(value), np.asarray(gradient, dtype=float).reshape(-1)


def matrix_evaluator(matrix: sympy.Matrix, x, t, p):
    """(point, time, params) -> the value of ``matrix`` (an array of its shape), a function
    of the state symbols ``x``, the time symbol ``t`` and the parameter symbols ``p``.
    Non-finite values come out as NaN or Inf, as in the package."""
    states, time, parameters = ca.SX.sym("x", len(x)), ca.SX.sym("t"), ca.SX.sym("p", len(p))
    symbols = {t: time, **{symbol: states[k] for k, symbol in enumerate(x)},
               **{symbol: parameters[k] for k, symbol in enumerate(p)}}
    function = ca.Function("evaluate", [states, time, parameters],
                           [ca.densify(matrix_to_casadi(matrix, symbols))])

    def evaluate(point, time_value, params) -> np.ndarray:
        value = function(np.asarray(point, dtype=float), float(time_value),
                         np.asarray(params, dtype=float))
        return np.asarray(value, dtype=float).reshape(matrix.shape)

    return evaluate
