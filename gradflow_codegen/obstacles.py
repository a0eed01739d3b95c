"""Disk obstacles and the potentials that avoid them (paper section 3.5, DESIGN.md section 1).

Pure domain code: the obstacle functions phi_0 = r_0^2 - |p - c_0|^2 (inside of the
workspace) and phi_i = |p - c_i|^2 - r_i^2 (outside of disk i), their product phi, the
navigation function P = |x - x*|^2 / (|x - x*|^(2K) + phi)^(1/K) and the artificial potential
P = |x - x*|^2 (1 + K / phi), as exact sympy expressions.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy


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


def phi(obstacles: Obstacles, x: list[sympy.Symbol]) -> sympy.Expr:
    """The product of the obstacle functions over the position coordinates of ``x``."""
    p = [x[index] for index in obstacles.coordinates]

    def squared(center):
        return sum((pi - sympy.nsimplify(ci)) ** 2 for pi, ci in zip(p, center))

    product = sympy.Integer(1)
    if obstacles.workspace is not None:
        product *= sympy.nsimplify(obstacles.workspace.radius) ** 2 \
            - squared(obstacles.workspace.center)
    for disk in obstacles.disks:
        product *= squared(disk.center) - sympy.nsimplify(disk.radius) ** 2
    return product


def squared_distance(x: list[sympy.Symbol], target: list[float]) -> sympy.Expr:
    return sum((xi - sympy.nsimplify(ti)) ** 2 for xi, ti in zip(x, target))


def navigation_function(obstacles: Obstacles, x, target, K: int) -> sympy.Expr:
    """P = |x - x*|^2 / (|x - x*|^(2K) + phi)^(1/K), K a whole number."""
    distance2 = squared_distance(x, target)
    return distance2 / (distance2 ** K + phi(obstacles, x)) ** sympy.Rational(1, K)


def artificial_potential(obstacles: Obstacles, x, target, K: float) -> sympy.Expr:
    """P = |x - x*|^2 (1 + K / phi)."""
    return squared_distance(x, target) * (1 + sympy.nsimplify(K) / phi(obstacles, x))
