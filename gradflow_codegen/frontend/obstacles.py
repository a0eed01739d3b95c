"""Disk obstacles and the potentials that avoid them (paper section 3.5; docs/method.md, obstacles).

Pure domain code. Centres and radii are exact sympy expressions, constant or functions of
time and the parameters (moving obstacles, the paper's remark in section 3.5). Two kinds of
obstacle function are used:

* the paper's ``phi_0 = r_0^2 - |p - c_0|^2`` (inside of the workspace) and
  ``phi_i = |p - c_i|^2 - r_i^2`` (outside of disk i), whose product ``phi`` enters the
  navigation function ``P = |x - x*|^2 / (|x - x*|^(2K) + phi)^(1/K)`` and the artificial
  potential ``P = |x - x*|^2 (1 + K / phi)``;
* the signed distances ``s_0 = r_0 - |p - c_0|`` and ``s_i = |p - c_i| - r_i``: the obstacle
  functions normalized to unit slope, so neither the map's scale nor its number of disks
  changes their size. They enter the short-range barrier (docs/method.md, obstacles)
  ``P = |x - x*|^2 (1 + w sum_i b(s_i))``, ``b(s) = (1/s - 1/s0)^2`` for ``s < s0`` and 0
  beyond, which is flat nowhere: far from every obstacle it is ``|x - x*|^2``.

Every potential is built with one n-ary ``Mul``/``Add`` so that building it is linear in the
number of disks (a running ``product *= factor`` is quadratic in sympy).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
import sympy

#: The barrier's defaults (measured on cluttered maps: 92 of 100 cluttered-map runs reached x*).
BARRIER_WEIGHT = 0.05
BARRIER_RANGE = 0.3


@dataclass(frozen=True)
class Disk:
    center: tuple[sympy.Expr, ...]         # in time and the parameters
    radius: sympy.Expr
    path: tuple = ()                       # its field in the model file, for messages

    @property
    def label(self) -> str:
        from .yamlsafe import render_path

        return render_path(self.path) or "a disk"


@dataclass(frozen=True)
class Obstacles:
    """Disk obstacles in the plane of ``coordinates`` (indices into the states)."""

    coordinates: tuple[int, ...]
    workspace: Disk | None
    disks: tuple[Disk, ...]
    time: sympy.Symbol = sympy.Symbol("t", real=True)
    parameters: tuple[tuple[sympy.Symbol, float], ...] = ()     # symbols and defaults

    @functools.cached_property
    def moving(self) -> bool:
        """Whether a centre or a radius depends on time (asked per frame and per check:
        computed once)."""
        return any(self.time in expr.free_symbols for expr in self._expressions())

    def _expressions(self) -> list[sympy.Expr]:
        disks = ([self.workspace] if self.workspace is not None else []) + list(self.disks)
        return [expr for disk in disks for expr in (*disk.center, disk.radius)]

    @functools.cached_property
    def _geometry(self):
        """A CasADi function (t, p) -> every disk's (centre..., radius), workspace first."""
        import casadi as ca

        from ..translate import matrix_to_casadi

        t, p = ca.SX.sym("t"), ca.SX.sym("p", len(self.parameters))
        symbols = {self.time: t, **{symbol: p[k] for k, (symbol, _) in
                                    enumerate(self.parameters)}}
        values = matrix_to_casadi(sympy.Matrix(self._expressions()), symbols)
        return ca.Function("geometry", [t, p], [values])

    def geometry(self, t, params=None) -> tuple[np.ndarray, np.ndarray]:
        """Centres (k, D, d) and radii (k, D) of the D disks (workspace first, when there is
        one) at the k times ``t`` (a number or an array)."""
        times = np.atleast_1d(np.asarray(t, dtype=float)).reshape(-1)
        p = self.parameter_values(params)
        values = np.asarray(self._geometry.map(len(times))(times[None, :],
                                                             np.tile(p[:, None], len(times))))
        per_disk = values.T.reshape(len(times), -1, len(self.coordinates) + 1)
        return per_disk[:, :, :-1], per_disk[:, :, -1]

    def parameter_values(self, params=None) -> np.ndarray:
        values = dict((symbol.name, value) for symbol, value in self.parameters)
        values.update(params or {})
        return np.array([values[symbol.name] for symbol, _ in self.parameters], dtype=float)

    def drawing(self, t=0.0, params=None) -> tuple[tuple | None, list[tuple]]:
        """(workspace (centre, radius) or None, [(centre, radius) per disk]) at time t."""
        centres, radii = self.geometry(t, params)
        disks = list(zip(map(tuple, centres[0]), radii[0]))
        if self.workspace is None:
            return None, disks
        return disks[0], disks[1:]

    def distances(self, positions, t=0.0, params=None) -> np.ndarray:
        """Signed distances s_i to every disk's boundary at each row of ``positions`` (N, d)
        at the times ``t`` (one, or one per row): array (N, 1 + len(disks)). Column 0 is the
        workspace (infinite when there is none); positive means free space."""
        return self._per_disk(positions, t, params, lambda offset, radius:
                              np.sqrt(offset) - radius)

    def nearest(self, positions, t=0.0, params=None) -> np.ndarray:
        """The smallest signed distance of each row of ``positions`` (N,): the row minimum
        of :meth:`distances`, computed in blocks of rows so that no block holds more than
        NEAREST_BLOCK_VALUES distances (a study of 1,000 samples among 100 disks would
        otherwise hold gigabytes)."""
        positions = np.asarray(positions, dtype=float).reshape(-1, len(self.coordinates))
        times = np.asarray(t, dtype=float).reshape(-1)
        rows = max(1, NEAREST_BLOCK_VALUES // (1 + len(self.disks)))
        nearest = np.empty(len(positions))
        for start in range(0, len(positions), rows):
            block = times if len(times) == 1 else times[start:start + rows]
            nearest[start:start + rows] = np.min(self.distances(
                positions[start:start + rows], block, params), axis=1)
        return nearest

    def clearances(self, positions, t=0.0, params=None) -> np.ndarray:
        """The paper's obstacle functions phi_i (|p - c_i|^2 - r_i^2; r_0^2 - |p - c_0|^2
        in column 0), laid out as :meth:`distances`."""
        return self._per_disk(positions, t, params, lambda offset, radius:
                              offset - radius ** 2)

    def _per_disk(self, positions, t, params, outside) -> np.ndarray:
        positions = np.asarray(positions, dtype=float).reshape(-1, len(self.coordinates))
        times = np.asarray(t, dtype=float).reshape(-1)
        if self.moving and len(times) not in (1, len(positions)):
            raise ValueError(f"expected one time or one per position, got {len(times)}")
        if not self.moving:
            times = times[:1]
        centres, radii = self.geometry(times, params)
        if len(times) == 1:  # |p|^2 - 2 p.c + |c|^2: one matrix product, no (N, D, d) array
            centre = centres[0]
            squared = np.maximum(np.sum(positions ** 2, axis=1)[:, None] - 2 * positions
                                 @ centre.T + np.sum(centre ** 2, axis=1)[None, :], 0.0)
        else:
            squared = np.sum((positions[:, None, :] - centres) ** 2, axis=2)
        values = outside(squared, radii)
        if self.workspace is None:
            return np.hstack([np.full((len(positions), 1), np.inf), values])
        values[:, 0] = -values[:, 0]
        return values


#: The most signed distances :meth:`Obstacles.nearest` computes at once (32 MB of doubles).
NEAREST_BLOCK_VALUES = 4_000_000


def _squared(p, center) -> sympy.Expr:
    return sympy.Add(*[(pi - ci) ** 2 for pi, ci in zip(p, center)])


def obstacle_functions(obstacles: Obstacles, x) -> list[sympy.Expr]:
    """phi_0 (when there is a workspace), phi_1, ..., phi_N over the position coordinates."""
    p = [x[index] for index in obstacles.coordinates]
    factors = [] if obstacles.workspace is None else \
        [obstacles.workspace.radius ** 2 - _squared(p, obstacles.workspace.center)]
    return factors + [_squared(p, disk.center) - disk.radius ** 2 for disk in obstacles.disks]


def signed_distances(obstacles: Obstacles, x) -> list[sympy.Expr]:
    """s_0 (when there is a workspace), s_1, ..., s_N: the normalized obstacle functions.

    Built unevaluated: sympy's automatic simplification of sqrt(sum of squares) asks the sign
    of every sum, which costs most of the time on a large map (and simplifies nothing)."""
    p = [x[index] for index in obstacles.coordinates]

    def distance(center):
        return sympy.Pow(_squared(p, center), sympy.Rational(1, 2), evaluate=False)

    distances = [] if obstacles.workspace is None else \
        [sympy.Add(obstacles.workspace.radius, -distance(obstacles.workspace.center),
                   evaluate=False)]
    return distances + [sympy.Add(distance(disk.center), -disk.radius, evaluate=False)
                        for disk in obstacles.disks]


def phi(obstacles: Obstacles, x) -> sympy.Expr:
    """The product of the obstacle functions."""
    return sympy.Mul(*obstacle_functions(obstacles, x))


def squared_distance(x, target) -> sympy.Expr:
    return sympy.Add(*[(xi - ti) ** 2 for xi, ti in zip(x, target)])


#: Added to |x - x*|^2 under its logarithm: the value is unchanged wherever d2 > 1e-280,
#: and the derivative at the target itself is 0 * 1e300 = 0, not 0 * inf = NaN.
LOG_FLOOR = sympy.Float(1e-300)


def navigation_function(obstacles: Obstacles, x, target, K: int) -> sympy.Expr:
    """P = |x - x*|^2 / (|x - x*|^(2K) + phi)^(1/K) (paper 3.5), K a whole number, evaluated
    in log space: ``log P = log d2 - (1/K) logaddexp(K log d2, sum_i log beta_i)``, so that
    no product of obstacle functions is formed (it overflows beyond about 150 disks)."""
    return sympy.exp(log_navigation_function(obstacles, x, target, K), evaluate=False)


def auto_k(obstacles: Obstacles) -> int:
    """K for ``K: auto``: large enough that the navigation function has no local minima on
    the map (Rimon and Koditschek: K grows with the number and crowding of the obstacles).
    Measured on seeded narrow-gap maps (docs/method.md, obstacles): AUTO_K_PER_DISK per
    disk, between AUTO_K_MIN and 100."""
    return int(min(100, max(AUTO_K_MIN, round(AUTO_K_PER_DISK * len(obstacles.disks)))))


#: ``K: auto``'s rule (see :func:`auto_k`).
AUTO_K_MIN = 5
AUTO_K_PER_DISK = 1.2


def log_navigation_function(obstacles: Obstacles, x, target, K: int) -> sympy.Expr:
    """log P of :func:`navigation_function`, finite for any number of disks (outside them).

    ``log P = log d2 - (1/K) logaddexp(K log d2, log phi)`` is ``-(1/K) softplus(z)`` with
    ``z = log phi - K log d2``: the same function without the difference of two nearly equal
    terms, so that grad log P = -(1/K) sigmoid(z) grad z keeps its direction far from the
    target, where sigmoid(z) is tiny (the normalized flow needs only that direction)."""
    distance2 = squared_distance(x, target)
    log_d2 = sympy.log(sympy.Add(distance2, LOG_FLOOR, evaluate=False), evaluate=False)
    log_phi = sympy.Add(*[sympy.log(beta, evaluate=False)
                          for beta in obstacle_functions(obstacles, x)], evaluate=False)
    z = sympy.Add(log_phi, -K * log_d2, evaluate=False)
    return -softplus(z) / K


def softplus(z: sympy.Expr) -> sympy.Expr:
    """log(1 + exp(z)) without overflow: max(z, 0) + log(1 + exp(-|z|))."""
    return sympy.Add(sympy.Max(z, 0, evaluate=False),
                     sympy.log(1 + sympy.exp(-sympy.Abs(z, evaluate=False), evaluate=False),
                               evaluate=False), evaluate=False)


def artificial_potential(obstacles: Obstacles, x, target, K) -> sympy.Expr:
    """P = |x - x*|^2 (1 + K / phi)."""
    return squared_distance(x, target) * (1 + sympy.nsimplify(K) / phi(obstacles, x))


def barrier_potential(obstacles: Obstacles, x, target, weight, reach) -> sympy.Expr:
    """P = |x - x*|^2 (1 + w sum_i b(s_i)), b(s) = (1/s - 1/s0)^2 for s < s0, else 0."""
    s0 = sympy.nsimplify(reach)

    def barrier(s):
        inverse = sympy.Add(sympy.Pow(s, -1, evaluate=False), -1 / s0, evaluate=False)
        return sympy.Piecewise((sympy.Pow(inverse, 2, evaluate=False),
                                sympy.StrictLessThan(s, s0, evaluate=False)), (0, True),
                               evaluate=False)

    barriers = sympy.Add(*[barrier(s) for s in signed_distances(obstacles, x)],
                         evaluate=False)
    return squared_distance(x, target) * (1 + sympy.nsimplify(weight) * barriers)
