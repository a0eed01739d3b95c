"""The runtime of every generated package, copied verbatim into it as ``_runtime.py``.

A generated ``__init__.py`` holds only the model's constants; it builds one :class:`Runtime`
from them and re-exports its methods. This module therefore needs only numpy, ctypes and
(when a package is loaded) casadi, never gradflow_codegen itself. The generator imports it
too, for the one definition of "F is singular" (:func:`solve_checked`) and the one
declaration of the C signatures (:data:`C_SIGNATURES`).

The compiled library runs the whole RK4 loop in C. Without one, :class:`Runtime` runs the
same loop step for step in Python over CasADi's serialized functions (``step_pi``,
``step_gradient``, ``sampling``, ``field_action``): the same stages, the same dither table,
the same singularity test, so both raise the same error at the same time.
"""

from __future__ import annotations

import ctypes
import math
import os
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

MODES = ("pi", "classical", "gradient")
#: What ``keep=`` accepts: every RK4 step, the sampling instants t_j only, or the final state.
KEEP = ("all", "samples", "final")
#: F counts as singular when a pivot of its LU factorisation (partial pivoting) is below this
#: fraction of its largest entry, an estimate of 1 / condition number. The C loop's
#: GRADFLOW_SINGULAR_TOL, the basis choice and ``check`` use this same number.
SINGULAR_TOL = 1e-12
#: Most threads ``simulate_batch`` starts (the C loop's fixed table of workers).
MAX_THREADS = 256
#: The longest run ``simulate`` accepts, in RK4 steps, and the most substeps per interval.
MAX_STEPS = 500_000_000
MAX_SUBSTEPS = 1_000_000
#: The most bytes of output (t, x, u of every kept row, every batch member) one call makes.
MAX_OUTPUT_BYTES = 4 * 2 ** 30

OK, SINGULAR, NONFINITE, NOMEM, BADARG = range(5)
STATUS = {OK: "ok", SINGULAR: "F is singular or ill-conditioned",
          NONFINITE: "a value became NaN or Inf", NOMEM: "out of memory",
          BADARG: "bad argument"}

_P, _D, _I, _L = ctypes.c_void_p, ctypes.c_double, ctypes.c_int, ctypes.c_long
#: The C API of a generated library, ``<name>_<key>``: (result type, argument types). Every
#: pointer is passed as a raw address of a float64 (or intc) array the caller made itself.
C_SIGNATURES = {
    # x0, t0, intervals, substeps, eps, gamma, p, limits, mode, store, t_out, x_out, u_out,
    # t_samples, stretch, used, fault
    "simulate": (_I, [_P, _D, _L, _I, _D, _D, _P, _P, _I, _I, _P, _P, _P, _P, _P, _P, _P]),
    # B, X0, t0, intervals, substeps, eps, gamma, p, limits, plant_p, noise, effort, mode,
    # store, threads, t_per_member, t_out, x_out, u_out, t_samples, stretch, used, status,
    # fault
    "simulate_batch": (_L, [_L, _P, _D, _L, _I, _D, _D, _P, _P, _P, _P, _P, _I, _I, _I, _I,
                            _P, _P, _P, _P, _P, _P, _P, _P]),
    "coefficients_checked": (_I, [_P, _D, _P, _D, _P]),  # x, t, p, gamma, a
    "controller_size": (ctypes.c_size_t, []),
    # controller, p, gamma, eps, t0, limits
    "controller_init": (_I, [_P, _P, _D, _D, _D, _P]),
    "controller_step": (_I, [_P, _P, _D, _P]),            # controller, x, t, u
    "controller_reset": (None, [_P]),
    "controller_interval": (_I, [_P, _P]),                # controller, out (3 + n)
    "dimensions": (None, [_P]),
}


def bind_library(library: ctypes.CDLL, prefix: str) -> dict:
    """The C API of a loaded library by short name, with its declared signatures."""
    bound = {}
    for short, (restype, argtypes) in C_SIGNATURES.items():
        function = getattr(library, f"{prefix}_{short}")
        function.restype, function.argtypes = restype, argtypes
        bound[short] = function
    return bound


def address(array: np.ndarray | None) -> int | None:
    """The raw address of a contiguous array (None for a missing optional output)."""
    return None if array is None else array.ctypes.data


def _eliminate(A: np.ndarray, y: np.ndarray | None) -> bool:
    """Forward elimination with partial pivoting, in place, over the k columns of A (n x k,
    k <= n) and the right-hand side y (or None); False when a pivot is not above
    SINGULAR_TOL times the largest entry of A or a value is not finite."""
    if not np.all(np.isfinite(A)) or (y is not None and not np.all(np.isfinite(y))):
        return False
    scale = float(np.max(np.abs(A), initial=0.0))
    for k in range(A.shape[1]):
        pivot = k + int(np.argmax(np.abs(A[k:, k])))
        if not abs(A[pivot, k]) > SINGULAR_TOL * scale:
            return False
        if pivot != k:
            A[[k, pivot]] = A[[pivot, k]]
            if y is not None:
                y[[k, pivot]] = y[[pivot, k]]
        factors = A[k + 1:, k] / A[k, k]
        A[k + 1:, k:] -= np.outer(factors, A[k, k:])
        if y is not None:
            y[k + 1:] -= factors * y[k]
    return True


def solve_checked(F: np.ndarray, rhs: np.ndarray) -> np.ndarray | None:
    """Solve F y = rhs by Gaussian elimination with partial pivoting, as the C loop does;
    None when F is singular or ill-conditioned (see :func:`is_singular`) or y not finite."""
    A = np.array(F, dtype=np.float64)
    y = np.array(rhs, dtype=np.float64).reshape(-1)
    if not _eliminate(A, y):
        return None
    for k in range(len(y) - 1, -1, -1):
        y[k] = (y[k] - A[k, k + 1:] @ y[k + 1:]) / A[k, k]
    return y if np.all(np.isfinite(y)) else None


def is_singular(F: np.ndarray) -> bool:
    """The one test of "F is singular or ill-conditioned": a pivot of Gaussian elimination
    with partial pivoting at most SINGULAR_TOL times the largest entry, or a value not
    finite. For a tall n x k matrix (k <= n): whether its columns are dependent."""
    return not _eliminate(np.array(F, dtype=np.float64), None)


class SimulationError(RuntimeError):
    """The closed loop failed: F singular or ill-conditioned, or a state not finite.

    ``time`` is when it happened, ``state`` the last good state there, ``members`` the
    batch members that failed (``None`` for a single run).
    """

    def __init__(self, message: str, time: float | None = None, state=None, members=None):
        super().__init__(message)
        self.time = time
        self.state = None if state is None else np.asarray(state)
        self.members = members


class Basis(dict):
    """The package's BASIS: a dict (fields, brackets, kappa) that notebooks show as a table."""

    def _repr_html_(self) -> str:
        import html

        rows = "".join(f"<tr><th>{html.escape(key)}</th><td>{html.escape(str(value))}</td></tr>"
                       for key, value in self.items())
        return f"<table>{rows}</table>"


class ArgumentError(ValueError):
    """A bad argument to a package function (a ValueError: raised before anything runs)."""


class Trajectory:
    """A simulated solution: ``t`` (N,), ``x`` (N, n), ``u`` (N, m), in mode ``mode``.

    ``u[i]`` is the control applied at ``t[i]`` (the last row continues the last interval);
    in mode ``"gradient"`` there is no control system and ``u`` is NaN. ``t_samples`` (J + 1,)
    are the sampling instants used (the last one is where the run ends) and ``stretch`` (J,)
    each interval's factor c_j (all 1 without limits; under limits interval j lasts
    c_j eps and every control is divided by c_j, DESIGN 1c).
    """

    #: The names of the columns (set by the package that made the trajectory).
    states: tuple = ()
    controls: tuple = ()

    def __init__(self, t, x, u, mode: str, t_samples=None, stretch=None):
        self.t, self.x, self.u, self.mode = t, x, u, mode
        self.t_samples, self.stretch = t_samples, stretch

    def __repr__(self) -> str:
        return (f"Trajectory(mode={self.mode!r}, N={len(self.t)}, "
                f"t=[{self.t[0]:g}, {self.t[-1]:g}], x_final={np.array2string(self.x[-1], precision=6)})")

    def _repr_html_(self) -> str:
        import html

        return f"<code>{html.escape(repr(self))}</code>"

    def columns(self) -> list[str]:
        """The column names of :meth:`to_numpy`: t, the states, u_<control>."""
        states = list(self.states) or [f"x{k}" for k in range(self.x.shape[-1])]
        controls = list(self.controls) or [f"u{k}" for k in range(self.u.shape[-1])]
        return ["t", *states, *(f"u_{name}" for name in controls)]

    def to_numpy(self) -> np.ndarray:
        """One row per time: t, x, u (an array (N, 1 + n + m))."""
        return np.column_stack([self.t, self.x, self.u])

    def to_pandas(self):
        """A pandas DataFrame of :meth:`to_numpy` with :meth:`columns` (needs pandas)."""
        import pandas

        frame = pandas.DataFrame(self.to_numpy(), columns=self.columns())
        frame.attrs["mode"] = self.mode
        return frame

    def plot(self, ax=None):
        """The states against time on ``ax`` (a new figure's axes when None); returns ax."""
        if ax is None:
            import matplotlib.pyplot as plt

            _, ax = plt.subplots(figsize=(7, 4))
        for k, name in enumerate(self.columns()[1:1 + self.x.shape[-1]]):
            ax.plot(self.t, self.x[:, k], linewidth=1.0, label=name)
        ax.set_xlabel("t")
        ax.set_title(f"{self.mode} run")
        ax.legend(fontsize=8, loc="best")
        ax.grid(alpha=0.3)
        return ax


class TrajectoryBatch(Trajectory):
    """Solutions from B initial states: ``t`` (N,), ``x`` (B, N, n), ``u`` (B, N, m) or None.

    Under limits in mode ``"pi"`` every member keeps its own clock: ``t`` is (B, N), members
    that needed fewer intervals are padded with NaN, and ``intervals`` (B,) says how many
    each ran. ``t_samples`` is (B, J + 1) and ``stretch`` (B, J), padded alike.
    """

    def __init__(self, t, x, u, mode: str, t_samples=None, stretch=None, intervals=None):
        super().__init__(t, x, u, mode, t_samples, stretch)
        self.intervals = intervals

    def __repr__(self) -> str:
        return (f"TrajectoryBatch(mode={self.mode!r}, B={self.x.shape[0]}, N={self.x.shape[1]}, "
                f"t=[{np.nanmin(self.t):g}, {np.nanmax(self.t):g}])")


@dataclass(frozen=True)
class Spec:
    """What a runtime needs to know of its model (the generated ``__init__``'s constants)."""

    name: str
    states: list
    controls: list
    time: str
    parameters: dict
    gamma: float
    epsilon: float
    simulation: dict
    fields: tuple        # S1 as indices into the controls
    brackets: tuple      # per bracket entry: (first input, second input) of its dithers
    kappa: tuple
    functions: tuple     # the short names of the CasADi functions
    library: str         # the file name of the compiled library
    limits: dict = field(default_factory=dict)   # control name -> U
    build_key: str = ""                          # what build.key must say (torn imports)
    angles: tuple = ()                           # the 2 pi-periodic states, as indices
    degrees: tuple = ()                          # per bracket entry: 2, or 3 (DESIGN 1b)
    signs: tuple = ()                            # per entry: -1 for [f_i, [f_j, f_i]]
    feedforward: bool = False                    # whether the model has a feedforward


@dataclass(frozen=True)
class _Run:
    """One run's settings, checked (the C loop's run_t)."""

    t0: float
    intervals: int
    substeps: int
    epsilon: float
    gamma: float
    p: np.ndarray        # the parameter vector with one padding entry (C has no empty arrays)
    mode: str
    keep: str
    limits: np.ndarray   # one bound per control (inf for none) and one padding entry

    @property
    def h(self) -> float:
        return self.epsilon / self.substeps

    @property
    def limited(self) -> bool:
        return bool(np.any(np.isfinite(self.limits[:-1])))

    def rows(self, intervals: int | None = None) -> int:
        """Rows of output for ``intervals`` intervals (default: the unlimited run's)."""
        j = self.intervals if intervals is None else intervals
        return {"all": j * self.substeps + 1, "samples": j + 1, "final": 1}[self.keep]


def _finite(value, what: str) -> float:
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ArgumentError(f"{what} must be a number, got {value!r}") from None
    if not math.isfinite(number):
        raise ArgumentError(f"{what} must be finite, got {value!r}")
    return number


#: The smallest epsilon the controllers accept: below it the dithers' amplitudes
#: (eps^-1/2, eps^-2/3) and phases (t / eps) leave the range where a double keeps them
#: meaningful, and the controls come out NaN.
MIN_EPSILON = 1e-9


def _positive(value, default: float, what: str) -> float:
    number = default if value is None else _finite(value, what)
    if number <= 0:
        raise ArgumentError(f"{what} must be positive, got {value!r}")
    if what == "epsilon" and number < MIN_EPSILON:
        raise ArgumentError(f"epsilon must be at least {MIN_EPSILON:g}, got {value!r}")
    return number


class Runtime:
    """The functions of one generated package, over its compiled library or, without one,
    over CasADi's serialized functions."""

    def __init__(self, spec: Spec, folder: Path):
        self.spec = spec
        self._folder = folder
        self._check_build(folder)
        self.n, self.m, self.nb = len(spec.states), len(spec.controls), len(spec.brackets)
        self.kappa = np.asarray(spec.kappa, dtype=np.float64)
        self.cubic = np.asarray(spec.degrees or (2,) * self.nb) == 3
        self.signs = np.asarray(spec.signs or (1,) * self.nb, dtype=np.float64)
        self._library_path = folder / spec.library
        self.c = self._load_library()
        self.compiled = self.c is not None
        self.functions = self._load_functions(folder)
        self._maps: dict = {}  # (function, N) -> its CasADi map over N points

    # -- loading ---------------------------------------------------------------------------

    def _check_build(self, folder: Path) -> None:
        """ImportError when the folder now holds another build than this ``__init__`` (the
        package was regenerated while this process imported it)."""
        try:
            stored = (folder / "build.key").read_text().strip()
        except OSError:
            stored = None
        if self.spec.build_key and stored != self.spec.build_key:
            raise ImportError(f"{folder} changed while it was being imported (another build "
                              "was installed there); import it again")

    def _load_library(self) -> dict | None:
        path = self._library_path
        if not path.exists() and any(self._folder.glob(f"lib{self.spec.name}-*.so")):
            self._check_build(self._folder)  # another build's library: not a missing compiler
            raise ImportError(f"{path.name} is not in {self._folder}, which holds another "
                              "build's library: the package changed while it was being "
                              "imported; import it again")
        if os.environ.get("GRADFLOW_FORCE_FALLBACK") or not path.exists():
            return None
        try:
            bound = bind_library(ctypes.CDLL(str(path)), self.spec.name)
        except (OSError, AttributeError) as error:
            warnings.warn(f"{self.spec.name}: cannot load {path.name} ({error})",
                          RuntimeWarning, stacklevel=4)
            return None
        dimensions = np.zeros(4, dtype=np.intc)
        bound["dimensions"](address(dimensions))
        if tuple(dimensions) != (self.n, self.m, self.nb, len(self.spec.parameters)):
            raise ImportError(f"{path} does not match this package: regenerate it")
        return bound

    def _load_functions(self, folder: Path) -> dict:
        import casadi

        if self.compiled:
            return {short: casadi.external(f"{self.spec.name}_{short}", str(self._library_path))
                    for short in self.spec.functions}
        warnings.warn(f"{self.spec.name}: no compiled library; using CasADi's serialized "
                      "functions, with the time loop in Python (slower)", RuntimeWarning,
                      stacklevel=4)
        functions = {short: casadi.Function.load(str(folder / "functions" / f"{short}.casadi"))
                     for short in self.spec.functions}
        self._check_build(folder)  # the files just read are still this build's
        return functions

    # -- arguments -------------------------------------------------------------------------

    def state(self, x, name: str = "x") -> np.ndarray:
        try:
            array = np.ascontiguousarray(x, dtype=np.float64).reshape(-1)
        except (TypeError, ValueError):
            raise ArgumentError(f"{name} must be {self.n} numbers, got {x!r}") from None
        if not np.all(np.isfinite(array)):
            raise ArgumentError(f"{name} must be {self.n} finite numbers, got {x!r}")
        if array.shape != (self.n,):
            raise ArgumentError(f"{name} must have {self.n} entries "
                                f"({', '.join(self.spec.states)}), got shape {np.shape(x)}")
        return array

    def params(self, params) -> np.ndarray:
        """The parameter vector in model order, with one padding entry for C."""
        values = dict(self.spec.parameters)
        for key, value in (params or {}).items():
            if key not in values:
                raise ArgumentError(f"unknown parameter {key!r}; the parameters are "
                                    f"{list(self.spec.parameters) or 'none'}")
            values[key] = _finite(value, f"parameter {key}")
        return np.array(list(values.values()) + [0.0], dtype=np.float64)

    def call(self, short: str, *args) -> np.ndarray:
        return np.array(self.functions[short](*args), dtype=np.float64)

    def fault(self, status: int, time: float, state) -> SimulationError:
        described = ", ".join(f"{name} = {value:.6g}"
                              for name, value in zip(self.spec.states, state))
        return SimulationError(f"{STATUS[status]} at {self.spec.time} = {time:.6g} "
                               f"(state {described})", time=time, state=state)

    # -- the model's functions -------------------------------------------------------------
    #
    # Each takes one state (n,) and a time, or a stack of states (N, n) with one time or N
    # times (N,), and then returns the stacked result (N, ...) through CasADi's map.

    def points(self, x, t, name: str = "x"):
        """(states, times, stacked): one state (n,) and a float, or (N, n) and (N,)."""
        try:
            array = np.ascontiguousarray(x, dtype=np.float64)
        except (TypeError, ValueError):
            raise ArgumentError(f"{name} must be {self.n} numbers or a stack (N, {self.n}), "
                                f"got {x!r}") from None
        if array.ndim < 2:
            return self.state(array, name), _finite(t, "t"), False
        if array.ndim != 2 or array.shape[1] != self.n or not len(array):
            raise ArgumentError(f"a stack of {name} must have shape (N, {self.n}), got "
                                f"{array.shape}")
        if not np.all(np.isfinite(array)):
            raise ArgumentError(f"{name} must hold finite numbers")
        try:
            times = np.broadcast_to(np.asarray(t, dtype=np.float64), (len(array),)).copy()
        except (TypeError, ValueError):
            raise ArgumentError(f"t must be one number or {len(array)} numbers (one per "
                                f"state), got shape {np.shape(t)}") from None
        if not np.all(np.isfinite(times)):
            raise ArgumentError("t must hold finite numbers")
        return array, times, True

    def _mapped(self, short: str, count: int):
        key = (short, count)
        if key not in self._maps:
            if len(self._maps) > 64:
                self._maps.clear()
            self._maps[key] = self.functions[short].map(count)
        return self._maps[key]

    def evaluate(self, short: str, x, t, p: np.ndarray, shape: tuple, name: str = "x",
                 *extra) -> np.ndarray:
        """A model function at one point (result ``shape``) or a stack (N, *shape)."""
        x, t, stacked = self.points(x, t, name)
        if not stacked:
            return self.call(short, x, t, p, *extra).reshape(shape)
        count = len(x)
        out = np.asarray(self._mapped(short, count)(x.T, t[None, :], p, *extra),
                         dtype=np.float64)
        rows = shape[0] if shape else 1
        return out.reshape(rows, count, -1).transpose(1, 0, 2).reshape((count, *shape))

    def vector_fields(self, x, t: float = 0.0, params: dict | None = None) -> np.ndarray:
        """The fields as an array (n, m): column k is f_k(x, t)."""
        return self.evaluate("vector_fields", x, t, self.params(params)[:-1], (self.n, self.m))

    def brackets(self, x, t: float = 0.0, params: dict | None = None) -> np.ndarray:
        """The basis brackets [f_j1, f_j2](x, t) as an array (n, |S2|), in BASIS order."""
        return self.evaluate("brackets", x, t, self.params(params)[:-1], (self.n, self.nb))

    def F(self, x, t: float = 0.0, params: dict | None = None) -> np.ndarray:
        """F(x, t) = (f_i, i in S1 | [f_j1, f_j2], (j1, j2) in S2), an array (n, n)."""
        return self.evaluate("F", x, t, self.params(params)[:-1], (self.n, self.n))

    def potential(self, x, t: float = 0.0, params: dict | None = None):
        """P(x, t): a float, or an array (N,) for a stack."""
        value = self.evaluate("potential", x, t, self.params(params)[:-1], ())
        return float(value) if value.ndim == 0 else value

    def target(self, t: float = 0.0, params: dict | None = None) -> np.ndarray:
        """x*(t), the declared target (NaN where the model declares none): an array (n,), or
        (N, n) for N times. It moves when the model's target depends on time or parameters."""
        p = self.params(params)[:-1]
        try:
            times = np.asarray(t, dtype=np.float64)
        except (TypeError, ValueError):
            raise ArgumentError(f"t must be a number or an array of numbers, got {t!r}") from None
        if times.ndim == 0:
            return self.call("target", _finite(t, "t"), p).reshape(self.n)
        times = times.reshape(-1)
        if not len(times) or not np.all(np.isfinite(times)):
            raise ArgumentError("t must be one finite number or a non-empty array of them")
        return np.asarray(self._mapped("target", len(times))(times[None, :], p),
                          dtype=np.float64).T.reshape(len(times), self.n)

    def gradient(self, x, t: float = 0.0, params: dict | None = None) -> np.ndarray:
        """grad_x P(x, t), an array (n,)."""
        return self.evaluate("gradient", x, t, self.params(params)[:-1], (self.n,))

    def coefficients(self, x, t: float = 0.0, params: dict | None = None,
                     gamma: float | None = None) -> np.ndarray:
        """a(x, t) = -gamma F(x, t)^-1 grad_x P(x, t), one entry per column of F (paper eq. (5)).

        Raises SimulationError where F is singular or ill-conditioned (for a stack: at the
        first such row).
        """
        x, t, stacked = self.points(x, t)
        p = self.params(params)
        gamma = _positive(gamma, self.spec.gamma, "gamma")
        if not stacked:
            return self._coefficients(x, t, p, gamma)
        return np.array([self._coefficients(row, time, p, gamma) for row, time in zip(x, t)])

    def _coefficients(self, x: np.ndarray, t: float, p: np.ndarray, gamma: float):
        if self.compiled:
            a = np.empty(self.n)
            status = self.c["coefficients_checked"](address(x), t, address(p), gamma,
                                                    address(a))
        else:
            status, a = self._solve(x, t, p, gamma)
        if status:
            raise self.fault(status, t, x)
        return a

    def control(self, x, t: float = 0.0, params: dict | None = None,
                gamma: float | None = None, epsilon: float | None = None) -> np.ndarray:
        """The classical feedback u^eps(a(x, t), t), an array (m,) (paper eqs. (4), (6))."""
        epsilon = _positive(epsilon, self.spec.epsilon, "epsilon")
        a = self.coefficients(x, t, params, gamma)  # raises where F is singular
        _, t, _ = self.points(x, t)
        return self._law(a, t, t, self.params(params), epsilon)

    def control_law(self, a, t: float, t_sample: float, epsilon: float | None = None,
                    params: dict | None = None) -> np.ndarray:
        """u^eps(a, t) with a frozen at the sampling instant ``t_sample`` (the dithers' phase
        runs from it), an array (m,): the law a user integrating pi_eps in their own solver
        needs. ``a`` has one entry per column of F, as :func:`coefficients` returns it; a
        stack (N, n) with times (N,) gives (N, m)."""
        a, t, stacked = self.points(a, t, "a")
        epsilon = _positive(epsilon, self.spec.epsilon, "epsilon")
        if stacked:
            t_sample = np.broadcast_to(np.asarray(t_sample, dtype=np.float64), t.shape)
            if not np.all(np.isfinite(t_sample)):
                raise ArgumentError("t_sample must hold finite numbers")
        else:
            t_sample = _finite(t_sample, "t_sample")
        return self._law(a, t, t - t_sample, self.params(params), epsilon)

    def _law(self, a, t, tau, p: np.ndarray, epsilon: float) -> np.ndarray:
        """control_law at checked arguments (one point, or a stack with times (N,))."""
        if np.ndim(a) == 1:
            return self.call("control_law", a, t, tau, p[:-1], epsilon).reshape(self.m)
        out = np.asarray(self._mapped("control_law", len(a))(
            a.T, np.asarray(t)[None, :], np.asarray(tau)[None, :], p[:-1], epsilon))
        return out.T.copy()

    def limits(self, limits) -> np.ndarray:
        """The bound per control (inf for none) and one padding entry, from ``limits`` (a
        dict naming controls; None: the model's :data:`LIMITS`; {}: none)."""
        chosen = self.spec.limits if limits is None else limits
        if not isinstance(chosen, dict):
            raise ArgumentError(f"limits must be a dict of control names to bounds, got "
                                f"{limits!r}")
        bounds = np.full(self.m + 1, np.inf)
        for key, value in chosen.items():
            if key not in self.spec.controls:
                raise ArgumentError(f"limits: unknown control {key!r}; the controls are "
                                    f"{list(self.spec.controls)}")
            bounds[self.spec.controls.index(key)] = _positive(value, None, f"limits[{key!r}]")
        return bounds

    # -- simulation ------------------------------------------------------------------------

    def run(self, t0, t_final, epsilon, gamma, substeps, mode, keep, params, limits) -> _Run:
        """Check a run's settings (defaults from the model's ``simulation``)."""
        simulation = self.spec.simulation
        if mode not in MODES:
            raise ArgumentError(f"mode must be one of {MODES}, got {mode!r}")
        if keep not in KEEP:
            raise ArgumentError(f"keep must be one of {KEEP}, got {keep!r}")
        t0 = _finite(simulation["t0"] if t0 is None else t0, "t0")
        t_final = _finite(simulation["t_final"] if t_final is None else t_final, "t_final")
        epsilon = _positive(epsilon, self.spec.epsilon, "epsilon")
        gamma = _positive(gamma, self.spec.gamma, "gamma")
        substeps = simulation["substeps"] if substeps is None else substeps
        if isinstance(substeps, bool) or int(substeps) != substeps or substeps < 1:
            raise ArgumentError(f"substeps must be a whole number >= 1, got {substeps!r}")
        if t_final < t0:
            raise ArgumentError(f"t_final = {t_final:g} is before t0 = {t0:g}")
        if substeps > MAX_SUBSTEPS:
            raise ArgumentError(f"substeps = {substeps} is more than {MAX_SUBSTEPS} (the "
                                "dither table holds 2 substeps + 1 rows)")
        count = (t_final - t0) / epsilon
        if not math.isfinite(count) or count * int(substeps) > MAX_STEPS:
            raise ArgumentError(f"(t_final - t0) / eps = {count:.3g} intervals of {substeps} "
                                f"steps is more than {MAX_STEPS} steps")
        intervals = int(round(count))
        kappa_max = max((k * (2 if cubic else 1) for k, cubic in zip(self.spec.kappa, self.cubic)),
                        default=0)
        if mode != "gradient" and self.nb and substeps < 8 * kappa_max:
            warnings.warn(f"{self.spec.name}: the step eps/{substeps} is coarse for the fastest "
                          f"dither (kappa = {kappa_max}); use substeps >= {8 * kappa_max}",
                          RuntimeWarning, stacklevel=4)
        return _Run(t0, intervals, int(substeps), epsilon, gamma, self.params(params), mode,
                    keep, self.limits(limits))

    def simulate(self, x0=None, t0: float | None = None, t_final: float | None = None, *,
                 mode: str = "pi", params: dict | None = None, gamma: float | None = None,
                 epsilon: float | None = None, substeps: int | None = None,
                 keep: str = "all", limits: dict | None = None) -> Trajectory:
        """Integrate the closed loop with fixed-step RK4, h = eps / substeps, in compiled code.

        mode ``"pi"``: the pi_eps-solution (a and sign(a) frozen at the sampling instants);
        ``"classical"``: a evaluated at (x(t), t); ``"gradient"``: xdot = -gamma grad_x P.
        intervals = round((t_final - t0) / eps); N = intervals * substeps + 1 rows with
        ``keep="all"`` (``t[::substeps]`` are the sampling instants), intervals + 1 with
        ``"samples"``, 1 with ``"final"``. Defaults come from :data:`SIMULATION`.

        ``limits`` (default :data:`LIMITS`; ``{}`` for none) bounds |u_k| by local time
        scaling (DESIGN 1c): in mode ``"pi"`` interval j lasts c_j eps and the run ends at the
        first sampling instant at or after the unlimited run's end (so it may have fewer
        rows); classical and gradient runs keep the time grid and run their dither clock
        1/c(x, t) times slower. Raises SimulationError naming the time and state if F turns
        singular or a state becomes NaN/Inf.
        """
        x0 = self.state(self.spec.simulation["x0"] if x0 is None else x0, "x0")
        run = self.run(t0, t_final, epsilon, gamma, substeps, mode, keep, params, limits)
        rows = run.rows()
        self._check_output(rows, 1, keep)
        t, x, u = np.empty(rows), np.empty((rows, self.n)), np.empty((rows, self.m))
        t_samples, stretch = np.empty(run.intervals + 1), np.empty(run.intervals + 1)
        used, fault = np.zeros(1, dtype=np.int_), np.empty(self.n + 1)
        if self.compiled:
            status = self.c["simulate"](
                address(x0), run.t0, run.intervals, run.substeps, run.epsilon, run.gamma,
                address(run.p), address(run.limits), MODES.index(mode), KEEP.index(keep),
                address(t), address(x), address(u), address(t_samples), address(stretch),
                address(used), address(fault))
        else:
            status = _Loop(self, run).integrate(x0, t, x, u, fault, t_samples, stretch, used)
        if status:
            raise self.fault(status, float(fault[0]), fault[1:])
        j = int(used[0])
        rows = run.rows(j)
        return self._named(Trajectory(t[:rows], x[:rows], u[:rows], mode, t_samples[:j + 1],
                                      stretch[:j]))

    def _named(self, trajectory: Trajectory) -> Trajectory:
        trajectory.states, trajectory.controls = tuple(self.spec.states), tuple(self.spec.controls)
        return trajectory

    def simulate_batch(self, X0, t0: float | None = None, t_final: float | None = None, *,
                       mode: str = "pi", params: dict | None = None,
                       gamma: float | None = None, epsilon: float | None = None,
                       substeps: int | None = None, threads: int | None = None,
                       keep: str = "all", controls: bool = True,
                       limits: dict | None = None, plant_params: dict | None = None,
                       noise=None, failures: str = "raise") -> TrajectoryBatch:
        """Simulate from every row of X0 (B, n) on ``threads`` threads (default: all cores).

        The threads run inside the compiled code, which releases the GIL. Returns ``t`` (N,),
        ``x`` (B, N, n) and ``u`` (B, N, m) (``None`` with ``controls=False``, to save memory);
        under limits in mode ``"pi"`` each member has its own clock (see
        :class:`TrajectoryBatch`). Raises SimulationError listing the members that failed.

        Robustness studies (mode ``"pi"`` only): ``plant_params`` overrides some of the
        parameters for the plant only (the controller keeps ``params``: a model mismatch);
        ``noise`` (B, intervals, n) is added to the state the controller samples at each
        sampling instant (measurement errors; the plant integrates the true state).

        ``failures="keep"`` returns instead of raising when members fail: the batch's
        ``status`` (B,) holds each member's code (0 ok, see :data:`STATUS`), ``failure_time``
        (B,) the time of failure (NaN for ok), and a failed member's rows after its failure
        are NaN.
        """
        if failures not in ("raise", "keep"):
            raise ArgumentError(f"failures must be 'raise' or 'keep', got {failures!r}")
        X0 = np.ascontiguousarray(X0, dtype=np.float64)
        if X0.ndim != 2 or X0.shape[1] != self.n:
            raise ArgumentError(f"X0 must have shape (B, {self.n}), got {X0.shape}")
        if not np.all(np.isfinite(X0)):
            raise ArgumentError("X0 must hold finite numbers")
        run = self.run(t0, t_final, epsilon, gamma, substeps, mode, keep, params, limits)
        threads = min(os.cpu_count() or 1, MAX_THREADS) if threads is None else threads
        if isinstance(threads, bool) or int(threads) != threads or not 1 <= threads <= MAX_THREADS:
            raise ArgumentError(f"threads must be a whole number from 1 to {MAX_THREADS}, "
                                f"got {threads!r}")
        own_clock = run.limited and mode == "pi"
        B, rows, J = X0.shape[0], run.rows(), run.intervals
        if B == 0:
            raise ArgumentError("X0 holds no initial state: give at least one row")
        self._check_output(rows, B, keep)
        t = np.full((B, rows) if own_clock else rows, np.nan)
        x = np.full((B, rows, self.n), np.nan)
        u = np.full((B, rows, self.m), np.nan) if controls else None
        t_samples, stretch = np.full((B, J + 1), np.nan), np.full((B, J + 1), np.nan)
        used = np.zeros(B, dtype=np.int_)
        status, fault = np.zeros(B, dtype=np.intc), np.empty((B, self.n + 1))
        plant, noise = self._robustness(run, B, params, plant_params, noise)
        effort = np.zeros((B, self.m + 1))
        if self.compiled:
            self.c["simulate_batch"](
                B, address(X0), run.t0, run.intervals, run.substeps, run.epsilon, run.gamma,
                address(run.p), address(run.limits), address(plant), address(noise),
                address(effort), MODES.index(mode), KEEP.index(keep),
                int(threads), int(own_clock), address(t), address(x), address(u),
                address(t_samples), address(stretch), address(used), address(status),
                address(fault))
        else:
            loop, scratch = _Loop(self, run, plant), np.empty((rows, self.m))
            for b in range(B):
                loop.noise = None if noise is None else noise[b]
                loop.effort = effort[b]
                status[b] = loop.integrate(X0[b], t[b] if own_clock else t, x[b],
                                           scratch if u is None else u[b], fault[b],
                                           t_samples[b], stretch[b], used[b:b + 1])
        members = [int(b) for b in np.flatnonzero(status)]
        if members and failures == "raise":
            first = members[0]
            error = self.fault(int(status[first]), float(fault[first, 0]), fault[first, 1:])
            raise SimulationError(
                f"{len(members)} of {B} batch members failed (members {members[:10]}"
                f"{'...' if len(members) > 10 else ''}); member {first}: {error}",
                time=error.time, state=error.state, members=members)
        longest = int(used.max(initial=0)) if not members else run.intervals
        rows = run.rows(longest)
        batch = self._named(TrajectoryBatch(
            t[..., :rows], x[:, :rows], None if u is None else u[:, :rows], mode,
            t_samples[:, :longest + 1], stretch[:, :longest], used.copy()))
        batch.status = status.astype(int)
        # max |u_k| and the integral of |u|^2 over every RK4 step, whatever ``keep`` is
        batch.max_abs_u = np.full((B, self.m), np.nan) if mode == "gradient" else effort[:, :-1]
        batch.control_energy = effort[:, -1].copy()
        batch.failure_time = np.where(status != OK, fault[:, 0], np.nan)
        return batch

    def _robustness(self, run: _Run, members: int, params, plant_params, noise):
        """The plant's parameter vector and the noise array (each None when not asked)."""
        if (plant_params is not None or noise is not None) and run.mode != "pi":
            raise ArgumentError("plant_params and noise are for pi_eps runs (mode='pi'): the "
                                "controller samples the state at the sampling instants")
        plant = None
        if plant_params is not None:
            if not isinstance(plant_params, dict):
                raise ArgumentError(f"plant_params must be a dict, got {plant_params!r}")
            plant = self.params({**(params or {}), **plant_params})
        if noise is not None:
            try:
                noise = np.ascontiguousarray(noise, dtype=np.float64)
            except (TypeError, ValueError):
                raise ArgumentError("noise must be an array of numbers") from None
            shape = (members, run.intervals, self.n)
            if noise.shape != shape:
                raise ArgumentError(f"noise must have shape {shape} (members, intervals, "
                                    f"states), got {noise.shape}")
            if not np.all(np.isfinite(noise)):
                raise ArgumentError("noise must hold finite numbers")
        return plant, noise

    def _check_output(self, rows: int, members: int, keep: str) -> None:
        """Refuse, before allocating, a run whose outputs would not fit MAX_OUTPUT_BYTES."""
        size = 8.0 * rows * members * (1 + self.n + self.m)
        if size > MAX_OUTPUT_BYTES:
            hint = ' (keep="samples" or keep="final" keeps fewer rows)' if keep != "final" else ""
            raise ArgumentError(f"the run's outputs would take {size / 2 ** 30:.1f} GiB, more "
                                f"than {MAX_OUTPUT_BYTES / 2 ** 30:g} GiB{hint}")

    def _solve(self, x: np.ndarray, t: float, p: np.ndarray, gamma: float):
        """(status, a): the C loop's solve_coefficients over the serialized functions."""
        F, g = (np.asarray(v, dtype=np.float64) for v in
                self.functions["sampling"](x[:self.n], t, p[:-1]))
        if not (np.all(np.isfinite(F)) and np.all(np.isfinite(g))):
            return NONFINITE, None
        F = F.reshape(self.n, self.n, order="F")
        a = solve_checked(F, -gamma * g.reshape(-1))
        if a is None:  # as C: an F that passes the pivot test overflowed a instead
            return (SINGULAR if is_singular(F) else NONFINITE), None
        return OK, a

    def _feedforward(self, t: float, p: np.ndarray) -> np.ndarray | None:
        """The feedforward at t (None for a model without one), as C's feedforward_at."""
        if not self.spec.feedforward:
            return None
        return self.call("feedforward", t, p[:-1]).reshape(self.m)


class _Frozen:
    """u^eps(a, t) with a frozen, split into its parts that do not change (C's frozen_t),
    stretched ``stretch`` times under limits."""

    def __init__(self, runtime: Runtime, a: np.ndarray, epsilon: float):
        spec = runtime.spec
        self.slow = np.zeros(runtime.m)
        np.add.at(self.slow, list(spec.fields), a[:len(spec.fields)])
        c = a[len(spec.fields):]
        kappa, cubic = runtime.kappa, runtime.cubic
        square = 2.0 * np.sqrt(np.abs(c) * math.pi * kappa / epsilon)
        cube = np.cbrt(32 * math.pi ** 2 * kappa * kappa * np.abs(c) / (epsilon * epsilon))
        self.amp_cos = np.where(cubic, cube, square * np.sign(c))
        self.amp_sin = np.where(cubic, -cube * np.sign(runtime.signs * c), square)
        self.j1 = [j1 for j1, _ in spec.brackets]
        self.j2 = [j2 for _, j2 in spec.brackets]
        self.stretch = 1.0

    def bound(self, feedforward_bound: np.ndarray | None) -> np.ndarray:
        """The largest |u_k| the unstretched law can reach, per input (DESIGN 1c)."""
        bound = np.abs(self.slow) + (0.0 if feedforward_bound is None else feedforward_bound)
        np.add.at(bound, self.j1, np.abs(self.amp_cos))
        np.add.at(bound, self.j2, np.abs(self.amp_sin))
        return bound

    def limit(self, limits: np.ndarray, feedforward_bound: np.ndarray | None) -> None:
        """c = max(1, max_k bound_k / U_k): the stretch that keeps every |u_k| <= U_k."""
        self.stretch = max(1.0, float(np.max(self.bound(feedforward_bound) / limits[:-1])))

    def controls(self, cosines: np.ndarray, sines: np.ndarray,
                 feedforward: np.ndarray | None = None) -> np.ndarray:
        u = self.slow.copy() if feedforward is None else self.slow + feedforward
        np.add.at(u, self.j1, self.amp_cos * cosines)
        np.add.at(u, self.j2, self.amp_sin * sines)
        return u if self.stretch == 1.0 else u * (1.0 / self.stretch)


def _dithers(runtime: Runtime, tau, epsilon: float):
    """The dithers at phase time tau, as C's dithers: cos(2 pi kappa tau / eps) and the
    second component, the sine (degree 2) or cos(4 pi kappa tau / eps) (degree 3), each
    phase reduced to one turn by fmod."""
    kappa = runtime.kappa
    turns = np.fmod(kappa * tau / epsilon, 1.0)
    doubled = np.fmod(2.0 * kappa * tau / epsilon, 1.0)
    second = np.where(runtime.cubic, np.cos(2 * math.pi * doubled), np.sin(2 * math.pi * turns))
    return np.cos(2 * math.pi * turns), second


class _Loop:
    """The C loop (``integrate_pi``, ``integrate_continuous`` in loop.c.j2) in Python over the
    serialized functions."""

    def __init__(self, runtime: Runtime, run: _Run, plant_p: np.ndarray | None = None):
        self.rt, self.run = runtime, run
        self.p = run.p[:-1]
        self.plant_p = self.p if plant_p is None else plant_p[:-1]  # the pi_eps plant's
        self.noise = None  # (intervals, n) added to the sampled states, or None
        self.effort = None  # (m + 1): max |u_k| and the integral of |u|^2, or None
        # The dither table: the dithers at tau_i = i h / 2 after a sampling instant.
        stages = (0.5 * run.epsilon / run.substeps * np.arange(2 * run.substeps + 1))[:, None]
        self.cosines, self.sines = _dithers(runtime, stages, run.epsilon)

    def account(self, u: np.ndarray, h: float) -> None:
        """C's account: the effort of one step from its starting control."""
        if self.effort is not None:
            with np.errstate(invalid="ignore"):
                self.effort[:-1] = np.where(np.abs(u) > self.effort[:-1], np.abs(u),
                                            self.effort[:-1])
            self.effort[-1] += float(np.sum(u * u)) * h

    def limit(self, frozen: _Frozen, feedforward) -> None:
        if self.run.limited:
            bound = None if feedforward is None else np.max(np.abs(feedforward), axis=0)
            frozen.limit(self.run.limits, bound)

    def sample(self, x, t, theta):
        """(status, frozen, feedforward rows along the schedule from theta), as C's sample."""
        rt, run = self.rt, self.run
        status, a = rt._solve(x, t, run.p, run.gamma)
        if status:
            return status, None, None
        frozen = _Frozen(rt, a, run.epsilon)
        feedforward = None
        if rt.spec.feedforward:
            feedforward = np.array([rt._feedforward(theta + 0.5 * run.h * i, run.p)
                                    for i in range(2 * run.substeps + 1)])
        self.limit(frozen, feedforward)
        return OK, frozen, feedforward

    def stage_controls(self, frozen, feedforward, i):
        return frozen.controls(self.cosines[i], self.sines[i],
                               None if feedforward is None else feedforward[i])

    def rhs(self, y, t):
        """(status, ydot, u, stretch) of the classical solution or the gradient flow at
        (y, t), y = (x, tau), as C's rhs."""
        rt, run = self.rt, self.run
        tau = y[-1] if run.limited else t
        ydot = np.empty(rt.n + 1)
        stretch, frozen, feedforward = 1.0, None, None
        if run.mode == "classical" or run.limited:
            status, a = rt._solve(y, t, run.p, run.gamma)
            if status:
                return status, None, None, None
            frozen = _Frozen(rt, a, run.epsilon)
            feedforward = rt._feedforward(tau, run.p)
            self.limit(frozen, None if feedforward is None else feedforward[None, :])
            stretch = frozen.stretch
        ydot[-1] = 1.0 / stretch
        if run.mode == "gradient":
            ydot[:-1] = -run.gamma * rt.call("gradient", y[:-1], t, self.p).reshape(-1) / stretch
            return OK, ydot, np.full(rt.m, np.nan), stretch
        u = frozen.controls(*_dithers(rt, tau, run.epsilon), feedforward)
        ydot[:-1] = rt.call("field_action", y[:-1], t, self.p, u).reshape(-1)
        return OK, ydot, u, stretch

    def dopri_attempt(self, y, t, dt, k0):
        """(status, next, (k, u, stretch) at the end, error): C's dopri_attempt."""
        k = [k0]
        for i in range(1, 6):
            stage = y + dt * sum(DP_A[i][j] * k[j] for j in range(i))
            status, slope, _, _ = self.rhs(stage, t + DP_C[i] * dt)
            if status:
                return status, None, None, None
            k.append(slope)
        following = y + dt * sum(DP_B[j] * k[j] for j in range(6))
        status, k_end, u_end, c_end = self.rhs(following, t + dt)
        if status:
            return status, None, None, None
        k.append(k_end)
        estimate = np.abs(dt * sum(DP_E[j] * k[j] for j in range(7)))
        scale = CLASSICAL_ATOL + CLASSICAL_RTOL * np.maximum(np.abs(y), np.abs(following))
        ratios = estimate / scale
        error = math.nan if np.any(np.isnan(ratios)) else float(np.max(ratios))
        return OK, following, (k_end, u_end, c_end), error

    def continuous_step(self, y, t, slope):
        """(status, y at t + h, slope there): C's continuous_step (error-controlled
        Dormand-Prince 5(4) sub-steps through one grid step)."""
        h = self.run.h
        done, dt, last, now = 0.0, h, False, y
        while not last:
            last = dt >= h - done
            if last:
                dt = h - done
            status, trial, end, error = self.dopri_attempt(now, t + done, dt, slope[0])
            if status:
                return status, None, None
            factor = 0.9 * error ** -0.2 if error > 0.0 else 5.0
            factor = min(factor, 5.0) if factor >= 0.2 else 0.2
            if error <= 1.0 or dt <= SMALLEST_SUBSTEP * h:
                done, now, slope = done + dt, trial, end
            else:
                last = False
            dt *= factor
        return OK, now, slope

    def integrate(self, x0, t_out, x_out, u_out, fault, t_samples, stretch, used) -> int:
        """Fill the outputs as the C loop does; returns its status (fault: time, state)."""
        if self.run.mode == "pi":
            return self.integrate_pi(x0, t_out, x_out, u_out, fault, t_samples, stretch, used)
        return self.integrate_continuous(x0, t_out, x_out, u_out, fault, t_samples, stretch,
                                         used)

    def keeps(self, s: int) -> bool:
        return self.run.keep == "all" or (self.run.keep == "samples" and s == 0)

    def integrate_pi(self, x0, t_out, x_out, u_out, fault, t_samples, stretch, used) -> int:
        rt, run = self.rt, self.run
        x, row, elapsed = np.array(x0, dtype=np.float64), 0, 0.0
        t_end = run.t0 + run.intervals * run.epsilon
        frozen = feedforward = None
        j = 0
        for j in range(run.intervals + 1):
            tj = run.t0 + elapsed * run.epsilon
            if j == run.intervals or (run.limited and tj >= t_end - 1e-9 * run.epsilon):
                break
            measured = x if self.noise is None else x + self.noise[j]
            status, frozen, feedforward = self.sample(measured, tj, run.t0 + j * run.epsilon)
            if status:
                return _failed(fault, status, tj, x)
            h = frozen.stretch * run.h
            t_samples[j], stretch[j] = tj, frozen.stretch
            for s in range(run.substeps):
                t = tj + s * h
                u = self.stage_controls(frozen, feedforward, 2 * s)
                u2 = self.stage_controls(frozen, feedforward, 2 * s + 1)
                u4 = self.stage_controls(frozen, feedforward, 2 * s + 2)
                following = rt.call("step_pi", x, t, h, self.plant_p, u, u2, u4).reshape(-1)
                self.account(u, h)
                if self.keeps(s):
                    t_out[row], x_out[row], u_out[row] = t, x, u
                    row += 1
                if not np.all(np.isfinite(following)):
                    return _failed(fault, NONFINITE, t + h, x)
                x = following
            elapsed += frozen.stretch
        tj = run.t0 + elapsed * run.epsilon
        if j == 0:
            status, frozen, feedforward = self.sample(x, tj, run.t0)
            if status:
                return _failed(fault, status, tj, x)
        row = 0 if run.keep == "final" else row
        t_out[row], x_out[row] = tj, x
        u_out[row] = self.stage_controls(frozen, feedforward, 2 * run.substeps if j else 0)
        t_samples[j], used[0] = tj, j
        return OK

    def integrate_continuous(self, x0, t_out, x_out, u_out, fault, t_samples, stretch,
                             used) -> int:
        rt, run, h = self.rt, self.run, self.run.h
        y, row = np.append(np.asarray(x0, dtype=np.float64), run.t0), 0
        t_end = run.t0 + run.intervals * run.epsilon
        fused = run.mode == "gradient" and not run.limited
        slope = (None, np.full(rt.m, np.nan), 1.0)
        if not fused:
            status, k, u, c = self.rhs(y, run.t0)
            if status:
                return _failed(fault, status, run.t0, y[:-1])
            slope = (k, u, c)
        for j in range(run.intervals):
            tj = run.t0 + j * run.epsilon
            for s in range(run.substeps):
                t = tj + s * h
                if s == 0:
                    t_samples[j], stretch[j] = t, slope[2]
                if self.keeps(s):
                    t_out[row], x_out[row], u_out[row] = t, y[:-1], slope[1]
                    row += 1
                self.account(slope[1], h)
                if fused:
                    status = OK
                    following = np.append(rt.call("step_gradient", y[:-1], t, h, self.p,
                                                  run.gamma).reshape(-1), t + h)
                else:
                    status, following, slope = self.continuous_step(y, t, slope)
                if status:
                    return _failed(fault, status, t, y[:-1])
                if not np.all(np.isfinite(following[:-1])):
                    return _failed(fault, NONFINITE, t + h, y[:-1])
                y = following
        row = 0 if run.keep == "final" else row
        t_out[row], x_out[row], u_out[row] = t_end, y[:-1], slope[1]
        t_samples[run.intervals], used[0] = t_end, run.intervals
        return OK


def _failed(fault: np.ndarray, status: int, t: float, state) -> int:
    fault[0], fault[1:] = t, state
    return status


#: The classical solution's error control (C's CLASSICAL_RTOL, CLASSICAL_ATOL,
#: SMALLEST_SUBSTEP) and the Dormand-Prince 5(4) tableau.
CLASSICAL_RTOL, CLASSICAL_ATOL, SMALLEST_SUBSTEP = 1e-11, 1e-13, 1e-9
DP_C = (0.0, 0.2, 0.3, 0.8, 8.0 / 9.0, 1.0, 1.0)
DP_A = ((), (0.2,), (3.0 / 40.0, 9.0 / 40.0), (44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0),
        (19372.0 / 6561.0, -25360.0 / 2187.0, 64448.0 / 6561.0, -212.0 / 729.0),
        (9017.0 / 3168.0, -355.0 / 33.0, 46732.0 / 5247.0, 49.0 / 176.0, -5103.0 / 18656.0))
DP_B = (35.0 / 384.0, 0.0, 500.0 / 1113.0, 125.0 / 192.0, -2187.0 / 6784.0, 11.0 / 84.0)
DP_E = (71.0 / 57600.0, 0.0, -71.0 / 16695.0, 71.0 / 1920.0, -17253.0 / 339200.0,
        22.0 / 525.0, -1.0 / 40.0)


#: How far before a sampling instant a call still samples, in units of eps (a controller
#: ticking at k * dt must not fall a tick late because k * dt is one ulp short).
SAMPLE_TOLERANCE = 1e-9


class SampledController:
    """``ctrl(x, t) -> u`` for a robot's own loop (the pi_eps feedback).

    a is recomputed at each sampling instant t_j, from the state given at the first call at
    or after t_j (within 1e-9 eps; evaluated at that call's time); between sampling instants
    the control is u^eps(a, t) with a frozen and the dithers' phase running from t_j. Without
    limits t_j = t0 + j eps; under ``limits`` (default :data:`LIMITS`) interval j lasts c_j eps
    and every control is divided by c_j (DESIGN 1c). Time must not go backwards: call
    ``reset()`` to start over. ``a``, ``t_sample``, ``next_sample`` and ``stretch`` describe
    the current interval. Angles (:data:`ANGLES`) may be measured in any branch (atan2's
    (-pi, pi]): each call unwraps them against the previous call. The same controller exists in the generated C
    (``<name>_controller_step``) for firmware.
    """

    #: Set by the generated package's subclass.
    runtime: Runtime

    def __init__(self, params: dict | None = None, gamma: float | None = None,
                 epsilon: float | None = None, t0: float = 0.0, limits: dict | None = None):
        rt = self.runtime
        self.params = dict(params or {})
        self._p = rt.params(params)
        self.gamma = _positive(gamma, rt.spec.gamma, "gamma")
        self.epsilon = _positive(epsilon, rt.spec.epsilon, "epsilon")
        self.t0 = _finite(t0, "t0")
        self.limits = rt.limits(limits)
        if rt.compiled:
            self._state = ctypes.create_string_buffer(rt.c["controller_size"]())
            status = rt.c["controller_init"](self._state, address(self._p), self.gamma,
                                             self.epsilon, self.t0, address(self.limits))
            if status:
                raise ArgumentError(f"the controller refused its settings: {STATUS[status]}")
        self.reset()

    def reset(self) -> None:
        """Forget the frozen coefficients: the next call samples again."""
        if self.runtime.compiled:
            self.runtime.c["controller_reset"](self._state)
        self._frozen, self._a, self._j, self._elapsed = None, None, 0, 0.0
        self._t_sample = self._t_next = math.nan
        self._t_last, self._last = -math.inf, None

    def _interval(self) -> tuple | None:
        """(t_sample, next sample, stretch, a) of the current interval, None before the first
        sample: the C controller's own (it samples and unwraps by itself), or the Python
        one's."""
        rt = self.runtime
        if rt.compiled:
            out = np.empty(3 + rt.n)
            if not rt.c["controller_interval"](self._state, address(out)):
                return None
            return float(out[0]), float(out[1]), float(out[2]), out[3:]
        if self._frozen is None:
            return None
        return self._t_sample, self._t_next, self._frozen.stretch, self._a.copy()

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
    def stretch(self) -> float:
        """The current interval's stretch c_j (1 without limits; NaN before the first call)."""
        interval = self._interval()
        return math.nan if interval is None else interval[2]

    def __call__(self, x, t: float) -> np.ndarray:
        rt = self.runtime
        x, t = rt.state(x), _finite(t, "t")
        tolerance = SAMPLE_TOLERANCE * self.epsilon
        if t < self.t0 - tolerance or t < self._t_last:
            raise ArgumentError(f"t = {t:g} is before t0 = {self.t0:g} or before the previous "
                                f"call (t = {self._t_last:g}); call reset() to start over")
        self._t_last = t
        if rt.compiled:  # the C controller unwraps, samples and keeps its schedule itself
            u = np.empty(rt.m)
            status = rt.c["controller_step"](self._state, address(x), t, address(u))
            if status:
                raise rt.fault(status, t, x)
            return u
        x = self._unwrap(x)
        if self._frozen is None or t >= self._t_next - tolerance:
            self._sample(x, t, tolerance)
        tau = (t - self._t_sample) / self._frozen.stretch
        feedforward = rt._feedforward(self.t0 + self._j * self.epsilon + tau, self._p)
        return self._frozen.controls(*_dithers(rt, tau, self.epsilon), feedforward)

    def _unwrap(self, x: np.ndarray) -> np.ndarray:
        """The angles of x moved to the branch nearest the previous call's (C's unwrap)."""
        angles = list(self.runtime.spec.angles)
        if angles and self._last is not None:
            x = x.copy()
            x[angles] += 2 * math.pi * np.floor((self._last[angles] - x[angles])
                                                / (2 * math.pi) + 0.5)
        self._last = x
        return x

    def _sample(self, x: np.ndarray, t: float, tolerance: float) -> None:
        """Start the interval due at t, as C's controller_step does (the Python loop's)."""
        rt, eps = self.runtime, self.epsilon
        started = self._frozen is not None
        elapsed = self._elapsed + self._frozen.stretch if started else 0.0
        j = self._j + 1 if started else 0
        skipped = math.floor((t - (self.t0 + elapsed * eps) + tolerance) / eps)
        if skipped > 0:
            elapsed, j = elapsed + skipped, j + skipped
        a = rt.coefficients(x, t, self.params, self.gamma)  # raises where F is singular
        frozen = _Frozen(rt, a, eps)
        if np.any(np.isfinite(self.limits[:-1])):
            bound = None
            if rt.spec.feedforward:
                points = self.t0 + j * eps + eps * np.arange(FEEDFORWARD_POINTS) \
                    / (FEEDFORWARD_POINTS - 1)
                bound = np.max(np.abs([rt._feedforward(point, self._p) for point in points]),
                               axis=0)
            frozen.limit(self.limits, bound)
        self._frozen, self._a, self._j, self._elapsed = frozen, a, j, elapsed
        self._t_sample = self.t0 + elapsed * eps
        self._t_next = self.t0 + (elapsed + frozen.stretch) * eps


#: Where the controller bounds the feedforward of an interval (C's GRADFLOW_FEEDFORWARD_POINTS).
FEEDFORWARD_POINTS = 33
