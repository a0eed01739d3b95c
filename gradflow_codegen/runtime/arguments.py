"""Checks of the arguments a package's functions take (each raises ArgumentError)."""

from __future__ import annotations

import math

import numpy as np

from .constants import MIN_EPSILON
from .errors import ArgumentError


def finite(value, what: str) -> float:
    """``value`` as a finite float; ``what`` names the argument in the error."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ArgumentError(f"{what} must be a number, got {value!r}") from None
    if not math.isfinite(number):
        raise ArgumentError(f"{what} must be finite, got {value!r}")
    return number


def positive(value, default: float | None, what: str) -> float:
    """``value`` (``default`` when None) as a finite float > 0."""
    number = default if value is None else finite(value, what)
    if number <= 0:
        raise ArgumentError(f"{what} must be positive, got {value!r}")
    return number


def epsilon(value, default: float) -> float:
    """The sampling interval eps (``default`` when None): positive and at least MIN_EPSILON."""
    number = positive(value, default, "epsilon")
    if number < MIN_EPSILON:
        raise ArgumentError(f"epsilon must be at least {MIN_EPSILON:g}, got {value!r}")
    return number


def whole(value, what: str, low: int, high: int) -> int:
    """``value`` as an int in [low, high] (bools refused)."""
    try:
        ok = not isinstance(value, bool) and int(value) == value and low <= value <= high
    except (TypeError, ValueError, OverflowError):
        ok = False
    if not ok:
        raise ArgumentError(f"{what} must be a whole number from {low} to {high}, got "
                            f"{value!r}")
    return int(value)


def refuse_complex(value, what: str) -> None:
    """ArgumentError for complex numbers (numpy would keep their real parts, warning)."""
    if isinstance(value, complex) or np.iscomplexobj(value):
        raise ArgumentError(f"{what} must be real numbers, got complex values")
