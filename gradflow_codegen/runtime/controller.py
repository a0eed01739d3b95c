"""The sampled pi_eps feedback for a robot's own loop: the generated C controller
(``<name>_controller_step``), the same code that firmware links, called through ctypes."""

from __future__ import annotations

import ctypes
import math

import numpy as np

from .arguments import finite
from .constants import SAMPLE_TOLERANCE, STATUS
from .core import Runtime
from .errors import ArgumentError
from .interface import Pinned
from .options import Bounds, slowed


class SampledController:
    """``ctrl(x, t) -> u`` for a robot's own loop (the pi_eps feedback).

    a is recomputed at each sampling instant t_j, from the state given at the first call at
    or after t_j (within 1e-9 eps; evaluated at that call's time); between sampling instants
    the control is u^eps(a, t) with a frozen and the dithers' phase running from t_j. Without
    limits t_j = t0 + j eps; under ``limits`` and ``rate_limits`` (defaults :data:`LIMITS`,
    :data:`RATE_LIMITS`) interval j lasts c_j eps and its controls are those of the nominal
    interval on that time law; ``smooth`` warps it so that every control is 0 at every
    sampling instant, ``hold`` zeroes the controls near the target, ``sampling="adaptive"``
    lets each interval's nominal length be chosen among eps 2^k by the model's prediction
    (see ``simulate``), ``slow_down`` C runs the
    whole controller C times slower (see ``simulate``). Time must not go backwards: call ``reset()`` to start
    over. ``a``, ``t_sample``, ``next_sample`` and ``stretch`` describe the current interval.
    Angles (:data:`ANGLES`) may be measured in any branch (atan2's (-pi, pi]): each call
    unwraps them against the previous call. Every call runs the generated C controller, the
    one that firmware links (``<name>_controller_step``). One controller per thread: a
    controller is a clock and a frozen interval, and two threads calling one would disorder
    its time (give each thread its own).
    """

    #: Set by the generated package's subclass.
    runtime: Runtime

    def __init__(self, params: dict | None = None, gamma: float | None = None,
                 epsilon: float | None = None, t0: float = 0.0, limits: dict | None = None,
                 *, rate_limits: dict | None = None, hold: float | None = None,
                 smooth: bool | None = None, sampling: str | dict | None = None,
                 slow_down: float | None = None):
        rt = self.runtime
        library = rt.c
        self.params = dict(params or {})
        self.t0 = finite(t0, "t0")
        self._p = rt.params(params)
        self.options = rt.options(Bounds(limits, rate_limits, hold, smooth, sampling))
        self.gamma, self.epsilon = rt.settings(
            self._p, slowed(gamma, rt.spec.gamma, slow_down, True),
            slowed(epsilon, rt.spec.epsilon, slow_down, False), self.t0, self.options)
        self._options = self.options.structure(rt.options_type)
        self._state = ctypes.create_string_buffer(library["controller_size"]())
        self._x, self._u = Pinned(np.empty(rt.n)), Pinned(np.empty(rt.m))
        status = library["controller_init"](c=self._state, p=self._p, gamma=self.gamma,
                                            eps=self.epsilon, t0=self.t0,
                                            options=self._options)
        if status:
            raise ArgumentError(f"the controller refused its settings: {STATUS[status]}")
        self.reset()

    def reset(self) -> None:
        """Forget the frozen coefficients: the next call samples again."""
        self.runtime.c["controller_reset"](c=self._state)
        self._t_last = -math.inf

    def _interval(self) -> tuple | None:
        """(t_sample, next sample, stretch, a, ramp, holding) of the current interval, None
        before the first sample: the C controller's own."""
        n = self.runtime.n
        out = np.empty(6 + n)
        if not self.runtime.c["controller_interval"](c=self._state, out=out):
            return None
        return float(out[0]), float(out[1]), float(out[2]), out[5:5 + n], float(out[3]), \
            bool(out[4]), float(out[5 + n])

    @property
    def holding(self) -> bool:
        """Whether the current interval holds at the target (every control 0)."""
        interval = self._interval()
        return False if interval is None else interval[5]

    @property
    def limits(self) -> np.ndarray:
        """The bounds in use, one per control then per actuator (inf for none)."""
        return self.options.limits

    @property
    def a(self) -> np.ndarray | None:
        """The coefficients frozen at the current sampling instant (None before the first call)."""
        interval = self._interval()
        return None if interval is None else interval[3]

    @property
    def t_sample(self) -> float:
        """The current interval's sampling instant t_j (NaN before the first call)."""
        interval = self._interval()
        return math.nan if interval is None else interval[0]

    @property
    def next_sample(self) -> float:
        """When the next sampling instant is due (NaN before the first call)."""
        interval = self._interval()
        return math.nan if interval is None else interval[1]

    @property
    def length(self) -> float:
        """The current interval's nominal length eps_j (epsilon unless adaptive sampling
        chose a longer one; NaN before the first call)."""
        interval = self._interval()
        return math.nan if interval is None else interval[6]

    @property
    def stretch(self) -> float:
        """The current interval's stretch c_j (1 without limits; NaN before the first call)."""
        interval = self._interval()
        return math.nan if interval is None else interval[2]

    def __call__(self, x, t: float) -> np.ndarray:
        rt = self.runtime
        x, t = rt.state(x), finite(t, "t")
        if t < self.t0 - SAMPLE_TOLERANCE * self.epsilon or t < self._t_last:
            raise ArgumentError(f"t = {t:g} is before t0 = {self.t0:g} or before the previous "
                                f"call (t = {self._t_last:g}); call reset() to start over")
        self._t_last = t
        self._x.array[:] = x
        status = rt.c["controller_step"](c=self._state, x=self._x, t=t, u=self._u)
        if status:
            raise rt.fault(status, t, x)
        return self._u.array.copy()
