"""The errors a generated package raises."""

from __future__ import annotations

import numpy as np


class SimulationError(RuntimeError):
    """The closed loop failed: F singular or ill-conditioned, a state not finite, or the
    robot entered an obstacle.

    ``time`` is when it happened, ``state`` the last good state there, ``members`` the
    batch members that failed (``None`` for a single run), ``obstacle`` the obstacle entered
    (the compiled code's index: the workspace first when there is one; None otherwise).
    """

    def __init__(self, message: str, time: float | None = None, state=None, members=None,
                 obstacle: int | None = None):
        super().__init__(message)
        self.time = time
        self.state = None if state is None else np.asarray(state)
        self.members = members
        self.obstacle = obstacle




class ArgumentError(ValueError):
    """A bad argument to a package function (a ValueError: raised before anything runs)."""



class NotCompiledError(RuntimeError):
    """The package has no compiled library, which simulation and the controller need.

    Its model functions (``vector_fields``, ``F``, ``potential``, ...) work without one,
    through CasADi's serialized functions.
    """
