"""The sympy -> CasADi translator (translate.py), rule by rule, against sympy's own numbers."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
import sympy

from gradflow_codegen.translate import TranslationError, matrix_to_casadi

from .conftest import assert_close

x, y = sympy.symbols("x y", real=True)


def evaluate(expr: sympy.Expr, point: tuple[float, float]) -> float:
    """The translated expression at (x, y), through a CasADi function."""
    X, Y = ca.SX.sym("x"), ca.SX.sym("y")
    translated = matrix_to_casadi(sympy.Matrix([[expr]]), {x: X, y: Y})
    return float(ca.Function("f", [X, Y], [translated])(*point))


def exact(expr: sympy.Expr, point: tuple[float, float]) -> float:
    return float(expr.subs({x: point[0], y: point[1]}).evalf(30))


POINTS = [(0.3, 1.7), (-1.2, 0.4), (2.5, -0.8)]


@pytest.mark.parametrize("expr", [
    x ** 2, x ** 3, x ** 4, x ** -1, x ** -3, y ** 7, x ** -6,       # small powers unrolled
    sympy.sqrt(y ** 2 + 1), 1 / sympy.sqrt(y ** 2 + 1),               # square roots
    (x ** 2 + 1) ** sympy.Rational(1, 3), (y ** 2 + 2) ** x,          # general powers
    sympy.atan2(y, x), sympy.Min(x, y, 0.5), sympy.Max(x, y, -0.5),
    sympy.Abs(x) * sympy.sign(y), sympy.pi * x + sympy.E,
    sympy.sinh(x) + sympy.cosh(y) - sympy.tanh(x * y),
    sympy.asin(sympy.tanh(x)) + sympy.acos(sympy.tanh(y)) + sympy.atan(x),
    sympy.exp(x) * sympy.log(y ** 2 + 1) + sympy.tan(x / 3),
], ids=str)
def test_each_rule_gives_sympys_value(expr):
    for point in POINTS:
        assert_close(evaluate(expr, point), exact(expr, point), 1e-14, str(expr))


def test_piecewise_is_undefined_outside_its_conditions():
    expr = sympy.Piecewise((x, x > 1), (y, sympy.And(x <= 1, y > 0)))
    assert evaluate(expr, (2.0, -1.0)) == 2.0
    assert evaluate(expr, (0.0, 3.0)) == 3.0
    assert np.isnan(evaluate(expr, (0.0, -3.0)))  # as sympy's lambdify gives
    closed = sympy.Piecewise((x, sympy.Or(x > 1, sympy.Not(y > 0))), (2 * y, True))
    assert evaluate(closed, (0.0, 3.0)) == 6.0 and evaluate(closed, (0.0, -1.0)) == 0.0


def test_derivatives_of_sign_are_taken_almost_everywhere():
    assert evaluate(sympy.diff(sympy.sign(x) * x, x), (0.5, 0.0)) == 1.0
    assert evaluate(sympy.DiracDelta(x), (0.0, 0.0)) == 0.0
    assert evaluate(sympy.Heaviside(x), (-2.0, 0.0)) == 0.0
    assert evaluate(sympy.Heaviside(x), (2.0, 0.0)) == 1.0


def test_shared_subexpressions_are_translated_once():
    shared = sympy.sin(x * y) + sympy.cos(x * y)
    memo: dict = {}
    X, Y = ca.SX.sym("x"), ca.SX.sym("y")
    matrix_to_casadi(sympy.Matrix([shared, 2 * shared]), {x: X, y: Y}, memo)
    assert memo[x * y] is memo[x * y]  # one entry per distinct subexpression
    assert sum(1 for key in memo if key == x * y) == 1


@pytest.mark.parametrize("expr, message", [
    (sympy.gamma(x), "the function gamma has no CasADi translation"),
    (sympy.Symbol("z") + x, "the symbol z is not an input"),
    (x + sympy.I, "not a finite real number"),
    (x * sympy.oo, "not a finite real number"),
])
def test_what_cannot_be_translated_is_an_error_naming_it(expr, message):
    with pytest.raises(TranslationError, match=message):
        evaluate(expr, (1.0, 1.0))
