"""The C API of a generated package, declared once: the generated headers print these
prototypes (and the options struct) and the runtime binds the compiled library from them.

A C type is written with ``{p}`` for the model's prefix (``{p}_real`` is the controller's
real type: double in the simulation library Python loads). Python calls a bound function
with keyword arguments only, named as in C: a missing, unknown or swapped argument cannot
reach C (every one is named, and each array must have its C type's dtype).
"""

from __future__ import annotations

import ctypes
from dataclasses import dataclass

import numpy as np

from .constants import DEFAULT_DOUBLINGS


@dataclass(frozen=True)
class CFunction:
    """One C function: ``<prefix>_<name>``, what it returns and its (C type, name) arguments."""

    name: str
    returns: str
    arguments: tuple[tuple[str, str], ...]
    #: Whether the symbol carries the real type (``_float``/``_double``): the controller's.
    typed: bool = True

    def prototype(self, prefix: str, width: int = 96) -> str:
        """The C declaration, wrapped to ``width`` columns."""
        head = f"GRADFLOW_EXPORT {self.returns.format(p=prefix)} {prefix}_{self.name}("
        parts = [f"{ctype.format(p=prefix)} {name}" for ctype, name in self.arguments] or ["void"]
        lines, line = [], head
        indent = " " * len(head)
        for i, part in enumerate(parts):
            text = part + (", " if i + 1 < len(parts) else ");")
            if len(line) + len(text.rstrip()) > width and line.strip() and line != head:
                lines.append(line.rstrip())
                line = indent
            line += text
        return "\n".join(lines + [line])


def _f(name, returns, *arguments, typed=True):
    return CFunction(name, returns, tuple(tuple(a.rsplit(" ", 1)) for a in arguments), typed)


#: The controller's API (``<name>_controller.h``): its symbols carry the real type.
CONTROLLER_API = (
    _f("options_default", "void", "{p}_options* options"),
    _f("check_options", "int", "const {p}_options* options", "int* where"),
    _f("check_settings", "int", "const {p}_real* p", "{p}_real gamma", "double eps",
       "double t0", "const {p}_options* options", "int* where"),
    _f("controller_init", "int", "{p}_controller* c", "const {p}_real* p", "{p}_real gamma",
       "double eps", "double t0", "const {p}_options* options"),
    _f("controller_reset", "void", "{p}_controller* c"),
    _f("controller_step", "int", "{p}_controller* c", "const {p}_real* x", "double t",
       "{p}_real* u"),
    _f("controller_set_tick", "int", "{p}_controller* c", "{p}_real tick_seconds"),
    _f("controller_tick", "int", "{p}_controller* c", "const {p}_real* x", "uint32_t now",
       "{p}_real* u"),
    _f("controller_interval", "int", "const {p}_controller* c", "double* out"),
    _f("controller_size", "size_t"),
    _f("coefficients_checked", "int", "const {p}_real* x", "{p}_real t", "const {p}_real* p",
       "{p}_real gamma", "{p}_real* a"),
)

#: The simulation library's loops (``<name>_loop.h``), in double.
LOOP_API = (
    _f("rows", "long", "long intervals", "int substeps", "int keep", typed=False),
    _f("simulate", "int", "const double* x0", "double t0", "long intervals", "int substeps",
       "double eps", "double gamma", "const double* p", "const {p}_options* options",
       "int mode", "int keep", "double* t_out", "double* x_out", "double* u_out",
       "double* t_samples", "double* stretch", "double* u_end", "long* used", "double* fault",
       typed=False),
    _f("simulate_batch", "long", "long B", "const double* X0", "double t0", "long intervals",
       "int substeps", "double eps", "double gamma", "const double* p",
       "const {p}_options* options", "const double* plant_p", "const double* noise",
       "double* effort", "int mode", "int keep", "int threads", "int t_per_member",
       "double* t_out", "double* x_out", "double* u_out", "double* t_samples",
       "double* stretch", "long* used", "int* status", "double* fault", typed=False),
    _f("control_law", "int", "long count", "const double* a", "const double* t",
       "const double* tau", "const double* p", "double eps", "double* u", typed=False),
    _f("lanes", "int", "int request", typed=False),
    _f("dimensions", "void", "int* dims", typed=False),
    _f("constants", "int", "double* out", "int capacity", typed=False),
)

#: ``<name>_options``: (C type, field, length: "rows" for one per bound row, else 1, what
#: it means).
OPTIONS_FIELDS = (
    ("{p}_real", "limits", "rows", "|y_r| <= limits[r]"),
    ("{p}_real", "rate_limits", "rows", "|dy_r/dt| <= rate_limits[r]"),
    ("{p}_real", "hold", 1, "> 0: zero controls within hold of the target (resume beyond "
                            "2 hold)"),
    ("int", "smooth", 1, "1: warp each interval so that every control is 0 at every t_j; 0: "
                         "never; {P}_SMOOTH_AUTO (-1): when any rate limit is finite"),
    ("int", "sampling", 1, "{P}_SAMPLING_FIXED: every interval eps long; "
                           "{P}_SAMPLING_ADAPTIVE: the nominal length among eps 2^k <= "
                           "max_epsilon predicted to decrease log P fastest per second"),
    ("double", "max_epsilon", 1, "adaptive sampling's longest nominal interval (seconds, "
                                 f">= eps); 0: {2 ** DEFAULT_DOUBLINGS} eps"),
)

#: C scalar types -> ctypes, in the double build Python loads.
_SCALARS = {"double": ctypes.c_double, "{p}_real": ctypes.c_double, "int": ctypes.c_int,
            "long": ctypes.c_long, "size_t": ctypes.c_size_t, "uint32_t": ctypes.c_uint32,
            "void": None}
#: C pointer types -> the dtype of the numpy array Python passes (None: a ctypes object).
_ARRAYS = {"double": np.dtype(np.float64), "{p}_real": np.dtype(np.float64),
           "int": np.dtype(np.intc), "long": np.dtype(np.int_)}


def options_type(rows: int) -> type[ctypes.Structure]:
    """The ctypes layout of ``<name>_options`` for a model with ``rows`` bound rows."""
    fields = [(name, _SCALARS[ctype] * rows if length == "rows" else _SCALARS[ctype])
              for ctype, name, length, _ in OPTIONS_FIELDS]
    return type(f"Options{rows}", (ctypes.Structure,), {"_fields_": fields, "OPTIONS": True})


def _pointee(ctype: str) -> str | None:
    """The pointed-to type of a pointer type (``const`` dropped), None for a scalar."""
    if not ctype.endswith("*"):
        return None
    return ctype.removeprefix("const ").removesuffix("*").strip()


class Pinned:
    """A numpy array with its address taken once: what a hot loop passes again and again
    (``array.ctypes.data`` costs microseconds a call)."""

    def __init__(self, array: np.ndarray):
        self.array = np.ascontiguousarray(array)
        self.dtype = self.array.dtype
        self.address = self.array.ctypes.data


def _pass_array(dtype: np.dtype):
    """What passes a numpy array (or a :class:`Pinned` one) of ``dtype`` (or None: NULL) to
    a pointer argument."""
    def passed(value):
        if value is None:
            return None
        if type(value) is Pinned and value.dtype == dtype:
            return value.address
        if not (isinstance(value, np.ndarray) and value.dtype == dtype
                and value.flags.c_contiguous):
            got = getattr(value, "dtype", type(value).__name__)
            if got == dtype:
                got = f"a non-contiguous {dtype} array"
            raise TypeError(f"must be a contiguous {dtype} array, got {got}")
        return value.ctypes.data
    return passed


def _pass_options(value):
    if value is None:
        return None
    if not (isinstance(value, ctypes.Structure) and getattr(value, "OPTIONS", False)):
        raise TypeError(f"must be an options structure (options_type), got "
                        f"{type(value).__name__}")
    return ctypes.addressof(value)


def _pass_controller(value):
    if not (isinstance(value, ctypes.Array) and value._type_ is ctypes.c_char):
        raise TypeError(f"must be a controller's buffer, got {type(value).__name__}")
    return ctypes.addressof(value)


def _passer(ctype: str):
    """How Python's value of an argument of this C type is passed (None: as it is)."""
    pointee = _pointee(ctype)
    if pointee is None:
        return None
    if pointee in _ARRAYS:
        return _pass_array(_ARRAYS[pointee])
    return {"{p}_options": _pass_options, "{p}_controller": _pass_controller}[pointee]


class Bound:
    """A C function of a loaded library, called with keyword arguments named as in C."""

    def __init__(self, library: ctypes.CDLL, prefix: str, function: CFunction):
        symbol = f"{prefix}_{function.name}" + ("_double" if function.typed else "")
        self._c = getattr(library, symbol)
        self._c.restype = _SCALARS[function.returns]
        self._c.argtypes = [ctypes.c_void_p if _pointee(ctype) else _SCALARS[ctype]
                            for ctype, _ in function.arguments]
        self.function = function
        self._arguments = tuple((name, _ARRAYS.get(_pointee(ctype) or ""), _passer(ctype))
                                for ctype, name in function.arguments)
        self._names = frozenset(name for _, name in function.arguments)
        self._scalars = all(_pointee(ctype) is None for ctype, _ in function.arguments)

    def plan(self, **fixed) -> Plan:
        """This call with ``fixed`` arguments converted once (see :class:`Plan`)."""
        return Plan(self, fixed)

    def __call__(self, **arguments):
        if arguments.keys() != self._names:
            missing = sorted(self._names - arguments.keys())
            unknown = sorted(arguments.keys() - self._names)
            raise TypeError(f"{self.function.name}: missing arguments {missing}, unknown "
                            f"arguments {unknown}")
        if self._scalars:  # ctypes converts and checks numbers itself
            return self._c(*[arguments[name] for name, _, _ in self._arguments])
        values = []
        for name, dtype, passer in self._arguments:
            value = arguments[name]
            if type(value) is np.ndarray and value.dtype is dtype and value.flags.c_contiguous:
                value = value.ctypes.data  # the common case, inline
            elif passer is not None:
                try:
                    value = passer(value)
                except TypeError as error:
                    raise TypeError(f"{self.function.name}: {name} {error}") from None
            values.append(value)
        return self._c(*values)


class Plan:
    """A C call with some arguments fixed (checked and converted once, kept alive here) and
    the others given at each call, by name: pointers as addresses (ints) into memory the
    caller holds, scalars as numbers. What a hot call runs (no conversion but the names'
    check): :meth:`Bound.plan` makes one."""

    def __init__(self, bound: "Bound", fixed: dict):
        unknown = sorted(fixed.keys() - bound._names)
        if unknown:
            raise TypeError(f"{bound.function.name}: unknown arguments {unknown}")
        self._c, self.name = bound._c, bound.function.name
        self._fixed = fixed  # the arrays and structures whose addresses the plan holds
        self._template, self._slots = [], []
        for index, (name, _, passer) in enumerate(bound._arguments):
            if name in fixed:
                value = fixed[name]
                self._template.append(passer(value) if passer is not None else value)
            else:
                self._template.append(None)
                self._slots.append((index, name))
        self.free = frozenset(name for _, name in self._slots)

    def __call__(self, **free):
        if free.keys() != self.free:
            raise TypeError(f"{self.name}: expected the arguments {sorted(self.free)}, got "
                            f"{sorted(free)}")
        values = list(self._template)
        for index, name in self._slots:
            values[index] = free[name]
        return self._c(*values)

    def addressed(self, **offsets):
        """The plan as a function of one address: every free argument is a pointer into one
        block of memory, ``offsets[name]`` bytes past its start (None: NULL), every free
        name given once (checked now, so that the hot call checks nothing): what a loop
        calls again and again with a fresh block."""
        if offsets.keys() != self.free:
            raise TypeError(f"{self.name}: expected the arguments {sorted(self.free)}, got "
                            f"{sorted(offsets)}")
        where = dict((name, index) for index, name in self._slots)
        template = list(self._template)
        pointers = []
        for name, offset in offsets.items():
            if offset is None:
                template[where[name]] = 0
            else:
                pointers.append((where[name], offset))
        c = self._c

        def call(base: int):
            arguments = template.copy()
            for index, offset in pointers:
                arguments[index] = base + offset
            return c(*arguments)

        return call


def options_declaration(prefix: str, rows: int) -> str:
    """The C fields of ``<prefix>_options``, one per line with what it means."""
    lines = []
    for ctype, name, length, meaning in OPTIONS_FIELDS:
        size = f"[{rows}]" if length == "rows" else ""
        lines.append(f"  {ctype.format(p=prefix)} {name}{size};  /* "
                     f"{meaning.format(P=prefix.upper())} */")
    return "\n".join(lines)


def prototype(prefix: str, name: str) -> str:
    """The C declaration of the API function ``name``."""
    return next(f for f in CONTROLLER_API + LOOP_API if f.name == name).prototype(prefix)


def bind(library: ctypes.CDLL, prefix: str) -> dict[str, Bound]:
    """The C API of a loaded simulation library by short name."""
    return {function.name: Bound(library, prefix, function)
            for function in CONTROLLER_API + LOOP_API}
