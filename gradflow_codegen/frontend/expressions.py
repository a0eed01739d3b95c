"""The expression language of model files, parsed safely into sympy.

Model files are untrusted text. An expression is parsed with :func:`ast.parse` (which only
builds a syntax tree and runs nothing), every node is checked against a whitelist, and the
sympy expression is built by a small recursive translator. ``eval``, ``exec``, ``sympify``
and ``parse_expr`` are never applied to user text.

Language (docs/method.md, the model file): numbers, declared names, ``+ - * / **``, parentheses,
``pi``, ``E``, the functions in :data:`FUNCTIONS`, and ``where(cond, a, b)`` whose condition
may use comparisons, ``and``, ``or`` and ``not``.
"""

from __future__ import annotations

import ast
import difflib
import math
from collections.abc import Mapping
from fractions import Fraction

import sympy

from ..errors import ExpressionError

#: Longest accepted expression text, in characters.
MAX_CHARS = 20_000
#: Most syntax-tree nodes in one expression.
MAX_NODES = 5_000
#: Deepest nesting of syntax-tree nodes in one expression.
MAX_DEPTH = 100
#: Largest |n| in ``base ** n`` when the base is not a constant.
MAX_SYMBOLIC_EXPONENT = 100
#: Largest decimal exponent of a number literal (doubles span about 1e-324 ... 1e308).
MAX_DECIMAL_EXPONENT = 400
#: Largest magnitude a constant may reach (the largest finite double).
MAX_MAGNITUDE = 1.7976931348623157e308

def wrap(angle: sympy.Expr) -> sympy.Expr:
    """An angle wrapped to (-pi, pi] (up to rounding at +-pi): atan2(sin a, cos a), smooth
    with derivative 1 away from the cut, so gradients stay exact."""
    return sympy.atan2(sympy.sin(angle), sympy.cos(angle))


#: Function name -> (sympy constructor, number of arguments; None: two or more).
FUNCTIONS: dict[str, tuple[object, int | None]] = {
    "sin": (sympy.sin, 1), "cos": (sympy.cos, 1), "tan": (sympy.tan, 1),
    "asin": (sympy.asin, 1), "acos": (sympy.acos, 1), "atan": (sympy.atan, 1),
    "atan2": (sympy.atan2, 2),
    "sinh": (sympy.sinh, 1), "cosh": (sympy.cosh, 1), "tanh": (sympy.tanh, 1),
    "exp": (sympy.exp, 1), "log": (sympy.log, 1), "sqrt": (sympy.sqrt, 1),
    "Abs": (sympy.Abs, 1), "abs": (sympy.Abs, 1), "sign": (sympy.sign, 1),
    "min": (sympy.Min, None), "max": (sympy.Max, None),
    "wrap": (wrap, 1),
}
CONSTANTS: dict[str, sympy.Expr] = {"pi": sympy.pi, "E": sympy.E}
#: Names a model may not declare: they already mean something in expressions.
RESERVED_NAMES = frozenset(FUNCTIONS) | frozenset(CONSTANTS) | {"where"}

_BINARY = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/", ast.Pow: "**"}
#: How the refused binary operators are written (for the message).
_REFUSED_OPERATORS = {ast.BitXor: "^", ast.BitAnd: "&", ast.BitOr: "|", ast.Mod: "%",
                      ast.FloorDiv: "//", ast.MatMult: "@", ast.LShift: "<<",
                      ast.RShift: ">>"}
_COMPARE = {ast.Lt: sympy.StrictLessThan, ast.LtE: sympy.LessThan,
            ast.Gt: sympy.StrictGreaterThan, ast.GtE: sympy.GreaterThan}
_NOT_FINITE = (sympy.zoo, sympy.oo, -sympy.oo, sympy.nan)


def _first_atom(expr: sympy.Basic, wanted) -> sympy.Basic | None:
    """The first subexpression for which ``wanted`` holds, each distinct one visited once.

    sympy's ``has`` and ``free_symbols`` walk the expression as a tree: definitions that
    reuse the one before twice (d_k = sin(d_{k-1}) + cos(d_{k-1})) make that tree 2^k nodes
    of a DAG of 3k; this walk is linear in the DAG."""
    seen, stack = set(), [expr]
    while stack:
        item = stack.pop()
        if item in seen:
            continue
        seen.add(item)
        if wanted(item):
            return item
        stack.extend(item.args)
    return None


def parse_expression(text: object, names: Mapping[str, sympy.Expr], *,
                     field: str | None = None) -> sympy.Expr:
    """Parse one expression of the model language into sympy.

    Parameters
    ----------
    text : str, int or float
        The expression (YAML gives numbers as numbers).
    names : mapping of str to sympy expressions
        Every declared name and what it stands for (a symbol, or a definition's expression).
    field : str, optional
        The field path named in errors (``vector_fields.f1[0]``).

    Returns
    -------
    sympy.Expr

    Raises
    ------
    ExpressionError
        For anything outside the language (attribute access, calls of other names, strings,
        lambdas ...) or a value that is not finite. Nothing is ever evaluated.

    Examples
    --------
    >>> import sympy
    >>> x = sympy.Symbol("x", real=True)
    >>> parse_expression("2*sin(x)**2 + where(x > 0, x, 0)", {"x": x})
    Piecewise((x, x > 0), (0, True)) + 2*sin(x)**2
    >>> parse_expression("__import__('os')", {"x": x})
    Traceback (most recent call last):
    ...
    gradflow_codegen.errors.ExpressionError: <model>: unknown function '__import__' (allowed: ...
    """
    text, tree = _parsed(text, field)
    _check_size(tree, text, field)
    expr = _Translator(text, names, field).build(tree.body)
    if _is_condition(expr):
        raise ExpressionError(f"{_quote(text)} is a condition, expected a number-valued "
                              "expression", field=field)
    if _first_atom(expr, lambda e: e in _NOT_FINITE) is not None:
        raise ExpressionError(f"{_quote(text)} is not finite (it evaluates to {expr})",
                              field=field)
    return expr


def _parsed(text: object, field: str | None) -> tuple[str, ast.Expression]:
    """The text (a number as its repr) and its Python syntax tree, refused when it is not
    text or a finite number, too long, empty, not ASCII or not one Python expression."""
    if isinstance(text, bool) or not isinstance(text, (str, int, float)):
        raise ExpressionError(
            f"expected an expression (text or a number), got {describe(text)}", field=field)
    if isinstance(text, float) and not math.isfinite(text):
        raise ExpressionError(f"expected a finite number, got {text}", field=field)
    if not isinstance(text, str):
        text = repr(text)
    if len(text) > MAX_CHARS:
        raise ExpressionError(
            f"expression is {len(text)} characters long; the limit is {MAX_CHARS}", field=field)
    if not text.strip():
        raise ExpressionError("expected an expression, got empty text", field=field)
    if not text.isascii():
        # Python's parser NFKC-normalizes identifiers: a mathematical-italic x1 or a
        # superscript pi would silently read as the declared name; refuse them instead
        character = next(c for c in text if not c.isascii())
        raise ExpressionError(f"non-ASCII character U+{ord(character):04X} in "
                              f"{_quote(text)}: expressions are plain ASCII", field=field)
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except (SyntaxError, ValueError) as error:
        detail = getattr(error, "msg", None) or str(error)
        raise ExpressionError(f"cannot parse {_quote(text)}: {detail}", field=field) from None
    except (RecursionError, MemoryError):
        # CPython's parser gives up on very deep nesting (e.g. thousands of unary minuses).
        detail = "too deeply nested or too long for Python's parser"
        raise ExpressionError(f"cannot parse {_quote(text)}: {detail}", field=field) from None
    return text, tree


def _is_condition(value: sympy.Basic) -> bool:
    """True for comparisons and their and/or/not (sympy symbols are Boolean too: not those)."""
    return isinstance(value, sympy.logic.boolalg.Boolean) and not isinstance(value, sympy.Expr)


def _check_size(tree: ast.AST, text: str, field: str | None) -> None:
    """Refuse trees over the node or depth limit, without recursion.

    A chain of the same kind of operator (``a + b - c + ...``, ``a * b / c``) counts as
    one level, as it reads: long sums are fine, deep nesting is not.
    """
    count = 0
    stack = [(tree, 0)]
    while stack:
        node, depth = stack.pop()
        count += 1
        if count > MAX_NODES:
            raise ExpressionError(f"{_quote(text)} has more than {MAX_NODES} syntax nodes",
                                  field=field)
        if depth > MAX_DEPTH:
            raise ExpressionError(f"{_quote(text)} is nested deeper than {MAX_DEPTH} levels",
                                  field=field)
        for child in ast.iter_child_nodes(node):
            same_chain = (isinstance(node, ast.BinOp) and child is node.left
                          and _chain_kind(child) is not None
                          and _chain_kind(child) == _chain_kind(node))
            stack.append((child, depth if same_chain else depth + 1))


def _chain_kind(node: ast.AST) -> str | None:
    if isinstance(node, ast.BinOp):
        if isinstance(node.op, (ast.Add, ast.Sub)):
            return "sum"
        if isinstance(node.op, (ast.Mult, ast.Div)):
            return "product"
    return None


class _Translator:
    """One recursive walk from a whitelisted ``ast`` tree to sympy."""

    def __init__(self, text: str, names: Mapping[str, sympy.Expr], field: str | None) -> None:
        self.text = text
        self.names = names
        self.field = field

    def fail(self, node: ast.AST, why: str) -> ExpressionError:
        """The error at ``node``, quoting the expression (and the piece, when it is only a
        part of it)."""
        whole = self.text.strip()
        segment = ast.get_source_segment(whole, node) or whole
        where = _quote(whole) if segment == whole else f"{_quote(segment)} of {_quote(whole)}"
        return ExpressionError(f"{why} in {where}", field=self.field)

    def build(self, node: ast.AST) -> sympy.Basic:
        method = getattr(self, "_" + type(node).__name__, None)
        if method is None:
            raise self.fail(node, f"{_NODE_WORDS.get(type(node), type(node).__name__)} "
                                  "is not allowed")
        return method(node)

    def _Constant(self, node: ast.Constant) -> sympy.Expr:
        value = node.value
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.fail(node, f"the constant {value!r} is not a number")
        if isinstance(value, float) and not math.isfinite(value):
            raise self.fail(node, "the number is too large to be a finite double")
        if isinstance(value, int) and abs(value) > MAX_MAGNITUDE:
            raise self.fail(node, "the integer is too large to be a finite double")
        # Exact rationals from the literal's own digits: 0.1 means 1/10, not a binary float.
        literal = ast.get_source_segment(self.text.strip(), node)
        if literal and "e" in literal.lower() and not literal.lower().startswith("0x"):
            exponent = literal.lower().replace("_", "").rpartition("e")[2].lstrip("+-")
            if len(exponent) > 3 or int(exponent) > MAX_DECIMAL_EXPONENT:
                # Fraction would expand 10**exponent (0e30000000: a 30-million-digit integer)
                raise self.fail(node, f"the exponent of {literal[:40]!r} is beyond a double's "
                                      f"range (at most {MAX_DECIMAL_EXPONENT})")
        try:
            exact = Fraction(literal.replace("_", "")) if literal else Fraction(value)
        except (ValueError, ZeroDivisionError):
            exact = Fraction(value)
        return sympy.Rational(exact.numerator, exact.denominator)

    def _Name(self, node: ast.Name) -> sympy.Expr:
        if node.id in self.names:
            return self.names[node.id]
        if node.id in CONSTANTS:
            return CONSTANTS[node.id]
        if node.id in FUNCTIONS or node.id == "where":
            raise self.fail(node, f"{node.id!r} is a function and must be called")
        close = difflib.get_close_matches(node.id, [*self.names, *CONSTANTS], n=1, cutoff=0.6)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise ExpressionError(f"undeclared name {node.id!r}{hint} in "
                              f"{_quote(self.text.strip())}", field=self.field)

    def _UnaryOp(self, node: ast.UnaryOp) -> sympy.Basic:
        operand = self.build(node.operand)
        if isinstance(node.op, ast.USub):
            return -self._number(node.operand, operand)
        if isinstance(node.op, ast.UAdd):
            return self._number(node.operand, operand)
        if isinstance(node.op, ast.Not):
            return sympy.Not(self._condition(node.operand, operand))
        raise self.fail(node, "this unary operator is not allowed")

    def _BinOp(self, node: ast.BinOp) -> sympy.Expr:
        if type(node.op) not in _BINARY:
            symbol = _REFUSED_OPERATORS.get(type(node.op), type(node.op).__name__)
            hint = "; use ** for powers" if isinstance(node.op, ast.BitXor) else ""
            raise self.fail(node, f"the operator {symbol} is not allowed{hint} "
                                  "(allowed: + - * / **)")
        if isinstance(node.op, ast.Pow):
            base = self._number(node.left, self.build(node.left))
            exponent = self._number(node.right, self.build(node.right))
            return self._power(node, base, exponent)
        # Walk a chain of + - (or * /) down its left spine without recursion: long sums
        # are common (Fourier series) and must not exhaust Python's stack.
        kind, links, head = _chain_kind(node), [], node
        while _chain_kind(head) == kind:
            links.append((head, head.op, head.right))
            head = head.left
        result = self._number(head, self.build(head))
        for link, op, right in reversed(links):
            value = self._number(right, self.build(right))
            if isinstance(op, ast.Add):
                result = result + value
            elif isinstance(op, ast.Sub):
                result = result - value
            elif isinstance(op, ast.Mult):
                result = result * value
            else:
                if value == 0:
                    raise self.fail(link, "division by zero")
                result = result / value
            result = self._finite(link, result)
        return result

    def _power(self, node: ast.BinOp, base: sympy.Expr, exponent: sympy.Expr) -> sympy.Expr:
        if base.is_Number and exponent.is_Number:
            return self._finite(node, self._constant_power(node, base, exponent))
        if exponent.is_Number and abs(exponent) > MAX_SYMBOLIC_EXPONENT:
            raise self.fail(node, f"exponents are limited to |n| <= {MAX_SYMBOLIC_EXPONENT}")
        return self._finite(node, base ** exponent)

    def _constant_power(self, node: ast.BinOp, base: sympy.Expr, exponent: sympy.Expr):
        """base ** exponent of two numbers, refused when not a finite real double, and exact
        only while that is cheap (sympy would otherwise expand p**n for enormous n)."""
        base, exponent = sympy.Rational(base), sympy.Rational(exponent)
        if base == 0:
            if exponent < 0:
                raise self.fail(node, "zero to a negative power is not finite")
            return sympy.Integer(0 if exponent > 0 else 1)
        if base < 0 and exponent.q != 1:
            raise self.fail(node, "a negative number to a fractional power is not a real number")
        magnitude = float(exponent) * (math.log10(abs(base.p)) - math.log10(base.q))
        if magnitude > 308:
            raise self.fail(node, "the power's result cannot be a finite double")
        if magnitude < -307:
            raise self.fail(node, "the power's result is below the smallest normal double")
        digits = len(str(abs(base.p))) + len(str(base.q))
        if abs(exponent.p) <= 64 and exponent.q <= 64 and abs(exponent.p) * digits <= 4000:
            return base ** exponent
        sign = -1.0 if base < 0 and exponent.p % 2 else 1.0  # exponent is whole if base < 0
        return sympy.Float(sign * float(abs(base)) ** float(exponent))

    def _Call(self, node: ast.Call) -> sympy.Basic:
        if not isinstance(node.func, ast.Name):
            raise self.fail(node, "only calls of the language's functions are allowed")
        name = node.func.id
        if node.keywords:
            raise self.fail(node, f"{name}() takes no keyword arguments")
        if any(isinstance(arg, ast.Starred) for arg in node.args):
            raise self.fail(node, f"{name}() takes no starred arguments")
        if name == "where":
            if len(node.args) != 3:
                raise self.fail(node, f"where(cond, a, b) takes 3 arguments, got {len(node.args)}")
            condition = self._condition(node.args[0], self.build(node.args[0]))
            then = self._number(node.args[1], self.build(node.args[1]))
            otherwise = self._number(node.args[2], self.build(node.args[2]))
            return sympy.Piecewise((then, condition), (otherwise, True))
        if name not in FUNCTIONS:
            allowed = ", ".join(sorted(FUNCTIONS)) + ", where"
            raise self.fail(node, f"unknown function {name!r} (allowed: {allowed})")
        constructor, arity = FUNCTIONS[name]
        if arity is None and len(node.args) < 2:
            raise self.fail(node, f"{name}() takes two or more arguments")
        if arity is not None and len(node.args) != arity:
            raise self.fail(node, f"{name}() takes {arity} argument{'s' * (arity > 1)}, "
                                  f"got {len(node.args)}")
        args = [self._number(arg, self.build(arg)) for arg in node.args]
        value = self._finite(node, constructor(*args))
        if not value.is_Number and _first_atom(value, lambda e: e.is_Symbol) is None:
            # a constant such as exp(1000), asin(2) or cosh(800): what the generated double
            # code will compute must be a finite real
            number = complex(value.evalf(30))
            if number.imag != 0:
                raise self.fail(node, f"{name}(...) of these arguments is not a real number")
            if not math.isfinite(number.real) or abs(number.real) > MAX_MAGNITUDE:
                raise self.fail(node, f"{name}(...) of these arguments is too large to be a "
                                      "finite double")
        return value

    def _Compare(self, node: ast.Compare) -> sympy.Basic:
        operands = [node.left, *node.comparators]
        values = [self._number(operand, self.build(operand)) for operand in operands]
        if any(_first_atom(value, lambda e: isinstance(e, sympy.Piecewise)) is not None
               for value in values):
            # sympy would rewrite the condition into sets and simplify it: unboundedly slow
            raise self.fail(node, "where(...) cannot be used inside a condition")
        parts = []
        for op, left, right in zip(node.ops, values, values[1:]):
            if type(op) not in _COMPARE:
                raise self.fail(node, "only the comparisons < <= > >= are allowed")
            try:
                parts.append(_COMPARE[type(op)](left, right))
            except TypeError:  # sympy refuses to order non-real constants
                raise self.fail(node, "the comparison is between non-real values") from None
        return sympy.And(*parts)

    def _BoolOp(self, node: ast.BoolOp) -> sympy.Basic:
        values = [self._condition(value, self.build(value)) for value in node.values]
        return sympy.And(*values) if isinstance(node.op, ast.And) else sympy.Or(*values)

    def _number(self, node: ast.AST, value: sympy.Basic) -> sympy.Expr:
        if _is_condition(value):
            raise self.fail(node, "a condition is used where a number is expected")
        return value

    def _condition(self, node: ast.AST, value: sympy.Basic) -> sympy.Basic:
        if not _is_condition(value):
            raise self.fail(node, "expected a condition (a comparison) here")
        return value

    def _finite(self, node: ast.AST, value: sympy.Expr) -> sympy.Expr:
        found = _first_atom(value, lambda e: e in _NOT_FINITE or e is sympy.I)
        if found is not None and found is not sympy.I:
            raise self.fail(node, "the result is not finite")
        if found is sympy.I:
            raise self.fail(node, "the result is not a real number")
        if value.is_Number and abs(value) > MAX_MAGNITUDE:
            raise self.fail(node, "the result is too large to be a finite double")
        return value


_NODE_WORDS = {
    ast.Attribute: "attribute access", ast.Subscript: "subscripting", ast.Lambda: "a lambda",
    ast.ListComp: "a comprehension", ast.SetComp: "a comprehension",
    ast.DictComp: "a comprehension", ast.GeneratorExp: "a generator expression",
    ast.JoinedStr: "an f-string", ast.List: "a list", ast.Tuple: "a tuple", ast.Dict: "a dict",
    ast.Set: "a set", ast.IfExp: "a conditional expression (use where(cond, a, b))",
    ast.NamedExpr: "an assignment expression", ast.Await: "await", ast.Starred: "unpacking",
    ast.Slice: "a slice",
}


def _quote(text: str, limit: int = 60) -> str:
    text = " ".join(str(text).split())
    return repr(text if len(text) <= limit else text[:limit] + "...")


def describe(value: object) -> str:
    """A short description of a YAML value for error messages."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return f"the boolean {str(value).lower()}"
    if isinstance(value, (list, tuple)):
        return f"a list of {len(value)} item{'s' * (len(value) != 1)}"
    if isinstance(value, dict):
        return "a mapping"
    if isinstance(value, str):
        return f"the text {_quote(value)}"
    return f"{type(value).__name__} {value!r}"
