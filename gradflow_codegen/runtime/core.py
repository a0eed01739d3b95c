"""One generated package's functions: its model functions (over CasADi) and, through its
compiled library, the coefficients, the control law and the closed-loop simulations.

The law and the loops are the static C (``runtime/c`` of the tool, copied into the package)
compiled with the model's generated code; Python reads the results and asks that C about
every setting (:meth:`Runtime.settings`). Without a compiled library (no C
compiler when the package was made) the model functions still work through CasADi's
serialized functions; ``coefficients``, ``control``, ``simulate``, ``simulate_batch`` and
the sampled controller raise :class:`NotCompiledError` naming what to install.
"""

from __future__ import annotations

import ctypes
import math
from pathlib import Path

import numpy as np

from . import simulation
from .arguments import epsilon as checked_epsilon
from .arguments import finite, refuse_complex
from .constants import COLLISION, LANE_KINDS, MIN_EPSILON, MIN_LIMIT, SETTING_FIELDS, STATUS
from .errors import ArgumentError, NotCompiledError, SimulationError
from .interface import options_type
from .library import bind_library, library_constants
from .manifest import file_digest, listed_digests
from .spec import ControllerSpec
from .options import NO_BOUNDS, Bounds, Options, checked_options
from .trajectory import Trajectory, TrajectoryBatch

#: The state check's fast path: a float64 vector whose sum is finite has finite entries (an
#: overflowing sum of finite entries takes the full check; Python sums a short list faster
#: than numpy reduces the array).
_FLOAT = np.dtype(np.float64)

#: The most CasADi maps (one per function and stack size) a package keeps.
_MAPS_KEPT = 64
#: The most points one CasADi map evaluates: larger stacks go in slices of this size (a map
#: over 2 million points asked for 7 GB of work arrays).
_MAP_POINTS = 8192


class Runtime:
    """The functions of one generated package (see the module's docstring)."""

    def __init__(self, spec: ControllerSpec, folder: Path, build_key: str | None = None):
        self.spec = spec
        self._folder = folder
        if build_key is not None and spec.build_key != build_key:
            raise ImportError(f"{folder} changed while it was being imported (its spec.json "
                              "is another build's); import it again")
        self._check_build(folder)
        self.n, self.m, self.nb = len(spec.states), len(spec.controls), len(spec.brackets)
        self._state_shape = (self.n,)
        self._names = tuple(spec.states), tuple(spec.controls)  # (see named)
        self.kappa = np.asarray(spec.kappa, dtype=np.float64)
        self.degrees = tuple(spec.degrees or (2,) * self.nb)
        self._library_path = folder / spec.library
        self._c = self._load_library()
        self.compiled = self._c is not None
        self.functions = self._load_functions(folder)
        self._maps: dict = {}  # (function, N) -> its CasADi map over N points
        self.settings_cache: dict = {}  # a call's arguments -> its checked Run (simulation.py)
        self.options_type = options_type(self.m + len(spec.actuators))

    # -- loading ---------------------------------------------------------------------------

    def _check_build(self, folder: Path) -> None:
        """ImportError when the folder now holds another build than this ``__init__`` (the
        package was regenerated while this process imported it)."""
        try:
            stored = (folder / "build.key").read_text().strip()
        except OSError:
            stored = None
        if stored != self.spec.build_key:
            raise ImportError(f"{folder} changed while it was being imported (another build "
                              "was installed there); import it again")

    def _load_library(self) -> dict | None:
        path = self._library_path
        if not path.exists() and any(self._folder.glob(f"lib{self.spec.name}-*.so")):
            self._check_build(self._folder)  # another build's library: not a missing compiler
            raise ImportError(f"{path.name} is not in {self._folder}, which holds another "
                              "build's library: the package changed while it was being "
                              "imported; import it again")
        if not path.exists():
            return None
        try:
            listed = listed_digests(self._folder).get(path.name)
        except (OSError, ValueError):
            listed = None
        if listed is None or listed != file_digest(path):  # its constructor would run
            raise ImportError(f"{path} is not the library the package's manifest lists "
                              "(manifest.sha256): not loaded; regenerate the package")
        try:
            bound = bind_library(ctypes.CDLL(str(path)), self.spec.name)
        except (OSError, AttributeError) as error:
            raise ImportError(f"{self.spec.name}: cannot load {path} ({error}): regenerate "
                              "the package") from None
        dimensions = np.zeros(4, dtype=np.intc)
        bound["dimensions"](dims=dimensions)
        if tuple(dimensions) != (self.n, self.m, self.nb, len(self.spec.parameters)) \
                or library_constants(bound) != tuple(self.spec.constants):
            raise ImportError(f"{path} does not match this package: regenerate it")
        return bound

    def _load_functions(self, folder: Path) -> dict:
        import casadi

        if self.compiled:
            return {short: casadi.external(f"{self.spec.name}_{short}", str(self._library_path))
                    for short in self.spec.functions}
        functions = {short: casadi.Function.load(str(folder / "functions" / f"{short}.casadi"))
                     for short in self.spec.functions}
        self._check_build(folder)  # the files just read are still this build's
        return functions

    @property
    def c(self) -> dict:
        """The compiled library's C API by short name; NotCompiledError without one."""
        if self._c is None:
            raise NotCompiledError(
                f"{self.spec.name} has no compiled library, and simulation and the "
                "controller run in compiled C: no C compiler was found when the package was "
                "generated. Install one (Debian/Ubuntu: apt-get install gcc; Fedora: dnf "
                "install gcc; macOS: xcode-select --install; or set CC) and generate the "
                "package again")
        return self._c

    # -- arguments -------------------------------------------------------------------------

    def state(self, x, name: str = "x") -> np.ndarray:
        if type(x) is np.ndarray and x.dtype == _FLOAT and x.shape == self._state_shape \
                and x.flags.c_contiguous and math.isfinite(sum(x.tolist())):
            return x  # the common case: a finite float vector (a finite sum: finite entries)
        refuse_complex(x, name)
        try:
            array = np.ascontiguousarray(x, dtype=np.float64).reshape(-1)
        except (TypeError, ValueError):
            raise ArgumentError(f"{name} must be {self.n} numbers, got {x!r}") from None
        if not np.isfinite(array).all():
            raise ArgumentError(f"{name} must be {self.n} finite numbers, got {x!r}")
        if array.shape != (self.n,):
            raise ArgumentError(f"{name} must have {self.n} entries "
                                f"({', '.join(self.spec.states)}), got shape {np.shape(x)}")
        return array

    def params(self, params) -> np.ndarray:
        """The parameter vector in model order."""
        values = dict(self.spec.parameters)
        for key, value in (params or {}).items():
            if key not in values:
                raise ArgumentError(f"unknown parameter {key!r}; the parameters are "
                                    f"{list(self.spec.parameters) or 'none'}")
            values[key] = finite(value, f"parameter {key}")
        return np.array(list(values.values()), dtype=np.float64)

    def options(self, bounds: Bounds = Bounds()) -> Options:
        """The bounds of a run or a controller (see :mod:`.options`; None: the model's)."""
        return checked_options(self.spec, bounds)

    def lane_math(self, choice: str | None = None) -> str:
        """How simulate_batch steps pi_eps members, for this process: "avx512" or "avx2"
        (8 at a time, glibc's vector sin, cos, tan, exp and log: within 4 ulp, so batches
        agree with single runs to about 1e-15 relative), "libm" (8 at a time, libm lane by
        lane: bit for bit the single runs) or "none" (one at a time: a step with an
        operation the lane kernel lacks, or chosen). ``choice``: "best" (the default the
        machine runs), "libm" or "none" to choose, None to ask."""
        requests = {None: -1, "best": -2, "none": LANE_KINDS.index("none"),
                    "libm": LANE_KINDS.index("libm")}
        if choice not in requests:
            raise ArgumentError(f"lane_math: choice must be 'best', 'libm', 'none' or None, "
                                f"got {choice!r}")
        return LANE_KINDS[self.c["lanes"](request=requests[choice])]

    def actuator_matrix(self, params: dict | None = None) -> np.ndarray:
        """M of the actuators y = M u at these parameters, an array (actuators, m)."""
        return self.call("actuator_map", self.params(params)).reshape(
            len(self.spec.actuators), self.m)

    def settings(self, p: np.ndarray, gamma=None, epsilon=None, t0=0.0,
                 options: Options | None = None, structure=None) -> tuple[float, float]:
        """(gamma, epsilon) (None: the model's), checked with p, t0 and the options by the C
        controller's ``check_settings`` (the one rule of what a setting may be): an
        ArgumentError names the first it refuses. A package without a compiled library
        checks epsilon alone, against the same MIN_EPSILON, before the call that needs the
        library says so."""
        gamma = self.spec.gamma if gamma is None else finite(gamma, "gamma")
        epsilon = self.spec.epsilon if epsilon is None else finite(epsilon, "epsilon")
        if not self.compiled:
            return gamma, checked_epsilon(epsilon, self.spec.epsilon)
        where = np.zeros(2, dtype=np.intc)
        if structure is None and options is not None:  # (the caller's, when it made one)
            structure = options.structure(self.options_type)
        if self.c["check_settings"](p=p, gamma=gamma, eps=epsilon, t0=t0, options=structure,
                                    where=where):
            raise ArgumentError(self._refused(SETTING_FIELDS[where[0]][0], int(where[1]), p,
                                              gamma, epsilon, t0, options))
        return gamma, epsilon

    def _refused(self, field: str, index: int, p, gamma, epsilon, t0, options) -> str:
        """What the setting the C refused must be, for the error."""
        def at_least(what: str, value: float, low: float) -> str:
            rule = "be positive" if not value > 0 else f"be at least {low:g}"
            return f"{what} must {rule}, got {value!r}"

        if field == "epsilon":
            return at_least("epsilon", epsilon, MIN_EPSILON)
        if field == "gamma":
            return f"gamma must be positive, got {gamma!r}"
        if field == "parameters":
            return f"parameter {list(self.spec.parameters)[index]} must be finite, got {p[index]!r}"
        if field in ("limits", "rate_limits"):
            row = (list(self.spec.controls) + list(self.spec.actuators))[index]
            value = float(getattr(options, field)[index])
            return at_least(f"{field}[{row!r}]", value, MIN_LIMIT)
        if field == "hold":
            return f"hold must be a distance >= 0 (0: none), got {options.hold!r}"
        if field == "sampling":
            return (f"sampling: max_epsilon must be at least epsilon = {epsilon:g} (adaptive "
                    f"sampling only lengthens intervals), got {options.max_epsilon!r}")
        return f"the C controller refused {field} (t0 = {t0!r})"

    def fault(self, status: int, time: float, state, obstacle: int = -1) -> SimulationError:
        what = STATUS[status] if status != COLLISION else self.collision(obstacle)
        if math.isnan(time):  # refused before the first step: no time or state to report
            return SimulationError(f"{what} before the first step (the actuator matrix or "
                                   "another setting at these parameters)", time=time,
                                   state=state, obstacle=None)
        described = ", ".join(f"{name} = {value:.6g}"
                              for name, value in zip(self.spec.states, state))
        return SimulationError(f"{what} at {self.spec.time} = {time:.6g} "
                               f"(state {described})", time=time, state=state,
                               obstacle=None if status != COLLISION else obstacle)

    def collision(self, obstacle: int) -> str:
        """What a collision with the C code's obstacle index means, for messages."""
        if self.spec.workspace and obstacle == 0:
            return "left the workspace (obstacles.workspace)"
        disk = obstacle - self.spec.workspace
        return f"entered obstacle {disk} (obstacles.disks[{disk}])"

    # -- the model's functions -------------------------------------------------------------
    #
    # Each takes one state (n,) and a time, or a stack of states (N, n) with one time or N
    # times (N,), and then returns the stacked result (N, ...) through CasADi's map.

    def call(self, short: str, *args) -> np.ndarray:
        return np.array(self.functions[short](*args), dtype=np.float64)

    def points(self, x, t, name: str = "x"):
        """(states, times, stacked): one state (n,) and a float, or (N, n) and (N,)."""
        refuse_complex(x, name)
        try:
            array = np.ascontiguousarray(x, dtype=np.float64)
        except (TypeError, ValueError):
            raise ArgumentError(f"{name} must be {self.n} numbers or a stack (N, {self.n}), "
                                f"got {x!r}") from None
        if array.ndim < 2:
            return self.state(array, name), finite(t, "t"), False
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
            if len(self._maps) > _MAPS_KEPT:
                self._maps.clear()
            self._maps[key] = self.functions[short].map(count)
        return self._maps[key]

    def evaluate(self, short: str, x, t, p: np.ndarray, shape: tuple, name: str = "x",
                 *extra) -> np.ndarray:
        """A model function at one point (result ``shape``) or a stack (N, *shape)."""
        x, t, stacked = self.points(x, t, name)
        if not stacked:
            return self.call(short, x, t, p, *extra).reshape(shape)
        if len(x) > _MAP_POINTS:  # CasADi's map allocates work for every point at once
            return np.concatenate([self.evaluate(short, x[i:i + _MAP_POINTS],
                                                 t[i:i + _MAP_POINTS], p, shape, name, *extra)
                                   for i in range(0, len(x), _MAP_POINTS)])
        count = len(x)
        out = np.asarray(self._mapped(short, count)(x.T, t[None, :], p, *extra),
                         dtype=np.float64)
        rows = shape[0] if shape else 1
        return out.reshape(rows, count, -1).transpose(1, 0, 2).reshape((count, *shape))

    def vector_fields(self, x, t: float = 0.0, params: dict | None = None) -> np.ndarray:
        """The fields as an array (n, m): column k is f_k(x, t)."""
        return self.evaluate("vector_fields", x, t, self.params(params), (self.n, self.m))

    def brackets(self, x, t: float = 0.0, params: dict | None = None) -> np.ndarray:
        """The basis brackets [f_j1, f_j2](x, t) as an array (n, |S2|), in BASIS order."""
        return self.evaluate("brackets", x, t, self.params(params), (self.n, self.nb))

    def F(self, x, t: float = 0.0, params: dict | None = None) -> np.ndarray:
        """F(x, t) = (f_i, i in S1 | [f_j1, f_j2], (j1, j2) in S2), an array (n, n)."""
        return self.evaluate("F", x, t, self.params(params), (self.n, self.n))

    def potential(self, x, t: float = 0.0, params: dict | None = None):
        """P(x, t): a float, or an array (N,) for a stack."""
        value = self.evaluate("potential", x, t, self.params(params), ())
        return float(value) if value.ndim == 0 else value

    def target(self, t: float = 0.0, params: dict | None = None) -> np.ndarray:
        """x*(t), the declared target (NaN where the model declares none): an array (n,), or
        (N, n) for N times. It moves when the model's target depends on time or parameters."""
        p = self.params(params)
        try:
            times = np.asarray(t, dtype=np.float64)
        except (TypeError, ValueError):
            raise ArgumentError(f"t must be a number or an array of numbers, got {t!r}") from None
        if times.ndim == 0:
            return self.call("target", finite(t, "t"), p).reshape(self.n)
        times = times.reshape(-1)
        if not len(times) or not np.all(np.isfinite(times)):
            raise ArgumentError("t must be one finite number or a non-empty array of them")
        if not self.spec.moving_target:  # the same x* at every time: evaluated once
            still = self.call("target", float(times[0]), p).reshape(1, self.n)
            return np.repeat(still, len(times), axis=0)
        return np.asarray(self._mapped("target", len(times))(times[None, :], p),
                          dtype=np.float64).T.reshape(len(times), self.n)

    def gradient(self, x, t: float = 0.0, params: dict | None = None) -> np.ndarray:
        """grad_x P(x, t), an array (n,)."""
        return self.evaluate("gradient", x, t, self.params(params), (self.n,))

    # -- the law ---------------------------------------------------------------------------

    def coefficients(self, x, t: float = 0.0, params: dict | None = None,
                     gamma: float | None = None) -> np.ndarray:
        """a(x, t) = -gamma F(x, t)^-1 grad_x P(x, t), one entry per column of F (paper eq. (5)).

        Computed by the compiled controller's own solve. Raises SimulationError where F is
        singular or ill-conditioned (for a stack: at the first such row).
        """
        x, t, _ = self.points(x, t)
        p = self.params(params)
        gamma, _ = self.settings(p, gamma)
        return self._coefficients(x, t, p, gamma)

    def _coefficients(self, x: np.ndarray, t, p: np.ndarray, gamma: float) -> np.ndarray:
        """a at checked points: one state (n,), or a stack (N, n) with times (N,)."""
        if x.ndim == 2:
            return np.array([self._coefficients(row, time, p, gamma) for row, time in zip(x, t)])
        a = np.empty(self.n)
        status = self.c["coefficients_checked"](x=x, t=t, p=p, gamma=gamma, a=a)
        if status:
            raise self.fault(status, t, x)
        return a

    def control(self, x, t: float = 0.0, params: dict | None = None,
                gamma: float | None = None, epsilon: float | None = None) -> np.ndarray:
        """The classical feedback u^eps(a(x, t), t), an array (m,) (paper eqs. (4), (6))."""
        x, t, _ = self.points(x, t)
        p = self.params(params)
        gamma, epsilon = self.settings(p, gamma, epsilon)
        a = self._coefficients(x, t, p, gamma)  # raises where F is singular
        return self._law(a, t, t, p, epsilon)

    def control_law(self, a, t: float, t_sample: float, epsilon: float | None = None,
                    params: dict | None = None) -> np.ndarray:
        """u^eps(a, t) with a frozen at the sampling instant ``t_sample``, an array (m,): the
        law a user integrating pi_eps in their own solver needs. With brackets of degree 2
        only the dithers run in absolute time, as in the paper (``cos(2 pi kappa t / eps)``;
        under limits t is the nominal clock theta); with degree 3 or 4 in the time since
        ``t_sample`` (``cos(2 pi k (t - t_sample) / eps)``: the frequency screen's averaging
        holds from phase 0 at each sampling instant). ``t_sample`` is at most t. ``a`` has one entry per column of F,
        as :func:`coefficients` returns it; a stack (N, n) with times (N,) gives (N, m)."""
        a, t, stacked = self.points(a, t, "a")
        p = self.params(params)
        _, epsilon = self.settings(p, None, epsilon)
        if stacked:
            t_sample = np.broadcast_to(np.asarray(t_sample, dtype=np.float64), t.shape)
            if not np.all(np.isfinite(t_sample)):
                raise ArgumentError("t_sample must hold finite numbers")
        else:
            t_sample = finite(t_sample, "t_sample")
        if np.any(t_sample > t):
            raise ArgumentError("t_sample must not be after t: a is frozen at t_sample and "
                                "used after it")
        return self._law(a, t, t - t_sample, p, epsilon)

    def _law(self, a, t, tau, p: np.ndarray, epsilon: float) -> np.ndarray:
        """control_law at checked arguments (one point, or a stack with times (N,)): the C
        law the loops and the controller run (its amplitudes exist once, in C)."""
        points = np.ascontiguousarray(np.atleast_2d(a), dtype=np.float64)
        times = np.ascontiguousarray(np.broadcast_to(t, len(points)), dtype=np.float64)
        taus = np.ascontiguousarray(np.broadcast_to(tau, len(points)), dtype=np.float64)
        u = np.empty((len(points), self.m))
        status = self.c["control_law"](count=len(points), a=points, t=times, tau=taus, p=p,
                                       eps=epsilon, u=u)
        if status:  # settings() checked eps already: this is a C/Python mismatch
            raise ArgumentError(f"the C law refused its arguments: {STATUS[status]}")
        return u.reshape(self.m) if np.ndim(a) == 1 else u

    # -- simulation (simulation.py) --------------------------------------------------------

    def simulate(self, x0=None, t0: float | None = None, t_final: float | None = None, *,
                 mode: str = "pi", params: dict | None = None, gamma: float | None = None,
                 epsilon: float | None = None, substeps: int | None = None,
                 keep: str = "all", limits: dict | None = None,
                 rate_limits: dict | None = None, hold: float | None = None,
                 smooth: bool | None = None, sampling: str | dict | None = None,
                 slow_down: float | None = None, controls: bool = True) -> Trajectory:
        bounds = NO_BOUNDS if limits is None and rate_limits is None and hold is None and \
            smooth is None and sampling is None else \
            Bounds(limits, rate_limits, hold, smooth, sampling)
        return simulation.simulate(self, x0, t0, t_final, mode=mode, params=params,
                                   gamma=gamma, epsilon=epsilon, substeps=substeps,
                                   keep=keep, bounds=bounds, slow_down=slow_down,
                                   controls=controls)

    def simulate_batch(self, X0, t0: float | None = None, t_final: float | None = None, *,
                       mode: str = "pi", params: dict | None = None,
                       gamma: float | None = None, epsilon: float | None = None,
                       substeps: int | None = None, threads: int | None = None,
                       keep: str = "all", controls: bool = True,
                       limits: dict | None = None, plant_params: dict | None = None,
                       noise=None, failures: str = "raise", rate_limits: dict | None = None,
                       hold: float | None = None, smooth: bool | None = None,
                       sampling: str | dict | None = None,
                       slow_down: float | None = None) -> TrajectoryBatch:
        return simulation.simulate_batch(
            self, X0, t0, t_final, mode=mode, params=params, gamma=gamma, epsilon=epsilon,
            substeps=substeps, threads=threads, keep=keep, controls=controls,
            plant_params=plant_params, noise=noise, failures=failures,
            bounds=Bounds(limits, rate_limits, hold, smooth, sampling), slow_down=slow_down)

    simulate.__doc__ = simulation.simulate.__doc__
    simulate_batch.__doc__ = simulation.simulate_batch.__doc__

    def named(self, trajectory: Trajectory) -> Trajectory:
        """The trajectory with this model's state and control names."""
        trajectory.states, trajectory.controls = self._names
        return trajectory
