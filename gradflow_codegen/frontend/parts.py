"""The parts of a :class:`~.model.Model`: the plant, the objective, the controller's design,
the nominal simulation and the presentation (the robot's bounds are :mod:`.robot`'s)."""

from __future__ import annotations

from dataclasses import dataclass

import sympy

from .basis_entries import BasisSpec
from .obstacles import Obstacles


@dataclass(frozen=True)
class Plant:
    """The system: ``xdot = sum_k f_k(x, t) u_k`` over named states, time and parameters."""

    states: tuple[str, ...]
    time: str
    parameters: tuple[tuple[str, float], ...]           # (name, default value), in p's order
    controls: tuple[str, ...]
    vector_fields: tuple[tuple[sympy.Expr, ...], ...]   # one tuple of n entries per control
    angles: tuple[str, ...] = ()                        # 2 pi-periodic states


@dataclass(frozen=True)
class Objective:
    """What the controller descends: the potential, its target, its obstacles and the
    reference flow."""

    potential: sympy.Expr
    target: tuple[sympy.Expr, ...] | None = None        # x* (in t and parameters), if declared
    target_values: tuple[float, ...] | None = None      # x* at t0, default parameters
    obstacles: Obstacles | None = None                  # from the obstacles block
    flow: str = "gradient"                              # the reference flow: gradient|normalized
    rho: float = 0.5                                    # the normalized flow slows within rho


@dataclass(frozen=True)
class ControllerDesign:
    """The controller's design: the basis (None: the tool chooses), the gains, the
    feedforward."""

    basis: BasisSpec | None
    gamma: float
    epsilon: float
    feedforward: tuple[sympy.Expr, ...]                 # m expressions of time and parameters


@dataclass(frozen=True)
class SimulationSettings:
    """The nominal run: where it starts, how long, how finely."""

    x0: tuple[float, ...]
    t0: float
    t_final: float
    substeps: int | None                                # None: chosen from the dithers


@dataclass(frozen=True)
class Presentation:
    """How the model is shown: its description and the plot's roles of the states."""

    description: str = ""
    plot: tuple | None = None                           # (position indices, heading, trailers)
