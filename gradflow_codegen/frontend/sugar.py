"""Model-file sugar for obstacle avoidance: the ``obstacles`` block and potential kinds.

    obstacles:
      coordinates: [x1, x2]                 # the position coordinates p
      workspace: {center: [0, 0], radius: 3.5}
      disks: [{center: [2 + 0.3*cos(t), 1], radius: 1}, ...]   # may depend on t, parameters
    potential: {navigation: {target: [-2, 1, 0], K: 5}}
    #   or {artificial: {target, K}} or {barrier: {target, weight: 0.05, range: 0.3}}

The formulas are in :mod:`.obstacles`. A plain potential expression may be combined with an
``obstacles`` block, which is then used for drawing and clearance checks. Centres, radii and
targets are expressions in time and the parameters (not the states).
"""

from __future__ import annotations

import math

import sympy

from . import schema  # the field table: the keys each mapping may hold
from .expressions import describe
from .obstacles import (BARRIER_RANGE, BARRIER_WEIGHT, Disk, Obstacles, artificial_potential,
                        auto_k, barrier_potential, navigation_function)
from .reader import Reader

_OBSTACLE_KEYS = schema.keys("obstacles")
_DISK_KEYS = schema.keys("disk")
_KINDS = schema.keys("potential_kind")
#: The largest map the generation targets were measured on (benchmarks/obstacles.py).
MAX_DISKS = schema.MAX_DISKS


def expand_potential_sugar(reader: Reader, data: dict, states: tuple[str, ...]):
    """The potential expression, the :class:`Obstacles` and the target expressions (None
    for a plain potential) of a model using the sugar."""
    obstacles = None
    if "obstacles" in data:
        obstacles = read_obstacles(reader, data["obstacles"], states)
    value = data["potential"]
    if not isinstance(value, dict):
        return reader.expression(value, ("potential",)), obstacles, None
    spec = reader.mapping(value, ("potential",), _KINDS)
    if len(spec) != 1:
        raise reader.fail(("potential",), f"expected exactly one of {sorted(_KINDS)}, got "
                                          f"{sorted(spec) or 'none'}")
    kind, body = next(iter(spec.items()))
    path = ("potential", kind)
    body = reader.mapping(body, path, schema.keys(f"{kind}_parameters"))
    reader.require(body, path, schema.required(f"{kind}_parameters"))
    if obstacles is None:
        raise reader.fail(path, f"a {kind} potential needs an 'obstacles' block")
    target = read_target(reader, body["target"], path + ("target",), len(states))
    x = [sympy.Symbol(name, real=True) for name in states]
    if kind == "barrier":
        weight = reader.positive(body.get("weight", BARRIER_WEIGHT), path + ("weight",))
        reach = reader.positive(body.get("range", BARRIER_RANGE), path + ("range",))
        return barrier_potential(obstacles, x, target, weight, reach), obstacles, target
    if kind == "navigation" and body["K"] == "auto":
        return (navigation_function(obstacles, x, target, auto_k(obstacles)), obstacles,
                target)
    K = reader.positive(body["K"], path + ("K",))
    if kind == "artificial":
        return artificial_potential(obstacles, x, target, K), obstacles, target
    if K != int(K) or K > 100:
        raise reader.fail(path + ("K",), f"the navigation function needs a whole K from 1 to "
                                         f"100, got {body['K']!r}")
    return navigation_function(obstacles, x, target, int(K)), obstacles, target


def read_target(reader: Reader, value: object, path, n: int) -> tuple[sympy.Expr, ...]:
    """x*: n expressions in time and the parameters."""
    items = reader.sequence(value, path, n, "expressions (one per state)")
    return tuple(_free_of_states(reader, item, path + (index,))
                 for index, item in enumerate(items))


def read_obstacles(reader: Reader, value: object, states: tuple[str, ...]) -> Obstacles:
    path = ("obstacles",)
    data = reader.mapping(value, path, _OBSTACLE_KEYS)
    reader.require(data, path, ("coordinates",), " (the position states, e.g. [x1, x2])")
    names = reader.sequence(data["coordinates"], path + ("coordinates",), what="state names")
    if not names:
        raise reader.fail(path + ("coordinates",), "expected at least one state name")
    coordinates = []
    for index, name in enumerate(names):
        if not isinstance(name, str) or name not in states:
            raise reader.fail(path + ("coordinates", index),
                              f"expected one of the states {list(states)}, got {describe(name)}")
        if states.index(name) in coordinates:
            raise reader.fail(path + ("coordinates", index), f"{name!r} is listed twice")
        coordinates.append(states.index(name))
    dimension = len(coordinates)
    workspace = None
    if "workspace" in data:
        workspace = _disk(reader, data["workspace"], path + ("workspace",), dimension)
    disks = reader.sequence(data.get("disks", []), path + ("disks",), what="disks")
    if len(disks) > MAX_DISKS:
        raise reader.fail(path + ("disks",), f"{len(disks)} disks; the limit is {MAX_DISKS}")
    time = next(symbol for symbol in reader.namespace.values()
                if isinstance(symbol, sympy.Symbol) and symbol.name == reader.time_name)
    return Obstacles(tuple(coordinates), workspace,
                     tuple(_disk(reader, disk, path + ("disks", index), dimension)
                           for index, disk in enumerate(disks)),
                     time, tuple((sympy.Symbol(name, real=True), value)
                                 for name, value in reader.parameter_defaults))


def _disk(reader: Reader, value: object, path, dimension: int) -> Disk:
    data = reader.mapping(value, path, _DISK_KEYS)
    reader.require(data, path, sorted(_DISK_KEYS))
    center = reader.sequence(data["center"], path + ("center",), dimension,
                             "expressions (one per coordinate)")
    return Disk(tuple(_free_of_states(reader, item, path + ("center", index))
                      for index, item in enumerate(center)),
                _free_of_states(reader, data["radius"], path + ("radius",)), tuple(path))


def _free_of_states(reader: Reader, value: object, path) -> sympy.Expr:
    expr = reader.expression(value, path)
    states = sorted(symbol.name for symbol in expr.free_symbols
                    if symbol.name in reader.state_names)
    if states:
        raise reader.fail(path, f"may depend on time and the parameters, not on the states "
                                f"({', '.join(states)})")
    return expr


def check_start(reader: Reader, obstacles: Obstacles, target: tuple[float, ...] | None, x0,
                t0: float) -> list[str]:
    """Refuses radii that are not positive and an x0 inside an obstacle at t0; returns a
    warning per obstacle that holds the target or touches x0 there."""
    centres, radii = obstacles.geometry(t0)
    labelled = ([obstacles.workspace] if obstacles.workspace is not None else []) \
        + list(obstacles.disks)
    for disk, radius in zip(labelled, radii[0]):
        if not radius > 0:
            raise reader.fail(disk.path + ("radius",),
                              f"the radius is {radius:.6g} at t0 = {t0:g}; expected positive")
    warnings = []
    points = [("x0", x0, True)]
    if target is not None:
        points.append(("the target", target, False))
    for what, point, refuse in points:
        position = [point[index] for index in obstacles.coordinates]
        distances = obstacles.distances([position], t0)[0]
        columns = range(len(distances)) if obstacles.workspace is not None \
            else range(1, len(distances))
        for column in columns:
            disk = labelled[column - (obstacles.workspace is None)]
            where = "outside the workspace" if column == 0 and obstacles.workspace \
                else "inside the obstacle"
            if distances[column] <= 0 and refuse:
                raise reader.fail(("simulation", "x0"),
                                  f"x0 is {where} {disk.label} at t0 (signed distance "
                                  f"{distances[column]:.4g})")
            if distances[column] <= 0 or (refuse and distances[column] < 0.05):
                state = where if distances[column] <= 0 else "within 0.05 of the boundary of"
                warnings.append(reader.doc.error(
                    disk.path, f"{what} is {state} {disk.label} at t0 (signed distance "
                                 f"{distances[column]:.4g})").render())
    return warnings


def values_at_start(reader: Reader, expressions, path, t0: float) -> tuple[float, ...]:
    """Expressions in time and the parameters at t0 with the default parameters, each a
    finite number (or an error at its field)."""
    substitution = {sympy.Symbol(reader.time_name, real=True): sympy.Float(t0),
                    **{sympy.Symbol(name, real=True): sympy.Float(value)
                       for name, value in reader.parameter_defaults}}
    values = []
    for index, expr in enumerate(expressions):
        value = complex(expr.xreplace(substitution).evalf())
        if value.imag != 0 or not math.isfinite(value.real):
            raise reader.fail(path + (index,), f"is {value} at t0 = {t0:g}; expected a finite "
                                               "real number")
        values.append(value.real)
    return tuple(values)
