"""sympy -> CasADi SX, table-driven (in the style of sympy's code printers).

One table from sympy function class to CasADi operation and one recursive function with a
memo, so shared subexpressions are translated once. Anything not in the tables is a
:class:`TranslationError` naming it; there is no silent fallback.

Derivatives of the piecewise functions are taken almost everywhere: sympy's
``DiracDelta`` (the derivative of ``sign``) becomes 0 and ``Heaviside(x)`` becomes
``(1 + sign(x)) / 2``.
"""

from __future__ import annotations

from collections.abc import Mapping
from functools import reduce

import casadi as ca
import sympy

from .errors import ModelError


class TranslationError(ModelError):
    """A sympy construct that the CasADi translation does not support."""


KNOWN_FUNCTIONS = {
    sympy.sin: ca.sin, sympy.cos: ca.cos, sympy.tan: ca.tan,
    sympy.asin: ca.asin, sympy.acos: ca.acos, sympy.atan: ca.atan,
    sympy.sinh: ca.sinh, sympy.cosh: ca.cosh, sympy.tanh: ca.tanh,
    sympy.exp: ca.exp, sympy.log: ca.log, sympy.Abs: ca.fabs, sympy.sign: ca.sign,
    sympy.atan2: ca.atan2,
    sympy.Min: lambda *args: reduce(ca.fmin, args),
    sympy.Max: lambda *args: reduce(ca.fmax, args),
    sympy.Heaviside: lambda x, *_: 0.5 * (1 + ca.sign(x)),
    sympy.DiracDelta: lambda *_: ca.SX(0),
    sympy.StrictLessThan: ca.lt, sympy.LessThan: ca.le,
    sympy.StrictGreaterThan: ca.gt, sympy.GreaterThan: ca.ge,
    sympy.Equality: ca.eq, sympy.Unequality: ca.ne,
    sympy.And: lambda *args: reduce(ca.logic_and, args),
    sympy.Or: lambda *args: reduce(ca.logic_or, args),
    sympy.Not: ca.logic_not,
}


def matrix_to_casadi(matrix: sympy.MatrixBase, symbols: Mapping[sympy.Symbol, ca.SX],
                     memo: dict | None = None) -> ca.SX:
    """Translate a sympy matrix entry by entry into a dense SX matrix."""
    memo = {} if memo is None else memo
    rows, cols = matrix.shape
    result = ca.SX(rows, cols)
    for i in range(rows):
        for j in range(cols):
            result[i, j] = _translate(matrix[i, j], symbols, memo)
    return ca.densify(result)


def _translate(expr: sympy.Basic, symbols, memo) -> ca.SX:
    if expr in memo:
        return memo[expr]
    result = _dispatch(expr, symbols, memo)
    memo[expr] = result
    return result


def _dispatch(expr, symbols, memo):
    if isinstance(expr, sympy.Symbol):
        if expr not in symbols:
            raise TranslationError(f"the symbol {expr} is not an input of the function")
        return symbols[expr]
    if expr is sympy.pi:
        return ca.SX(ca.pi)
    if expr is sympy.E:
        return ca.exp(ca.SX(1))
    if expr is sympy.true:
        return ca.SX(1)
    if expr is sympy.false:
        return ca.SX(0)
    if expr.is_number and expr.is_extended_real is False:  # I, 1 + I, zoo
        raise TranslationError(f"the constant {expr} is not a finite real number")
    if isinstance(expr, sympy.Number):
        value = complex(expr)
        if value.imag != 0 or not abs(value.real) < float("inf"):
            raise TranslationError(f"the constant {expr} is not a finite real number")
        return ca.SX(value.real)
    args = [_translate(arg, symbols, memo) for arg in expr.args] \
        if not isinstance(expr, sympy.Piecewise) else None
    if isinstance(expr, sympy.Add):
        return reduce(lambda a, b: a + b, args)
    if isinstance(expr, sympy.Mul):
        return reduce(lambda a, b: a * b, args)
    if isinstance(expr, sympy.Pow):
        return _power(expr, args[0], args[1])
    if isinstance(expr, sympy.Piecewise):
        return _piecewise(expr, symbols, memo)
    operation = KNOWN_FUNCTIONS.get(type(expr))
    if operation is None:
        raise TranslationError(f"the function {type(expr).__name__} has no CasADi "
                               "translation")
    return operation(*args)


def _power(expr: sympy.Pow, base: ca.SX, exponent: ca.SX) -> ca.SX:
    power = expr.exp
    if power == sympy.Rational(1, 2):
        return ca.sqrt(base)
    if power == sympy.Rational(-1, 2):
        return 1 / ca.sqrt(base)
    if power.is_Integer:
        value = int(power)
        if value == -1:
            return 1 / base
        if 2 <= abs(value) <= 4:
            product = reduce(lambda a, b: a * b, [base] * abs(value))
            return product if value > 0 else 1 / product
        return ca.constpow(base, value)
    return ca.power(base, exponent)


def _piecewise(expr: sympy.Piecewise, symbols, memo) -> ca.SX:
    # Built from the last branch backwards. Outside all conditions a Piecewise is
    # undefined: NaN, as sympy's own lambdify gives.
    result = ca.SX(float("nan"))
    for value, condition in reversed(expr.args):
        translated = _translate(value, symbols, memo)
        if condition is sympy.true:
            result = translated
        else:
            result = ca.if_else(_translate(condition, symbols, memo), translated, result)
    return result
