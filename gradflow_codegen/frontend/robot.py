"""What a real robot adds to a model file: bounds on the controls and their rates, actuators
that mix the controls (a differential drive's wheels), a hold at the target, smoothing, and
units (docs/method.md, rate limits and actuators).

Read by the model's builder; every error names the field.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy

from ..errors import ExpressionError
from ..runtime.constants import MIN_LIMIT, SAMPLING
from . import schema
from .expressions import describe, parse_expression
from .reader import Reader
from .yamlsafe import FieldPath

_ACTUATOR_KEYS = schema.keys("actuator")
_UNITS_KEYS = schema.keys("units")
#: The longest unit text (it goes into axis labels and report lines).
MAX_UNIT_LENGTH = 32
#: Characters a unit may not hold: matplotlib reads $...$ (and \ within it) as mathtext.
UNIT_MARKUP = ("$", "\\")
#: The most actuators a model may declare.
MAX_ACTUATORS = 64


@dataclass(frozen=True)
class Actuator:
    """y = sum_k coefficients[k] u_k, with |y| <= limit and |dy/dt| <= rate_limit (inf: none).
    The coefficients are constants or expressions of the parameters."""

    name: str
    coefficients: tuple[sympy.Expr, ...]
    limit: float
    rate_limit: float


@dataclass(frozen=True)
class RobotSettings:
    """The controller's bounds and behaviour at the target, as the model file declares them."""

    limits: tuple[tuple[str, float], ...] = ()       # (control, U)
    rate_limits: tuple[tuple[str, float], ...] = ()  # (control, A)
    hold: float | None = None                        # distance to the target, or None
    smooth: bool | None = None                       # None: on exactly when rates are bounded
    sampling: str = "fixed"                          # fixed or adaptive
    max_epsilon: float | None = None                 # adaptive's longest interval (None: 64 eps)
    actuators: tuple[Actuator, ...] = ()
    units: tuple[tuple, tuple] = ((), ())            # ((state, unit), ...), ((control, unit), ...)

    @property
    def bounds(self) -> tuple[dict, dict]:
        """(limits, rate limits) by control and actuator name, only the finite ones: the
        defaults every run and controller starts from (the package's LIMITS, RATE_LIMITS)."""
        limits = {**dict(self.limits), **{a.name: a.limit for a in self.actuators
                                          if a.limit != float("inf")}}
        rates = {**dict(self.rate_limits), **{a.name: a.rate_limit for a in self.actuators
                                              if a.rate_limit != float("inf")}}
        return limits, rates

    @property
    def smoothing(self) -> bool:
        """Whether intervals are warped by default: as declared, else when any rate is bounded."""
        if self.smooth is not None:
            return self.smooth
        return bool(self.rate_limits) or any(actuator.rate_limit != float("inf")
                                             for actuator in self.actuators)


def read_bounds(reader: Reader, value: object, path: FieldPath, names: tuple[str, ...],
                what: str) -> tuple[tuple[str, float], ...]:
    """A mapping of control names to positive bounds (limits or rate limits)."""
    if not isinstance(value, dict):
        raise reader.fail(path, f"expected a mapping of control names to positive {what}, "
                                f"got {describe(value)}")
    bounds = ()
    for control, bound in value.items():
        if not isinstance(control, str) or control not in names:
            raise reader.fail(path + (str(control),), f"expected one of the controls "
                                                      f"{list(names)}, got {describe(control)}")
        bounds += ((control, limit_value(reader, bound, path + (control,))),)
    return bounds


def limit_value(reader: Reader, value: object, path: FieldPath) -> float:
    number = reader.positive(value, path)
    if number < MIN_LIMIT:
        raise reader.fail(path, f"a limit must be at least {MIN_LIMIT:g}, got {number:g}")
    return number


def read_hold(reader: Reader, value: object, has_target: bool) -> float:
    path = ("controller", "hold")
    if not has_target:
        raise reader.fail(path, "a hold needs the point to hold at: declare target (or a "
                                "potential kind with one)")
    return reader.positive(value, path)


def read_smooth(reader: Reader, value: object) -> bool:
    if not isinstance(value, bool):
        raise reader.fail(("controller", "smooth"), f"expected true or false, got "
                                                    f"{describe(value)}")
    return value


def read_sampling(reader: Reader, value: object, epsilon: float) -> tuple[str, float | None]:
    """controller.sampling: fixed, adaptive, or {mode: adaptive, max_epsilon: seconds}
    (max_epsilon at least controller.epsilon: adaptive sampling only lengthens intervals)."""
    path = ("controller", "sampling")
    longest = None
    if isinstance(value, dict):
        data = reader.mapping(value, path, {"mode", "max_epsilon"})
        reader.require(data, path, ("mode",), " (fixed or adaptive)")
        if "max_epsilon" in data:
            where = path + ("max_epsilon",)
            longest = reader.positive(data["max_epsilon"], where)
            if longest < epsilon:
                raise reader.fail(where, f"adaptive sampling only lengthens intervals: "
                                         f"max_epsilon must be at least controller.epsilon = "
                                         f"{epsilon:g}, got {longest:g}")
        path, value = path + ("mode",), data["mode"]
    if value not in SAMPLING:
        raise reader.fail(path, f"expected one of {list(SAMPLING)}, got {describe(value)}")
    if longest is not None and value != "adaptive":
        raise reader.fail(("controller", "sampling", "max_epsilon"),
                          "max_epsilon is adaptive sampling's: give mode: adaptive")
    return value, longest


def read_actuators(reader: Reader, value: object, controls: tuple[str, ...],
                   states: tuple[str, ...], time: str) -> tuple[Actuator, ...]:
    """The actuators block: name -> {value: linear in the controls, limit, rate_limit}."""
    path = ("actuators",)
    if not isinstance(value, dict) or not value:
        raise reader.fail(path, f"expected a mapping of actuator names to {{value, limit, "
                                f"rate_limit}}, got {describe(value)}")
    if len(value) > MAX_ACTUATORS:
        raise reader.fail(path, f"{len(value)} actuators; the limit is {MAX_ACTUATORS}")
    clashes = sorted(set(controls) & (set(reader.namespace) | {time}))
    if clashes:
        raise reader.fail(path, f"the control {clashes[0]!r} is also a declared name (state, "
                                "time, parameter or definition), so an actuator's value "
                                "cannot tell them apart: rename one")
    symbols = {name: sympy.Symbol(name, real=True) for name in controls}
    namespace = {**reader.namespace, **symbols}
    actuators = []
    for name, entry in value.items():
        where = path + (str(name),)
        reader.identifier(name, where, "actuator name")
        if name in controls:
            raise reader.fail(where, f"{name!r} is a control: bound it in controller.limits")
        data = reader.mapping(entry, where, _ACTUATOR_KEYS)
        reader.require(data, where, ("value",), " (linear in the controls)")
        try:
            expression = parse_expression(data["value"], namespace)
        except ExpressionError as error:
            raise reader.doc.error(where + ("value",), error.message, ExpressionError) from None
        coefficients = _linear_coefficients(reader, expression, where + ("value",),
                                            [symbols[c] for c in controls], states, time)
        limit = limit_value(reader, data["limit"], where + ("limit",)) \
            if "limit" in data else float("inf")
        rate = limit_value(reader, data["rate_limit"], where + ("rate_limit",)) \
            if "rate_limit" in data else float("inf")
        actuators.append(Actuator(name, coefficients, limit, rate))
    return tuple(actuators)


def _linear_coefficients(reader: Reader, expression: sympy.Expr, path: FieldPath,
                         controls: list, states: tuple[str, ...], time: str):
    """The coefficient of each control in a value that must be linear in them, with
    coefficients free of the states and time (constants or parameters), and no offset."""
    coefficients = tuple(sympy.expand(sympy.diff(expression, u)) for u in controls)
    banned = set(states) | {time} | {u.name for u in controls}
    for u, coefficient in zip(controls, coefficients):
        used = sorted(symbol.name for symbol in coefficient.free_symbols if symbol.name in banned)
        if used:
            raise reader.fail(path, f"an actuator's value must be linear in the controls with "
                                    f"coefficients that are constants or parameters; the "
                                    f"coefficient of {u.name} uses {used}")
    offset = sympy.simplify(expression.subs({u: 0 for u in controls}))
    if offset != 0:
        raise reader.fail(path, f"an actuator's value must be linear in the controls (zero "
                                f"when every control is zero); it has the offset {offset}")
    return coefficients


def read_units(reader: Reader, value: object, states: tuple[str, ...],
               controls: tuple[str, ...]) -> tuple[tuple, tuple]:
    """units: {states: {name: text}, controls: {name: text}}, each optional (controls may
    name the actuators too)."""
    data = reader.mapping(value, ("units",), _UNITS_KEYS)
    result = []
    for key, names in (("states", states), ("controls", controls)):
        part = data.get(key, {})
        where = ("units", key)
        if not isinstance(part, dict):
            raise reader.fail(where, f"expected a mapping of {key} to unit texts, got "
                                     f"{describe(part)}")
        units = {}
        for name, unit in part.items():
            if not isinstance(name, str) or name not in names:
                raise reader.fail(where + (str(name),), f"expected one of the {key} "
                                                        f"{list(names)}, got {describe(name)}")
            if not isinstance(unit, str) or not unit.isprintable() or \
                    len(unit) > MAX_UNIT_LENGTH:
                raise reader.fail(where + (name,), f"expected a unit as printable text of at "
                                                   f"most {MAX_UNIT_LENGTH} characters, got "
                                                   f"{describe(unit)}")
            if set(unit) & set(UNIT_MARKUP):  # the figures' labels would parse it as TeX
                raise reader.fail(where + (name,), f"a unit is plain text (m/s, rad/s^2); "
                                                   f"{' '.join(UNIT_MARKUP)} are not allowed, "
                                                   f"got {describe(unit)}")
            units[name] = unit
        result.append(tuple(units.items()))
    return result[0], result[1]
