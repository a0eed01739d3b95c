"""What bounds a run or a controller, as the C code's ``<name>_options``: limits and rate
limits per row (the controls, then the actuators), the hold distance and the smoothing.

The model file's values are the defaults (the package's LIMITS, RATE_LIMITS, HOLD, SMOOTH);
every simulate, simulate_batch and SampledController call may override them.
"""

from __future__ import annotations

import ctypes
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .arguments import finite, positive
from .constants import MIN_LIMIT
from .errors import ArgumentError

if TYPE_CHECKING:
    from .core import Runtime


def options_type(rows: int) -> type[ctypes.Structure]:
    """The ctypes layout of ``<name>_options`` for a model with ``rows`` bound rows (double
    builds: the simulation library and Python's controller are double precision)."""
    return type(f"Options{rows}", (ctypes.Structure,), {"_fields_": [
        ("limits", ctypes.c_double * rows), ("rate_limits", ctypes.c_double * rows),
        ("hold", ctypes.c_double), ("smooth", ctypes.c_int)]})


@dataclass(frozen=True)
class Options:
    """One run's bounds, checked: arrays (rows,) with inf for none; rows are the controls,
    then the actuators."""

    limits: np.ndarray
    rate_limits: np.ndarray
    hold: float
    smooth: bool

    @property
    def limited(self) -> bool:
        """Whether any bound applies (then intervals may stretch: each member's own clock)."""
        return bool(np.any(np.isfinite(self.limits)) or np.any(np.isfinite(self.rate_limits)))

    def structure(self, kind: type[ctypes.Structure]) -> ctypes.Structure:
        return kind((ctypes.c_double * len(self.limits))(*self.limits),
                    (ctypes.c_double * len(self.rate_limits))(*self.rate_limits),
                    self.hold, int(self.smooth))


def checked_options(runtime: Runtime, limits=None, rate_limits=None, hold=None,
                    smooth=None) -> Options:
    """The options of a call (None: the model's default for each)."""
    spec = runtime.spec
    rows = list(spec.controls) + list(spec.actuators)
    bounds = bound_rows(spec.limits if limits is None else limits, rows, "limits")
    rates = bound_rows(spec.rate_limits if rate_limits is None else rate_limits, rows,
                       "rate_limits")
    if hold is None:
        hold = spec.hold or 0.0
    elif hold is False:
        hold = 0.0
    else:
        hold = finite(hold, "hold")
        if hold < 0:
            raise ArgumentError(f"hold must be a distance >= 0 (0: none), got {hold!r}")
    if hold > 0 and not spec.has_target:
        raise ArgumentError("hold needs the model's target: declare target in the model file")
    if smooth is None:
        smooth = spec.smooth if spec.smooth is not None else bool(np.any(np.isfinite(rates)))
    elif not isinstance(smooth, (bool, np.bool_)):
        raise ArgumentError(f"smooth must be True or False, got {smooth!r}")
    return Options(bounds, rates, float(hold), bool(smooth))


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
        bound = positive(value, None, f"{what}[{key!r}]")
        if bound < MIN_LIMIT:
            raise ArgumentError(f"{what}[{key!r}] must be at least {MIN_LIMIT:g}, got "
                                f"{value!r}")
        bounds[rows.index(key)] = bound
    return bounds


def slowed(value, default: float, slow_down, divide: bool) -> float | None:
    """``value`` (default when None) run ``slow_down`` times slower: eps times it, gamma
    divided by it; None when neither is given (the callee's default)."""
    if slow_down is None:
        return value
    factor = positive(slow_down, None, "slow_down")
    base = default if value is None else finite(value, "gamma" if divide else "epsilon")
    return base / factor if divide else base * factor
