"""Loading a package's compiled library: its C API by name, with declared signatures."""

from __future__ import annotations

import ctypes

import numpy as np

_P, _D, _I, _L = ctypes.c_void_p, ctypes.c_double, ctypes.c_int, ctypes.c_long
#: The C API of a generated library, ``<name>_<key>``: (result type, argument types). Every
#: pointer is passed as a raw address of a float64 (or intc) array the caller made itself.
C_SIGNATURES = {
    # x0, t0, intervals, substeps, eps, gamma, p, options, mode, keep, t_out, x_out, u_out,
    # t_samples, stretch, u_end, used, fault
    "simulate": (_I, [_P, _D, _L, _I, _D, _D, _P, _P, _I, _I, _P, _P, _P, _P, _P, _P, _P,
                      _P]),
    # B, X0, t0, intervals, substeps, eps, gamma, p, options, plant_p, noise, effort, mode,
    # keep, threads, t_per_member, t_out, x_out, u_out, t_samples, stretch, used, status,
    # fault
    "simulate_batch": (_L, [_L, _P, _D, _L, _I, _D, _D, _P, _P, _P, _P, _P, _I, _I, _I, _I,
                            _P, _P, _P, _P, _P, _P, _P, _P]),
    "coefficients_checked": (_I, [_P, _D, _P, _D, _P]),  # x, t, p, gamma, a
    "controller_size": (ctypes.c_size_t, []),
    # controller, p, gamma, eps, t0, options
    "controller_init": (_I, [_P, _P, _D, _D, _D, _P]),
    "controller_step": (_I, [_P, _P, _D, _P]),            # controller, x, t, u
    "controller_reset": (None, [_P]),
    "controller_interval": (_I, [_P, _P]),                # controller, out (5 + n)
    "dimensions": (None, [_P]),
    "constants": (_I, [_P, _I]),                          # out, capacity
}


#: The controller's functions: their symbols carry the real type (the library's is double).
CONTROLLER_SYMBOLS = frozenset({"coefficients_checked", "controller_size", "controller_init",
                                "controller_step", "controller_reset", "controller_interval"})


def bind_library(library: ctypes.CDLL, prefix: str) -> dict:
    """The C API of a loaded library by short name, with its declared signatures."""
    bound = {}
    for short, (restype, argtypes) in C_SIGNATURES.items():
        suffix = "_double" if short in CONTROLLER_SYMBOLS else ""
        function = getattr(library, f"{prefix}_{short}{suffix}")
        function.restype, function.argtypes = restype, argtypes
        bound[short] = function
    return bound


def address(array: np.ndarray | None) -> int | None:
    """The raw address of a contiguous array (None for a missing optional output)."""
    return None if array is None else array.ctypes.data


def library_constants(bound: dict) -> tuple[float, ...]:
    """The shared numbers a loaded library was built with, in
    :func:`~.constants.c_table` order."""
    count = bound["constants"](None, 0)
    out = np.empty(count)
    bound["constants"](address(out), count)
    return tuple(float(value) for value in out)

