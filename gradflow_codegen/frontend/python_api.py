"""Models from Python: from text, from a mapping, from sympy objects (``compile_model`` in
:mod:`.pipeline` generates and imports them in one call).

Every way in ends in the same :func:`~.model.build_model` over a :class:`~.yamlsafe.Document`,
so the validation, the limits and the messages are those of model files (the "file" of a
message is the name given here). Sympy expressions are printed into the model language by a
restricted printer and parsed back by the tool's own parser: nothing on this path calls
``sympify`` on a string, and a model from sympy objects normalizes to exactly the document
its YAML equivalent would give (so hashing, caching and the generated files are the same).
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import sympy
from sympy.printing.str import StrPrinter

from ..errors import ModelError
from .expressions import MAX_CHARS, MAX_DEPTH, describe
from .model import Model, build_model
from .yamlsafe import (MAX_FILE_BYTES, MAX_INTEGER_BITS, MAX_NESTING, MAX_VALUES, Document,
                       parse_document)


def load_model_text(text: str, name: str = "<string>") -> Model:
    """A model from YAML text, checked as a model file is.

    Parameters
    ----------
    text : str
        The model file's text (at most ``MAX_FILE_BYTES``).
    name : str
        What messages call the text, in place of a file name.

    Returns
    -------
    Model

    Raises
    ------
    ModelError
        Naming the field (and the line) that is wrong, as for a file.

    Examples
    --------
    >>> model = load_model_text('''
    ... name: doc_unicycle
    ... states: [x1, x2, x3]
    ... vector_fields: {f1: [cos(x3), sin(x3), 0], f2: [0, 0, 1]}
    ... potential: (x1 - 1)**2 + (x2 + 1)**2 + x3**2
    ... ''')
    >>> model.n, model.m, model.plant.controls
    (3, 2, ('f1', 'f2'))
    >>> load_model_text("name: bad\\nstates: [x]\\nvector_fields: {u: [1]}\\n"
    ...                 "potential: x.real")
    Traceback (most recent call last):
    ...
    gradflow_codegen.errors.ExpressionError: <string>:4: potential: attribute access is not ...
    """
    if not isinstance(text, str):
        raise ModelError(f"expected the model's YAML text, got {describe(text)}", file=name)
    if len(text.encode("utf-8", "surrogatepass")) > MAX_FILE_BYTES:
        raise ModelError(f"the text is larger than {MAX_FILE_BYTES} bytes", file=name)
    return build_model(parse_document(text, name))


def model_from_dict(mapping: Mapping, name: str = "<dict>") -> Model:
    """A model from a mapping shaped like a model file (strings, numbers, lists, mappings).

    Parameters
    ----------
    mapping : Mapping
        The model file's content as Python values (keys strings, values plain).
    name : str
        What messages call the mapping.

    Returns
    -------
    Model

    Raises
    ------
    ModelError
        Naming the field that is wrong (or a value that is not plain, too deep or too many).

    Examples
    --------
    >>> model = model_from_dict({"name": "doc_integrator", "states": ["x1", "x2", "x3"],
    ...                          "vector_fields": {"f1": [1, 0, "-x2/2"], "f2": [0, 1, "x1/2"]},
    ...                          "potential": "x1**2 + x2**2 + x3**2"})
    >>> model.plant.states
    ('x1', 'x2', 'x3')
    """
    return build_model(Document(file=name, data=_plain(mapping, (), name, [0])))


def _plain(value, path: tuple, name: str, count: list) -> object:
    """The mapping as YAML would give it, checked: string keys, plain values, bounded."""
    from .yamlsafe import render_path

    count[0] += 1
    if count[0] > MAX_VALUES or len(path) > MAX_NESTING:
        raise ModelError(f"the mapping has more than {MAX_VALUES} values or is nested deeper "
                         f"than {MAX_NESTING} levels", file=name, field=render_path(path) or None)
    if isinstance(value, Mapping):
        result = {}
        for key, item in value.items():
            if not isinstance(key, str):
                raise ModelError(f"keys must be strings, got {describe(key)}", file=name,
                                 field=render_path(path) or None)
            result[key] = _plain(item, path + (key,), name, count)
        return result
    if isinstance(value, (list, tuple)):
        return [_plain(item, path + (index,), name, count) for index, item in enumerate(value)]
    if isinstance(value, int) and not isinstance(value, bool):
        _check_integer(value, render_path(path) or None, name)
        return value
    if value is None or isinstance(value, (str, bool)):
        return value
    if isinstance(value, float):
        return value
    raise ModelError(f"expected text, a number, a list or a mapping, got {describe(value)} "
                     "(use gradflow_codegen.model_from_sympy(...) for sympy objects)", file=name,
                     field=render_path(path) or None)


class _LanguagePrinter(StrPrinter):
    """sympy -> the model language's text (what :func:`.expressions.parse_expression` reads)."""

    def _print_Min(self, expr):
        return "min(" + ", ".join(self._print(arg) for arg in expr.args) + ")"

    def _print_Max(self, expr):
        return "max(" + ", ".join(self._print(arg) for arg in expr.args) + ")"

    def _print_Piecewise(self, expr):
        *pieces, (last, condition) = expr.args
        if condition != sympy.true:
            raise ValueError("a Piecewise needs a last piece for 'otherwise' (condition True)")
        text = self._print(last)
        for value, condition in reversed(pieces):
            text = f"where({self._print(condition)}, {self._print(value)}, {text})"
        return text

    def _print_And(self, expr):
        return " and ".join(f"({self._print(arg)})" for arg in expr.args)

    def _print_Or(self, expr):
        return " or ".join(f"({self._print(arg)})" for arg in expr.args)

    def _print_Not(self, expr):
        return f"not ({self._print(expr.args[0])})"

    def _print_Float(self, expr):
        return repr(float(expr))


def _text(expr, field: str, name: str) -> object:
    """One expression as model-language text (numbers stay numbers)."""
    if isinstance(expr, bool):
        raise ModelError(f"expected an expression, got {describe(expr)}", file=name, field=field)
    if isinstance(expr, (int, float)):
        if isinstance(expr, float) and not math.isfinite(expr):
            raise ModelError(f"expected a finite number, got {expr!r}", file=name, field=field)
        if isinstance(expr, int):
            _check_integer(expr, field, name)
        return expr
    if isinstance(expr, str):
        return expr  # text is parsed by the tool's own parser, like a file's
    if isinstance(expr, sympy.MatrixBase):
        raise ModelError(f"expected one expression, got a {expr.shape[0]} x {expr.shape[1]} "
                         "Matrix", file=name, field=field)
    if not isinstance(expr, sympy.Basic):
        raise ModelError(f"expected a sympy expression, got {describe(expr)}", file=name,
                         field=field)
    _check_leaves(expr, field, name)
    if expr.is_Integer:
        return int(expr)  # as YAML would give a whole number
    if expr.is_Float and math.isfinite(float(expr)):
        return float(expr)
    if expr.has(sympy.I) or expr.has(sympy.zoo, sympy.oo, -sympy.oo, sympy.nan):
        raise ModelError("the expression has a non-real or infinite constant "
                         f"({sympy.sstr(expr)[:80]})", file=name, field=field)
    try:
        return _LanguagePrinter().doprint(expr)
    except ValueError as error:
        raise ModelError(str(error), file=name, field=field) from None


def _check_integer(value: int, field, name: str) -> None:
    """A whole number no longer than a model file may write (Python's int has no bound)."""
    if abs(value).bit_length() > MAX_INTEGER_BITS:
        raise ModelError(f"a number has more than {MAX_INTEGER_BITS * 3 // 10} digits",
                         file=name, field=field)


def _check_leaves(expr: sympy.Basic, field: str, name: str) -> None:
    """Walk the expression without recursion: no deeper than the language allows, no number
    longer than a model file may write, no Symbol whose name would read back as text, and
    no more distinct subexpressions than the text limit has characters (each prints as one
    at least: refused before any printing)."""
    stack, seen = [(expr, 1)], set()
    while stack:
        node, depth = stack.pop()
        if node in seen:  # a shared subexpression is checked once (a DAG stays linear)
            continue
        seen.add(node)
        if len(seen) > MAX_CHARS:
            raise ModelError(f"the expression has more than {MAX_CHARS} subexpressions; the "
                             f"text limit is {MAX_CHARS} characters", file=name, field=field)
        if depth > MAX_DEPTH:
            raise ModelError(f"the expression is nested deeper than {MAX_DEPTH} levels",
                             file=name, field=field)
        if isinstance(node, sympy.Rational) and max(abs(node.p).bit_length(),
                                                    node.q.bit_length()) > MAX_INTEGER_BITS:
            raise ModelError(f"a number has more than {MAX_INTEGER_BITS * 3 // 10} digits",
                             file=name, field=field)
        if isinstance(node, sympy.Symbol) and not node.name.isidentifier():
            raise ModelError(f"the Symbol name {node.name!r} is not a name (letters, digits "
                             "and underscores): it would be read as model text", file=name,
                             field=field)
        stack.extend((arg, depth + 1) for arg in node.args)


def _name(item, field: str, name: str) -> str:
    if isinstance(item, sympy.Symbol):
        return item.name
    if isinstance(item, str):
        return item
    raise ModelError(f"expected a sympy Symbol or a name, got {describe(item)}", file=name,
                     field=field)


def model_from_sympy(name: str, states, fields: Mapping, potential, *, parameters: Mapping | None = None,
          time=None, description: str = "", basis: Mapping | None = None,
          controller: Mapping | None = None, simulation: Mapping | None = None,
          obstacles: Mapping | None = None, angles=None, target=None,
          plot: Mapping | None = None) -> Model:
    """A model from sympy objects.

    Parameters
    ----------
    name : str
        The model's name (it names the package).
    states : list of sympy.Symbol
    fields : mapping of str to Matrix (n x 1) or list of n expressions
        Control name -> its vector field.
    potential : sympy.Expr
    parameters : mapping of Symbol or str to number, optional
        Run-time inputs with their default values.
    time, description, basis, controller, simulation, obstacles, angles, target, plot
        As in a model file.

    Returns
    -------
    Model

    Raises
    ------
    ModelError
        Undeclared symbols, non-real constants, functions outside the model language and
        wrong shapes, naming the field as for a file.

    Examples
    --------
    >>> import sympy
    >>> x1, x2, x3 = sympy.symbols("x1 x2 x3", real=True)
    >>> model = model_from_sympy("doc_sympy", [x1, x2, x3],
    ...                          {"v": [sympy.cos(x3), sympy.sin(x3), 0], "omega": [0, 0, 1]},
    ...                          (x1 - 1)**2 + x2**2 + x3**2)
    >>> model.plant.controls
    ('v', 'omega')
    """
    label = f"<model {name}>"
    if not isinstance(states, (list, tuple)):
        raise ModelError(f"expected a list of state Symbols, got {describe(states)}",
                         file=label, field="states")
    names = [_name(item, f"states[{k}]", label) for k, item in enumerate(states)]
    data: dict = {"name": name}
    if description:
        data["description"] = description
    data["states"] = names
    if time is not None:
        data["time"] = _name(time, "time", label)
    if parameters:
        data["parameters"] = {_name(key, "parameters", label):
                              _text(value, f"parameters.{_name(key, 'parameters', label)}",
                                    label) for key, value in parameters.items()}
    if not isinstance(fields, Mapping):
        raise ModelError(f"expected a mapping of control names to fields, got "
                         f"{describe(fields)}", file=label, field="vector_fields")
    data["vector_fields"] = {}
    for control, column in fields.items():
        field = f"vector_fields.{control}"
        if isinstance(column, sympy.MatrixBase):
            if column.shape not in ((len(names), 1), (1, len(names))):
                raise ModelError(f"expected a {len(names)} x 1 Matrix, got {column.shape[0]} "
                                 f"x {column.shape[1]}", file=label, field=field)
            column = list(column)
        if not isinstance(column, (list, tuple)):
            raise ModelError(f"expected a Matrix or a list of {len(names)} expressions, got "
                             f"{describe(column)}", file=label, field=field)
        data["vector_fields"][_name(control, "vector_fields", label)] = [
            _text(entry, f"{field}[{k}]", label) for k, entry in enumerate(column)]
    data["potential"] = potential if isinstance(potential, Mapping) \
        else _text(potential, "potential", label)
    for key, value in (("basis", basis), ("obstacles", obstacles), ("plot", plot)):
        if value is not None:
            data[key] = value
    if controller is not None:
        data["controller"] = {key: (_convert_list(value, f"controller.{key}", label)
                                    if key == "feedforward" else value)
                              for key, value in controller.items()}
    if simulation is not None:
        data["simulation"] = simulation
    if angles is not None:
        data["angles"] = [_name(item, f"angles[{k}]", label) for k, item in enumerate(angles)]
    if target is not None:
        data["target"] = _convert_list(target, "target", label)
    return model_from_dict(data, label)


def _convert_list(values, field: str, name: str):
    if not isinstance(values, (list, tuple, sympy.MatrixBase)):
        return values
    return [_text(value, f"{field}[{k}]", name) for k, value in enumerate(list(values))]
