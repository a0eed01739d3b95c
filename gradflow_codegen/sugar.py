"""Model-file sugar for obstacle avoidance: the ``obstacles`` block and potential kinds.

    obstacles:
      coordinates: [x1, x2]                 # the position coordinates p
      workspace: {center: [0, 0], radius: 3.5}
      disks: [{center: [2, 1], radius: 1}, ...]
    potential: {navigation: {target: [-2, 1, 0], K: 5}}    # or {artificial: {target, K}}

The formulas are in :mod:`.obstacles`. A plain potential expression may be combined with an
``obstacles`` block, which is then used for drawing and clearance checks.
"""

from __future__ import annotations

import sympy

from . import schema  # the field table: the keys each mapping may hold
from .expressions import describe
from .obstacles import Disk, Obstacles, artificial_potential, navigation_function
from .reader import Reader

_OBSTACLE_KEYS = schema.keys("obstacles")
_DISK_KEYS = schema.keys("disk")
_KINDS = schema.keys("potential_kind")
_KIND_KEYS = schema.keys("potential_parameters")
MAX_DISKS = 200


def expand_potential_sugar(reader: Reader, data: dict, states: tuple[str, ...]):
    """The potential expression, the :class:`Obstacles` and the target (None for a plain
    potential) of a model using the sugar."""
    obstacles = None
    if "obstacles" in data:
        obstacles = read_obstacles(reader, data["obstacles"], states)
    value = data["potential"]
    if not isinstance(value, dict):
        return reader.expression(value, ("potential",)), obstacles, None
    spec = reader.mapping(value, ("potential",), _KINDS)
    if len(spec) != 1:
        raise reader.fail(("potential",), "expected exactly one of 'navigation' or "
                                          f"'artificial', got {sorted(spec) or 'none'}")
    kind, body = next(iter(spec.items()))
    path = ("potential", kind)
    body = reader.mapping(body, path, _KIND_KEYS)
    reader.require(body, path, ("target", "K"))
    if obstacles is None:
        raise reader.fail(path, f"a {kind} potential needs an 'obstacles' block")
    target = [reader.constant(item, path + ("target", index)) for index, item in
              enumerate(reader.sequence(body["target"], path + ("target",), len(states),
                                        "numbers (one per state)"))]
    K = reader.positive(body["K"], path + ("K",))
    x = [sympy.Symbol(name, real=True) for name in states]
    if kind == "artificial":
        return artificial_potential(obstacles, x, target, K), obstacles, tuple(target)
    if K != int(K):
        raise reader.fail(path + ("K",), f"the navigation function needs a whole K, got "
                                         f"{body['K']!r}")
    return navigation_function(obstacles, x, target, int(K)), obstacles, tuple(target)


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
    return Obstacles(tuple(coordinates), workspace,
                     tuple(_disk(reader, disk, path + ("disks", index), dimension)
                           for index, disk in enumerate(disks)))


def _disk(reader: Reader, value: object, path, dimension: int) -> Disk:
    data = reader.mapping(value, path, _DISK_KEYS)
    reader.require(data, path, sorted(_DISK_KEYS))
    center = reader.sequence(data["center"], path + ("center",), dimension,
                             "numbers (one per coordinate)")
    return Disk(tuple(reader.constant(item, path + ("center", index))
                      for index, item in enumerate(center)),
                reader.positive(data["radius"], path + ("radius",)))
