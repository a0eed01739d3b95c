"""One generated package's functions: its model functions (over CasADi) and, through its
compiled library, the coefficients, the control law and the closed-loop simulations.

The law and the loop exist once, in the generated C. Without a compiled library (no C
compiler when the package was made) the model functions still work through CasADi's
serialized functions; ``coefficients``, ``control``, ``simulate``, ``simulate_batch`` and
the sampled controller raise :class:`NotCompiledError` naming what to install.
"""

from __future__ import annotations

import ctypes
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import simulation
from .arguments import epsilon as checked_epsilon
from .arguments import finite, positive
from .constants import COLLISION, STATUS
from .errors import ArgumentError, NotCompiledError, SimulationError
from .library import address, bind_library
from .options import Options, checked_options, options_type
from .trajectory import Trajectory, TrajectoryBatch

#: The most CasADi maps (one per function and stack size) a package keeps.
_MAPS_KEPT = 64
#: The most points one CasADi map evaluates: larger stacks go in slices of this size (a map
#: over 2 million points asked for 7 GB of work arrays).
_MAP_POINTS = 8192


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
    functions: tuple     # the short names of the CasADi functions Python calls
    library: str         # the file name of the compiled library
    limits: dict = field(default_factory=dict)   # control name -> U
    build_key: str = ""                          # what build.key must say (torn imports)
    angles: tuple = ()                           # the 2 pi-periodic states, as indices
    degrees: tuple = ()                          # per bracket entry: 2, 3 or 4
    signs: tuple = ()                            # per entry: -1 for [f_i, [f_j, f_i]]
    feedforward: bool = False                    # whether the model has a feedforward
    rate_limits: dict = field(default_factory=dict)  # control or actuator name -> A
    actuators: tuple = ()                        # the actuators' names (rows after the controls)
    hold: float | None = None                    # the model's hold distance
    smooth: bool | None = None                   # as declared (None: on when rates are bounded)
    has_target: bool = False                     # whether the model declares a target
    workspace: bool = False                      # whether the obstacles have a workspace


class Runtime:
    """The functions of one generated package (see the module's docstring)."""

    def __init__(self, spec: Spec, folder: Path):
        self.spec = spec
        self._folder = folder
        self._check_build(folder)
        self.n, self.m, self.nb = len(spec.states), len(spec.controls), len(spec.brackets)
        self.kappa = np.asarray(spec.kappa, dtype=np.float64)
        self.degrees = tuple(spec.degrees or (2,) * self.nb)
        self._library_path = folder / spec.library
        self._c = self._load_library()
        self.compiled = self._c is not None
        self.functions = self._load_functions(folder)
        self._maps: dict = {}  # (function, N) -> its CasADi map over N points
        self.options_type = options_type(self.m + len(spec.actuators))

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
        if not path.exists():
            return None
        try:
            bound = bind_library(ctypes.CDLL(str(path)), self.spec.name)
        except (OSError, AttributeError) as error:
            raise ImportError(f"{self.spec.name}: cannot load {path} ({error}): regenerate "
                              "the package") from None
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
        """The parameter vector in model order."""
        values = dict(self.spec.parameters)
        for key, value in (params or {}).items():
            if key not in values:
                raise ArgumentError(f"unknown parameter {key!r}; the parameters are "
                                    f"{list(self.spec.parameters) or 'none'}")
            values[key] = finite(value, f"parameter {key}")
        return np.array(list(values.values()), dtype=np.float64)

    def options(self, limits=None, rate_limits=None, hold=None, smooth=None) -> Options:
        """The bounds of a run or a controller (see :mod:`.options`; None: the model's)."""
        return checked_options(self, limits, rate_limits, hold, smooth)

    def actuator_matrix(self, params: dict | None = None) -> np.ndarray:
        """M of the actuators y = M u at these parameters, an array (actuators, m)."""
        return self.call("actuator_map", self.params(params)).reshape(
            len(self.spec.actuators), self.m)

    def gamma(self, gamma) -> float:
        return positive(gamma, self.spec.gamma, "gamma")

    def epsilon(self, epsilon) -> float:
        return checked_epsilon(epsilon, self.spec.epsilon)

    def fault(self, status: int, time: float, state, obstacle: int = -1) -> SimulationError:
        described = ", ".join(f"{name} = {value:.6g}"
                              for name, value in zip(self.spec.states, state))
        what = STATUS[status] if status != COLLISION else self.collision(obstacle)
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
        x, t, stacked = self.points(x, t)
        p, gamma = self.params(params), self.gamma(gamma)
        if not stacked:
            return self._coefficients(x, t, p, gamma)
        return np.array([self._coefficients(row, time, p, gamma) for row, time in zip(x, t)])

    def _coefficients(self, x: np.ndarray, t: float, p: np.ndarray, gamma: float):
        a = np.empty(self.n)
        status = self.c["coefficients_checked"](address(x), t, address(p), gamma, address(a))
        if status:
            raise self.fault(status, t, x)
        return a

    def control(self, x, t: float = 0.0, params: dict | None = None,
                gamma: float | None = None, epsilon: float | None = None) -> np.ndarray:
        """The classical feedback u^eps(a(x, t), t), an array (m,) (paper eqs. (4), (6))."""
        epsilon = self.epsilon(epsilon)
        a = self.coefficients(x, t, params, gamma)  # raises where F is singular
        _, t, _ = self.points(x, t)
        return self._law(a, t, t, self.params(params), epsilon)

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
        epsilon = self.epsilon(epsilon)
        if stacked:
            t_sample = np.broadcast_to(np.asarray(t_sample, dtype=np.float64), t.shape)
            if not np.all(np.isfinite(t_sample)):
                raise ArgumentError("t_sample must hold finite numbers")
        else:
            t_sample = finite(t_sample, "t_sample")
        if np.any(t_sample > t):
            raise ArgumentError("t_sample must not be after t: a is frozen at t_sample and "
                                "used after it")
        return self._law(a, t, t - t_sample, self.params(params), epsilon)

    def _law(self, a, t, tau, p: np.ndarray, epsilon: float) -> np.ndarray:
        """control_law at checked arguments (one point, or a stack with times (N,))."""
        if np.ndim(a) == 1:
            return self.call("control_law", a, t, tau, p, epsilon).reshape(self.m)
        out = np.asarray(self._mapped("control_law", len(a))(
            a.T, np.asarray(t)[None, :], np.asarray(tau)[None, :], p, epsilon))
        return out.T.copy()

    # -- simulation (simulation.py) --------------------------------------------------------

    def simulate(self, x0=None, t0: float | None = None, t_final: float | None = None, *,
                 mode: str = "pi", params: dict | None = None, gamma: float | None = None,
                 epsilon: float | None = None, substeps: int | None = None,
                 keep: str = "all", limits: dict | None = None,
                 rate_limits: dict | None = None, hold: float | None = None,
                 smooth: bool | None = None, slow_down: float | None = None) -> Trajectory:
        return simulation.simulate(self, x0, t0, t_final, mode=mode, params=params,
                                   gamma=gamma, epsilon=epsilon, substeps=substeps,
                                   keep=keep, limits=limits, rate_limits=rate_limits,
                                   hold=hold, smooth=smooth, slow_down=slow_down)

    def simulate_batch(self, X0, t0: float | None = None, t_final: float | None = None, *,
                       mode: str = "pi", params: dict | None = None,
                       gamma: float | None = None, epsilon: float | None = None,
                       substeps: int | None = None, threads: int | None = None,
                       keep: str = "all", controls: bool = True,
                       limits: dict | None = None, plant_params: dict | None = None,
                       noise=None, failures: str = "raise", rate_limits: dict | None = None,
                       hold: float | None = None, smooth: bool | None = None,
                       slow_down: float | None = None) -> TrajectoryBatch:
        return simulation.simulate_batch(
            self, X0, t0, t_final, mode=mode, params=params, gamma=gamma, epsilon=epsilon,
            substeps=substeps, threads=threads, keep=keep, controls=controls, limits=limits,
            plant_params=plant_params, noise=noise, failures=failures,
            rate_limits=rate_limits, hold=hold, smooth=smooth, slow_down=slow_down)

    simulate.__doc__ = simulation.simulate.__doc__
    simulate_batch.__doc__ = simulation.simulate_batch.__doc__

    def named(self, trajectory: Trajectory) -> Trajectory:
        """The trajectory with this model's state and control names."""
        trajectory.states, trajectory.controls = tuple(self.spec.states), tuple(self.spec.controls)
        return trajectory
