"""What bounds a run or a controller, as the C code's ``<name>_options``: limits and rate
limits per row (the controls, then the actuators), the hold distance, the smoothing and the
sampling (fixed or adaptive, with its longest interval).

The model file's values are the defaults (the package's LIMITS, RATE_LIMITS, HOLD, SMOOTH,
SAMPLING);
every simulate, simulate_batch and SampledController call may override them. Here the
values are read (names, numbers); whether they are good is the C controller's to say
(``<name>_check_settings``, asked by :meth:`.core.Runtime.settings`).
"""

from __future__ import annotations

import ctypes
import functools
from dataclasses import dataclass

import numpy as np

from .arguments import finite, positive
from .constants import SAMPLING, SMOOTH_AUTO
from .errors import ArgumentError
from .spec import ControllerSpec


@dataclass(frozen=True)
class Bounds:
    """What a call asks for, as given (None: the model's own): limits and rate limits by
    control or actuator name (``{}`` for none), the hold distance (0 or False: none) and the
    smoothing. :meth:`.core.Runtime.options` reads it into :class:`Options`."""

    limits: dict | None = None
    rate_limits: dict | None = None
    hold: float | bool | None = None
    smooth: bool | None = None
    sampling: str | dict | None = None  # "fixed", "adaptive" or {"mode": ..., "max_epsilon": ...}


#: A call that asks for nothing: the model's own bounds (one instance, so that the hot path
#: can tell it by identity).
NO_BOUNDS = Bounds()


@dataclass(frozen=True)
class Options:
    """One run's bounds, checked: arrays (rows,) with inf for none; rows are the controls,
    then the actuators."""

    limits: np.ndarray
    rate_limits: np.ndarray
    hold: float
    smooth: bool | None  # None: on when any rate limit is finite (the C's SMOOTH_AUTO)
    sampling: str = "fixed"
    max_epsilon: float = 0.0  # adaptive sampling's longest interval; 0: 64 eps

    @functools.cached_property  # (asked at every call of a run's settings: worked out once)
    def limited(self) -> bool:
        """Whether any bound applies."""
        return bool(np.any(np.isfinite(self.limits)) or np.any(np.isfinite(self.rate_limits)))

    @functools.cached_property
    def own_clock(self) -> bool:
        """Whether intervals may stretch or change length (then each member has its own
        clock)."""
        return self.limited or self.sampling == "adaptive"

    def structure(self, kind: type[ctypes.Structure]) -> ctypes.Structure:
        return kind((ctypes.c_double * len(self.limits))(*self.limits),
                    (ctypes.c_double * len(self.rate_limits))(*self.rate_limits),
                    self.hold, SMOOTH_AUTO if self.smooth is None else int(self.smooth),
                    SAMPLING.index(self.sampling), self.max_epsilon)


def checked_options(spec: ControllerSpec, bounds: Bounds) -> Options:
    """The options of a call (None: the model's default for each)."""
    limits, rate_limits, hold, smooth, sampling = (
        bounds.limits, bounds.rate_limits, bounds.hold, bounds.smooth, bounds.sampling)
    rows = list(spec.rows)
    bounds = bound_rows(spec.limits if limits is None else limits, rows, "limits")
    rates = bound_rows(spec.rate_limits if rate_limits is None else rate_limits, rows,
                       "rate_limits")
    if hold is None:
        hold = spec.hold or 0.0
    elif hold is False:
        hold = 0.0
    else:
        hold = finite(hold, "hold")
    if hold > 0 and not spec.has_target:
        raise ArgumentError("hold needs the model's target: declare target in the model file")
    if smooth is None:
        smooth = spec.smooth
    elif not isinstance(smooth, (bool, np.bool_)):
        raise ArgumentError(f"smooth must be True or False, got {smooth!r}")
    if sampling is None:
        mode, longest = spec.sampling, spec.max_epsilon or 0.0
    else:
        mode, longest = read_sampling(sampling, "sampling")
    return Options(bounds, rates, float(hold), None if smooth is None else bool(smooth),
                   mode, longest)


def read_sampling(value, what: str) -> tuple[str, float]:
    """(mode, max_epsilon; 0: the default) of ``sampling=``: "fixed", "adaptive", or a dict
    {"mode": "adaptive", "max_epsilon": seconds}."""
    longest = 0.0
    if isinstance(value, dict):
        unknown = sorted(set(value) - {"mode", "max_epsilon"})
        if unknown or "mode" not in value:
            raise ArgumentError(f"{what} must be 'fixed', 'adaptive' or a dict with 'mode' "
                                f"(and 'max_epsilon'), got {value!r}")
        if "max_epsilon" in value:
            longest = finite(value["max_epsilon"], f"{what}['max_epsilon']")
            if not longest > 0:
                raise ArgumentError(f"{what}['max_epsilon'] must be positive, got {longest!r}")
        value = value["mode"]
    if not isinstance(value, str) or value not in SAMPLING:
        raise ArgumentError(f"{what} must be one of {list(SAMPLING)}, got {value!r}")
    return value, longest


def bound_rows(chosen, rows: list, what: str) -> np.ndarray:
    """One bound per row (inf for none) from a dict naming controls and actuators."""
    if not isinstance(chosen, dict):
        raise ArgumentError(f"{what} must be a dict of control or actuator names to bounds, "
                            f"got {chosen!r}")
    bounds = np.full(len(rows), np.inf)
    for key, value in chosen.items():
        if key not in rows:
            raise ArgumentError(f"{what}: unknown control {key!r}; the controls and "
                                f"actuators are {rows}")
        bounds[rows.index(key)] = finite(value, f"{what}[{key!r}]")
    return bounds


def slowed(value, default: float, slow_down, divide: bool) -> float | None:
    """``value`` (default when None) run ``slow_down`` times slower: eps times it, gamma
    divided by it; None when neither is given (the callee's default)."""
    if slow_down is None:
        return value
    factor = positive(slow_down, None, "slow_down")
    base = default if value is None else finite(value, "gamma" if divide else "epsilon")
    return base / factor if divide else base * factor
