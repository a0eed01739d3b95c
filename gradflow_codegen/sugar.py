"""Model-file sugar for obstacle avoidance (paper section 3.5, DESIGN.md section 1).

    obstacles:
      coordinates: [x1, x2]                 # the position coordinates p
      workspace: {center: [0, 0], radius: 3.5}
      disks: [{center: [2, 1], radius: 1}, ...]
    potential: {navigation: {target: [-2, 1, 0], K: 5}}    # or {artificial: {target, K}}

phi_0 = r_0^2 - |p - c_0|^2 (inside of the workspace), phi_i = |p - c_i|^2 - r_i^2,
phi = prod phi_i. Navigation function: P = |x - x*|^2 / (|x - x*|^(2K) + phi)^(1/K);
artificial potential: P = |x - x*|^2 (1 + K / phi). A plain potential expression may be
combined with an ``obstacles`` block, which is then used for drawing and clearance checks.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import sympy

from .expressions import describe

if TYPE_CHECKING:  # pragma: no cover - import for type hints only
    from .model import _Builder

_OBSTACLE_KEYS = {"coordinates", "workspace", "disks"}
_DISK_KEYS = {"center", "radius"}
_KINDS = {"navigation", "artificial"}
MAX_DISKS = 200


@dataclass(frozen=True)
class Disk:
    center: tuple[float, ...]
    radius: float


@dataclass(frozen=True)
class Obstacles:
    """Disk obstacles in the plane of ``coordinates`` (indices into the states)."""

    coordinates: tuple[int, ...]
    workspace: Disk | None
    disks: tuple[Disk, ...]

    def clearances(self, positions):
        """phi_i at each row of ``positions`` (array (N, len(coordinates))): array (N, 1 + len(disks)).

        Column 0 is the workspace (infinite when there is none); positive means free space.
        """
        import numpy as np

        positions = np.asarray(positions, dtype=float)
        columns = []
        if self.workspace is not None:
            offset = positions - np.asarray(self.workspace.center)
            columns.append(self.workspace.radius ** 2 - np.sum(offset ** 2, axis=1))
        else:
            columns.append(np.full(len(positions), np.inf))
        for disk in self.disks:
            offset = positions - np.asarray(disk.center)
            columns.append(np.sum(offset ** 2, axis=1) - disk.radius ** 2)
        return np.stack(columns, axis=1)


def expand_potential_sugar(builder: "_Builder", data: dict, states: tuple[str, ...]):
    """The potential expression and the :class:`Obstacles` of a model using the sugar."""
    obstacles = None
    if "obstacles" in data:
        obstacles = _obstacles(builder, data["obstacles"], states)
    value = data["potential"]
    if not isinstance(value, dict):
        return builder.expression(value, ("potential",)), obstacles
    spec = builder.mapping(value, ("potential",), _KINDS)
    if len(spec) != 1:
        raise builder.fail(("potential",), "expected exactly one of 'navigation' or "
                                           f"'artificial', got {sorted(spec) or 'none'}")
    kind, body = next(iter(spec.items()))
    path = ("potential", kind)
    body = builder.mapping(body, path, {"target", "K"})
    for key in ("target", "K"):
        if key not in body:
            raise builder.fail(path, f"missing key {key!r}")
    if obstacles is None:
        raise builder.fail(path, f"a {kind} potential needs an 'obstacles' block")
    target = [builder.constant(item, path + ("target", index)) for index, item in
              enumerate(builder.sequence(body["target"], path + ("target",), len(states),
                                         "numbers (one per state)"))]
    K = builder.positive(body["K"], path + ("K",))
    x = [sympy.Symbol(name, real=True) for name in states]
    distance2 = sum((xi - sympy.nsimplify(ti)) ** 2 for xi, ti in zip(x, target))
    phi = _phi(obstacles, x)
    if kind == "navigation":
        if K != int(K):
            raise builder.fail(path + ("K",), f"the navigation function needs a whole K, "
                                              f"got {body['K']!r}")
        K = int(K)
        potential = distance2 / (distance2 ** K + phi) ** sympy.Rational(1, K)
    else:
        potential = distance2 * (1 + sympy.nsimplify(K) / phi)
    return potential, obstacles


def _phi(obstacles: Obstacles, x: list[sympy.Symbol]) -> sympy.Expr:
    p = [x[index] for index in obstacles.coordinates]

    def squared(center):
        return sum((pi - sympy.nsimplify(ci)) ** 2 for pi, ci in zip(p, center))

    phi = sympy.Integer(1)
    if obstacles.workspace is not None:
        phi *= sympy.nsimplify(obstacles.workspace.radius) ** 2 - squared(obstacles.workspace.center)
    for disk in obstacles.disks:
        phi *= squared(disk.center) - sympy.nsimplify(disk.radius) ** 2
    return phi


def _obstacles(builder: "_Builder", value: object, states: tuple[str, ...]) -> Obstacles:
    path = ("obstacles",)
    data = builder.mapping(value, path, _OBSTACLE_KEYS)
    if "coordinates" not in data:
        raise builder.fail(path, "missing key 'coordinates' (the position states, e.g. [x1, x2])")
    names = builder.sequence(data["coordinates"], path + ("coordinates",), what="state names")
    if not names:
        raise builder.fail(path + ("coordinates",), "expected at least one state name")
    coordinates = []
    for index, name in enumerate(names):
        if not isinstance(name, str) or name not in states:
            raise builder.fail(path + ("coordinates", index),
                               f"expected one of the states {list(states)}, got {describe(name)}")
        if states.index(name) in coordinates:
            raise builder.fail(path + ("coordinates", index), f"{name!r} is listed twice")
        coordinates.append(states.index(name))
    dimension = len(coordinates)
    workspace = None
    if "workspace" in data:
        workspace = _disk(builder, data["workspace"], path + ("workspace",), dimension)
    disks = builder.sequence(data.get("disks", []), path + ("disks",), what="disks")
    if len(disks) > MAX_DISKS:
        raise builder.fail(path + ("disks",), f"{len(disks)} disks; the limit is {MAX_DISKS}")
    return Obstacles(tuple(coordinates), workspace,
                     tuple(_disk(builder, disk, path + ("disks", index), dimension)
                           for index, disk in enumerate(disks)))


def _disk(builder: "_Builder", value: object, path, dimension: int) -> Disk:
    data = builder.mapping(value, path, _DISK_KEYS)
    for key in _DISK_KEYS:
        if key not in data:
            raise builder.fail(path, f"missing key {key!r}")
    center = builder.sequence(data["center"], path + ("center",), dimension,
                              "numbers (one per coordinate)")
    return Disk(tuple(builder.constant(item, path + ("center", index))
                      for index, item in enumerate(center)),
                builder.positive(data["radius"], path + ("radius",)))
