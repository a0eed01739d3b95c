"""The expression language: what it accepts, what it refuses, and that nothing else escapes."""

from __future__ import annotations

import os

import pytest
import sympy
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gradflow_codegen.errors import ExpressionError
from gradflow_codegen.frontend.expressions import MAX_CHARS, parse_expression

x, y = sympy.symbols("x y", real=True)
NAMES = {"x": x, "y": y}
EXAMPLES = int(os.environ.get("GRADFLOW_FUZZ_EXAMPLES", "300"))


@pytest.mark.parametrize("text, expected", [
    ("x + 2*y", x + 2 * y),
    ("0.1*x", sympy.Rational(1, 10) * x),
    ("x**2 - y**-1", x**2 - 1 / y),
    ("sin(x)**2 + cos(x)**2", sympy.sin(x)**2 + sympy.cos(x)**2),
    ("atan2(y, x)", sympy.atan2(y, x)),
    ("abs(x) + Abs(y)", sympy.Abs(x) + sympy.Abs(y)),
    ("min(x, y, 1)", sympy.Min(x, y, 1)),
    ("max(x, 0)", sympy.Max(x, 0)),
    ("sign(x)*sqrt(exp(log(2)))", sympy.sign(x) * sympy.sqrt(2)),
    ("pi/2 + E", sympy.pi / 2 + sympy.E),
    ("where(x > 0 and y <= 1, x, -x)",
     sympy.Piecewise((x, sympy.And(x > 0, y <= 1)), (-x, True))),
    ("where(not (x < 0 or y >= 2), 1, 0)",
     sympy.Piecewise((1, sympy.Not(sympy.Or(x < 0, y >= 2))), (0, True))),
    ("where(0 < x < 1, x, 0)", sympy.Piecewise((x, sympy.And(x > 0, x < 1)), (0, True))),
    (3, sympy.Integer(3)),
    (2.5, sympy.Rational(5, 2)),
    ("1_000 * x", 1000 * x),
])
def test_accepted_expressions(text, expected):
    assert parse_expression(text, NAMES) == expected


@pytest.mark.parametrize("text, message", [
    ("z", "undeclared name 'z'"),
    ("x.real", "attribute access"),
    ("x[0]", "subscripting"),
    ("lambda: 1", "a lambda"),
    ("[i for i in x]", "comprehension"),
    ("f'{x}'", "f-string"),
    ("'text'", "not a number"),
    ("__import__('os')", "unknown function '__import__'"),
    ("open('f')", "unknown function 'open'"),
    ("x if y else 1", "conditional expression"),
    ("(x := 1)", "assignment expression"),
    ("x @ y", "operator @ is not allowed"),
    ("x // y", "operator // is not allowed"),
    ("x == y", "only the comparisons"),
    ("sin(x, y)", r"sin\(\) takes 1 argument"),
    ("min(x)", "two or more"),
    ("sin", "must be called"),
    ("sin(*x)", "starred"),
    ("9**9**9**9", "finite double"),
    ("10.0**400", "finite double"),
    ("10**-400", "smallest normal double"),
    ("(-4.3)**1.7", "not a real number"),
    ("1e999", "finite double"),
    ("1/0", "division by zero"),
    ("0**-1", "zero to a negative power"),
    ("x**101", "exponents are limited"),
    ("x < 1", "is a condition"),
    ("where(x, 1, 2)", "expected a condition"),
    ("where(x > 1, x < 2, 2)", "condition is used where a number"),
    ("", "empty"),
    ("x +", "cannot parse"),
    ("x" * (MAX_CHARS + 1), "characters long"),
    ("-" * 5000 + "x", "too deeply nested"),
    ("-(" * 120 + "x" + ")" * 120, "nested deeper than 100"),
    ("+".join(["sin(x)"] * 1500), "syntax nodes"),
    (True, "boolean"),
    (None, "null"),
    ([1], "a list"),
    ("x\0", "cannot parse"),
    ("sqrt(-1)", "not a real number"),
    ("where(where(x > 0, x, y) < 1, 1, 0)", "cannot be used inside a condition"),
    ("where(x > log(-2), 1, 0)", "not a real number|non-real"),
])
def test_refused_expressions(text, message):
    with pytest.raises(ExpressionError, match=message):
        parse_expression(text, NAMES)


def test_parameters_may_be_constant_expressions():
    assert parse_expression("pi/2", {}) == sympy.pi / 2


@settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=list(HealthCheck),
          derandomize=True)
@given(st.text(max_size=80))
def test_random_text_gives_an_expression_or_our_error(text):
    expression_or_our_error(text)


def expression_or_our_error(text: str) -> None:
    """Parsing gives a finite sympy expression or raises ExpressionError, nothing else."""
    try:
        result = parse_expression(text, NAMES)
    except ExpressionError:
        return
    assert isinstance(result, sympy.Expr)
    assert not result.has(sympy.zoo, sympy.nan, sympy.oo)


TOKENS = st.sampled_from(["x", "y", "1", "0", "2.5", "1e308", "9", "+", "-", "*", "/", "**",
                          "(", ")", ",", "<", ">", " and ", " not ", "sin", "where", "min",
                          "abs", "sqrt", "log", "pi", "E", "atan2", ".", "[", "]", "'", "0x1"])


@settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=list(HealthCheck),
          derandomize=True)
@given(st.lists(TOKENS, max_size=25).map("".join))
def test_token_soup_gives_an_expression_or_our_error(text):
    expression_or_our_error(text)


def test_long_sums_are_not_deep():
    text = " + ".join(f"{k}*sin({k}*x)" for k in range(1, 200))
    result = parse_expression(text, NAMES)
    assert len(result.args) == 199


@pytest.mark.parametrize("text, expected", [
    ("(0.1234567)**(7.654321)", 0.1234567 ** 7.654321),
    ("(-0.5)**1001", -(0.5 ** 1001)),
    ("2**-2", 0.25),
    ("0**0", 1.0),
])
def test_constant_powers_stay_cheap_and_correct(text, expected):
    """Exact while cheap, a double otherwise: sympy would expand p**7654321 exactly."""
    assert float(parse_expression(text, {})) == pytest.approx(expected, rel=1e-12)
