"""Loading a package's compiled library: its C API (:mod:`.interface`) by short name."""

from __future__ import annotations

import numpy as np

from .interface import bind as bind_library  # the C API by short name, called by keyword

__all__ = ["bind_library", "library_constants"]


def library_constants(bound: dict) -> tuple[float, ...]:
    """The shared numbers a loaded library was built with, in
    :func:`~.constants.c_table` order."""
    count = bound["constants"](out=None, capacity=0)
    out = np.empty(count)
    bound["constants"](out=out, capacity=count)
    return tuple(float(value) for value in out)
