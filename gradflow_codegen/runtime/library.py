"""Loading a package's compiled library: its C API (:mod:`.interface`) by short name."""

from __future__ import annotations

import ctypes

import numpy as np

from .interface import Bound, bind


def bind_library(library: ctypes.CDLL, prefix: str) -> dict[str, Bound]:
    """The C API of a loaded library by short name (each called with keyword arguments)."""
    return bind(library, prefix)


def library_constants(bound: dict) -> tuple[float, ...]:
    """The shared numbers a loaded library was built with, in
    :func:`~.constants.c_table` order."""
    count = bound["constants"](out=None, capacity=0)
    out = np.empty(count)
    bound["constants"](out=out, capacity=count)
    return tuple(float(value) for value in out)
