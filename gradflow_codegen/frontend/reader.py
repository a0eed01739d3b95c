"""Checked reading of a model document's fields, shared by the model and the sugar readers.

A :class:`Reader` wraps a :class:`~.yamlsafe.Document` and the namespace of names declared
so far; each method returns a value of the expected kind or raises a :class:`ModelError`
located at the field (``model.yaml:12: vector_fields.f1[2]: ...``).
"""

from __future__ import annotations

import difflib
import keyword
import math

import sympy

from ..errors import ExpressionError, ModelError
from .expressions import describe, parse_expression
from .yamlsafe import Document, FieldPath


class Reader:
    """The generic field checks over one document."""

    def __init__(self, document: Document) -> None:
        self.doc = document
        self.namespace: dict[str, sympy.Expr] = {}

    def fail(self, path: FieldPath, message: str) -> ModelError:
        """An error (to be raised by the caller) at ``path``."""
        return self.doc.error(path, message)

    def mapping(self, value: object, path: FieldPath, allowed: set[str]) -> dict:
        if not isinstance(value, dict):
            raise self.fail(path, f"expected a mapping, got {describe(value)}")
        unknown = [key for key in value if key not in allowed]
        if unknown:
            close = difflib.get_close_matches(str(unknown[0]), sorted(allowed), n=1, cutoff=0.7)
            hint = f"did you mean {close[0]!r}? " if close else ""
            raise self.fail(path + (unknown[0],), f"unknown key {unknown[0]!r} ({hint}"
                                                  f"allowed: {', '.join(sorted(allowed))})")
        return value

    def require(self, data: dict, path: FieldPath, keys, hint: str = "") -> None:
        for key in keys:
            if key not in data:
                raise self.fail(path, f"missing key {key!r}{hint}")

    def sequence(self, value: object, path: FieldPath, length: int | None = None,
                 what: str = "items") -> list:
        if not isinstance(value, list):
            raise self.fail(path, f"expected a list of {what}, got {describe(value)}")
        if length is not None and len(value) != length:
            raise self.fail(path, f"expected {length} {what}, got {len(value)}")
        return value

    def identifier(self, value: object, path: FieldPath, what: str = "name") -> str:
        if not isinstance(value, str):
            raise self.fail(path, f"expected a {what} (an identifier), got {describe(value)}")
        if not value.isidentifier() or not value.isascii():
            raise self.fail(path, f"{value!r} is not a valid {what}: use letters, digits and "
                                  "_, not starting with a digit")
        if keyword.iskeyword(value) or keyword.issoftkeyword(value):
            raise self.fail(path, f"{value!r} is a Python keyword and cannot be a {what}")
        if value.startswith("_"):
            raise self.fail(path, f"{value!r}: names starting with '_' are reserved")
        return value

    def constant(self, value: object, path: FieldPath, what: str = "a number") -> float:
        """A number or a constant expression (``pi/2``), as a finite float."""
        if isinstance(value, bool) or value is None or not isinstance(value, (int, float, str)):
            raise self.fail(path, f"expected {what}, got {describe(value)}")
        try:
            expr = parse_expression(value, {})
        except ExpressionError as error:
            raise self.fail(path, error.message) from None
        number = complex(expr.evalf())
        if number.imag != 0 or not math.isfinite(number.real):
            raise self.fail(path, f"expected {what}, got {value!r} = {expr.evalf(6)}")
        return number.real

    def positive(self, value: object, path: FieldPath) -> float:
        number = self.constant(value, path, "a positive number")
        if number <= 0:
            raise self.fail(path, f"expected a positive number, got {value!r}")
        return number

    def expression(self, value: object, path: FieldPath) -> sympy.Expr:
        """An expression over the names declared so far."""
        try:
            return parse_expression(value, self.namespace)
        except ExpressionError as error:
            raise self.doc.error(path, error.message, ExpressionError) from None
