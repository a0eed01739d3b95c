"""The closed-loop simulations of a package: settings checked here, every step run by the
compiled library (``<name>_simulate`` and ``<name>_simulate_batch``).

pi_eps-solutions and the unlimited gradient flow take fixed RK4 steps h = eps / substeps;
classical solutions (and the gradient flow under limits) cross each grid step with
error-controlled Dormand-Prince 5(4) sub-steps, since sqrt|a| has a kink of unbounded slope
where a bracket coefficient changes sign.
"""

from __future__ import annotations

import ctypes
import math
import os
import warnings
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .arguments import finite, refuse_complex, whole
from .constants import (KEEP, MAX_OUTPUT_BYTES, MAX_STEPS, MAX_SUBSTEPS, MAX_THREADS, MODES, OK,
                        STEPS_PER_TONE, fastest_tone)
from .errors import ArgumentError, SimulationError
from .options import NO_BOUNDS, Bounds, Options, slowed
from .trajectory import Trajectory, TrajectoryBatch

if TYPE_CHECKING:
    from .core import Runtime


@dataclass(frozen=True)
class Run:
    """One run's settings, checked (the C loop's run_t)."""

    t0: float
    intervals: int
    substeps: int
    epsilon: float
    gamma: float
    p: np.ndarray        # the parameter vector, in model order
    mode: str
    keep: str
    options: Options     # the bounds, the hold and the smoothing
    structure: object    # options as the C struct (kept alive while the call runs)
    count_rows: object   # the C's <name>_rows (keyword call): the one rule of kept rows
    coarse: str | None = None  # the warning a step too coarse for the dithers gets
    kept: int = 0              # the rows the whole run keeps (the C's count)
    block: Block | None = None  # where simulate's x0 and outputs lie in one block
    single: tuple = ()         # simulate's C call with these settings fixed, as a function
    #                            of the block's address: (without controls, with them)

    @property
    def limited(self) -> bool:
        return self.options.limited

    def rows(self, intervals: int | None = None) -> int:
        """Rows of output for ``intervals`` intervals (default: the unlimited run's), as the
        C loop counts them."""
        if intervals is None or intervals == self.intervals:
            return self.kept
        return self.count_rows(intervals=intervals, substeps=self.substeps,
                               keep=KEEP.index(self.keep))


def interval_count(t0: float, t_final: float, epsilon: float) -> int:
    """How many sampling intervals a run from t0 to t_final has: round((t_final - t0) / eps)
    (it ends at t0 + intervals eps)."""
    return int(round((t_final - t0) / epsilon))


#: Checked settings kept per package (argument sets): a repeated call is not checked again.
SETTINGS_KEPT = 32


def settings(runtime: Runtime, **arguments) -> Run:
    """A run's settings, checked (see :func:`checked_settings`); the same arguments again
    (numbers, names, dicts of them: not arrays) reuse the first call's checked Run. Every
    call warns of a step too coarse for the fastest dither tone."""
    key = _settings_key(arguments)
    run = runtime.settings_cache.get(key) if key is not None else None
    if run is None:
        run = checked_settings(runtime, **arguments)
        if key is not None:
            if len(runtime.settings_cache) >= SETTINGS_KEPT:
                runtime.settings_cache.clear()
            runtime.settings_cache[key] = run
    if run.coarse:
        warnings.warn(run.coarse, RuntimeWarning, stacklevel=4)
    return run


#: Argument types a settings key takes as they are (with their type: 1, 1.0 and True differ).
_PLAIN = frozenset({type(None), str, int, float, bool})
_NO_BOUNDS = NO_BOUNDS
_PLAIN_OR_NONE_BOUND = _PLAIN | {Bounds}
#: ... and those whose equal values are equal settings (no int among floats: True == 1).
_UNAMBIGUOUS = frozenset({type(None), str, float, Bounds})


def _settings_key(arguments: dict):
    """A hashable key of a call's arguments (its callers pass them in one order), or None
    when one cannot be frozen (an array, an object without a hash)."""
    values = tuple(arguments.values())
    types = set(map(type, values))
    if Bounds not in types or arguments.get("bounds") is _NO_BOUNDS:  # (given bounds: below)
        if _UNAMBIGUOUS.issuperset(types):
            return values  # the commonest call: floats, None and names
        if _PLAIN_OR_NONE_BOUND.issuperset(types):
            return None, values, tuple(map(type, values))  # numbers and names

    def frozen(value):
        if type(value) in _PLAIN:
            return type(value), value
        if isinstance(value, dict):
            return dict, tuple(sorted(((key, frozen(item)) for key, item in value.items()),
                                      key=repr))
        if isinstance(value, Bounds):
            if value == _NO_BOUNDS:
                return Bounds
            return Bounds, (frozen(value.limits), frozen(value.rate_limits),
                            frozen(value.hold), frozen(value.smooth), frozen(value.sampling))
        if isinstance(value, np.ndarray):
            raise TypeError("arrays are not kept")
        return type(value), value

    try:
        key = tuple(frozen(value) for value in values)  # (no item None, as the fast key's)
        hash(key)
    except (TypeError, ValueError):  # (an array compared inside Bounds raises ValueError)
        return None
    return key


def checked_settings(runtime: Runtime, *, t0=None, t_final=None, epsilon=None, gamma=None,
                     substeps=None, mode="pi", keep="all", params=None,
                     bounds: Bounds = Bounds(), slow_down=None) -> Run:
    """A run's settings, checked (defaults from the model's ``simulation``). ``slow_down``
    C runs the whole controller C times slower: C eps, gamma / C and, unless t_final is
    given, a horizon C times longer."""
    simulation = runtime.spec.simulation
    if mode not in MODES:
        raise ArgumentError(f"mode must be one of {MODES}, got {mode!r}")
    if keep not in KEEP:
        raise ArgumentError(f"keep must be one of {KEEP}, got {keep!r}")
    t0 = finite(simulation["t0"] if t0 is None else t0, "t0")
    if t_final is None and slow_down is not None:
        t_final = t0 + (simulation["t_final"] - simulation["t0"]) * slowed(
            None, 1.0, slow_down, False)
    t_final = finite(simulation["t_final"] if t_final is None else t_final, "t_final")
    p = runtime.params(params)
    options = runtime.options(bounds)
    structure = options.structure(runtime.options_type)
    gamma, epsilon = runtime.settings(
        p, slowed(gamma, runtime.spec.gamma, slow_down, True),
        slowed(epsilon, runtime.spec.epsilon, slow_down, False), t0, options, structure)
    substeps = simulation["substeps"] if substeps is None else substeps
    intervals = check_horizon(t0, t_final, epsilon, substeps)
    fastest = fastest_tone(runtime.degrees, runtime.spec.kappa)
    coarse = None
    if mode != "gradient" and runtime.nb and 2 * substeps < STEPS_PER_TONE * fastest:
        coarse = (f"{runtime.spec.name}: the step eps/{substeps} is coarse for the fastest "
                  f"dither tone ({fastest} periods per interval); use substeps >= "
                  f"{STEPS_PER_TONE * fastest}")
    kept = runtime.c["rows"](intervals=intervals, substeps=int(substeps), keep=KEEP.index(keep))
    check_output(kept, 1, 1 + runtime.n + runtime.m, keep, intervals)
    block = Block.of(kept, intervals, runtime.n, runtime.m)
    plan = runtime.c["simulate"].plan(
        t0=t0, intervals=intervals, substeps=int(substeps), eps=epsilon, gamma=gamma, p=p,
        options=structure, mode=MODES.index(mode), keep=KEEP.index(keep))
    single = tuple(plan.addressed(**block.offsets(controls)) for controls in (False, True))
    return Run(t0, intervals, int(substeps), epsilon, gamma, p, mode, keep, options,
               structure, runtime.c["rows"], coarse, kept, block, single)


def check_horizon(t0: float, t_final: float, epsilon: float, substeps) -> int:
    """The interval count of a run from t0 to t_final in steps of eps / substeps, or
    ArgumentError when the run cannot be made: substeps not a whole number from 1 to
    MAX_SUBSTEPS, t_final before t0, or more than MAX_STEPS RK4 steps. The command line
    asks it before generating anything."""
    try:
        whole_number = not isinstance(substeps, bool) and int(substeps) == substeps
    except (TypeError, ValueError, OverflowError):  # [20], nan, inf
        whole_number = False
    if not whole_number or substeps < 1:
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
    return interval_count(t0, t_final, epsilon)


def unwritten_faults(members: int, n: int) -> np.ndarray:
    """What the loop's fault arrays (time, last good state, obstacle entered) hold until it
    writes them: NaN and no obstacle. A run refused before its first step writes nothing."""
    fault = np.full((members, n + 2), np.nan)
    fault[:, -1] = -1
    return fault


def kept_rows(intervals: int, substeps: int, keep: str) -> int:
    """The rows a run of ``intervals`` keeps, for the checks made before a package (and its
    C ``<name>_rows``, which a run asks) exists; the suite holds the two to one answer."""
    return {"all": intervals * substeps + 1, "samples": intervals + 1, "final": 1}[keep]


def check_output(rows: int, members: int, width: int, keep: str, intervals: int = 0) -> None:
    """Refuse, before allocating, a run whose outputs would not fit MAX_OUTPUT_BYTES: the
    kept rows (``width`` numbers each) and the schedules (sampling instants, stretches and
    the controls that end each interval: 2 + ``width`` numbers per interval, whatever is
    kept) of every member."""
    size = 8.0 * members * (rows * width + (intervals + 1) * (2 + width))
    if size > MAX_OUTPUT_BYTES:
        hint = ' (keep="samples" or keep="final" keeps fewer rows)' if keep != "final" else ""
        raise ArgumentError(f"the run's outputs would take {size / 2 ** 30:.1f} GiB, more "
                            f"than {MAX_OUTPUT_BYTES / 2 ** 30:g} GiB{hint}")


def simulate(runtime: Runtime, x0=None, t0: float | None = None,
             t_final: float | None = None, *, mode: str = "pi", params: dict | None = None,
             gamma: float | None = None, epsilon: float | None = None,
             substeps: int | None = None, keep: str = "all", bounds: Bounds = Bounds(),
             slow_down: float | None = None, controls: bool = True) -> Trajectory:
    """Integrate the closed loop in compiled code on the grid of steps h = eps / substeps.

    mode ``"pi"``: the pi_eps-solution (a and sign(a) frozen at the sampling instants, RK4
    steps); ``"classical"``: a evaluated at (x(t), t) (error-controlled Dormand-Prince 5(4)
    sub-steps within each grid step); ``"gradient"``: xdot = -gamma grad_x P (RK4 steps).
    intervals = round((t_final - t0) / eps); N = intervals * substeps + 1 rows with
    ``keep="all"`` (``t[::substeps]`` are the sampling instants), intervals + 1 with
    ``"samples"``, 1 with ``"final"``. Defaults come from :data:`SIMULATION`.

    ``limits`` and ``rate_limits`` (default :data:`LIMITS`, :data:`RATE_LIMITS`; ``{}`` for
    none; keys: controls and :data:`ACTUATORS`) bound ``|u|``, ``|du/dt|`` and the actuators' values
    and rates by local time scaling: in mode ``"pi"`` interval j lasts c_j eps and the run
    ends at the first sampling instant at or after the unlimited run's end (so it may have
    fewer rows); classical and gradient runs keep the time grid and run their dither clock
    1/c(x, t) times slower. ``smooth`` (default :data:`SMOOTH`, or on when rates are
    bounded) warps each pi_eps interval so that every control is 0 at every sampling
    instant; ``hold`` (default :data:`HOLD`) zeroes the controls of an interval sampled
    within that distance of the target until the state is found beyond twice it at
    HOLD_RELEASE_SAMPLES (3) consecutive sampling instants (pi_eps runs only).
    ``sampling`` (default :data:`SAMPLING`): ``"fixed"`` (every interval eps long) or
    ``"adaptive"`` (each pi_eps interval's nominal length chosen among eps 2^k, up to
    ``{"mode": "adaptive", "max_epsilon": seconds}`` (default 64 eps), as the one the model
    predicts to decrease log P fastest per second of its stretched interval; never one whose
    predicted P increases; the run keeps its own clock as under limits).
    ``slow_down`` C runs the controller C times slower (C eps, gamma / C, a horizon C times
    longer unless t_final is given). ``controls=False`` does not record the controls (``u``
    is None; the C loop writes none), as in :func:`simulate_batch`. Raises
    SimulationError naming the time and state if F turns singular or a state becomes
    NaN/Inf, and NotCompiledError when the package has no compiled library.
    """
    runtime.c  # NotCompiledError first
    x0 = runtime.state(runtime.spec.simulation["x0"] if x0 is None else x0, "x0")
    run = settings(runtime, t0=t0, t_final=t_final, epsilon=epsilon, gamma=gamma,
                   substeps=substeps, mode=mode, keep=keep, params=params, bounds=bounds,
                   slow_down=slow_down)
    block = run.block
    memory, base = block.fresh(x0)
    status = run.single[bool(controls)](base)
    if status:
        raise runtime.fault(status, *block.fault(memory))
    j = block.used(memory) if run.options.own_clock else run.intervals  # (a fixed clock: all of them)
    rows = run.kept if j == run.intervals else run.rows(j)
    return runtime.named(block.trajectory(memory, rows, j, mode, bool(controls), run))


#: The C loop's outputs, in its argument order.
_OUTPUTS = ("t_out", "x_out", "u_out", "t_samples", "stretch", "u_end", "used", "fault")


@dataclass(frozen=True)
class Block:
    """Where one run's initial state and outputs lie in the one block of memory its C call
    fills (one allocation, one address taken per call): ``start[name]``, in 8-byte words, of
    t (rows,), x (rows, n), u (rows, m), t_samples and stretch (J + 1,), u_end (J + 1, m),
    used (one C long), fault (n + 2) and x0 (n), in that order. What follows stretch
    starts as :attr:`tail` holds it: u_end and fault NaN until written (fault's last word -1:
    no obstacle), used 0; x0 is the call's."""

    n: int
    m: int
    start: dict
    size: int
    tail: np.ndarray

    @classmethod
    def of(cls, rows: int, intervals: int, n: int, m: int) -> Block:
        sizes = (rows, rows * n, rows * m, intervals + 1, intervals + 1, (intervals + 1) * m,
                 1, n + 2, n)
        start, offset = {}, 0
        for name, size in zip((*_OUTPUTS, "x0"), sizes):
            start[name] = offset
            offset += size
        tail = np.full(offset - start["u_end"], np.nan)
        tail[start["used"] - start["u_end"]] = 0.0  # (the bits of a C long 0)
        tail[start["x0"] - start["u_end"] - 1] = -1.0  # fault: no obstacle
        return cls(n, m, start, offset, tail)

    def offsets(self, controls: bool) -> dict:
        """The C call's pointer arguments as bytes past the block's start (u_out NULL
        without controls: the loop records none)."""
        offsets = {name: 8 * self.start[name] for name in ("x0", *_OUTPUTS)}
        if not controls:
            offsets["u_out"] = None
        return offsets

    def fresh(self, x0: np.ndarray) -> tuple[np.ndarray, int]:
        """A new block holding x0 and the outputs' initial values, and its address."""
        memory = np.empty(self.size)
        memory[self.start["u_end"]:] = self.tail
        memory[self.start["x0"]:] = x0
        return memory, ctypes.addressof(ctypes.c_char.from_buffer(memory))

    def used(self, memory: np.ndarray) -> int:
        """The intervals the run used (the C long the loop wrote)."""
        return ctypes.c_long.from_buffer(memory, 8 * self.start["used"]).value

    def fault(self, memory: np.ndarray) -> tuple[float, np.ndarray, int]:
        """A failed run's time, last good state and obstacle entered (-1: none)."""
        fault = memory[self.start["fault"]:self.start["x0"]]
        return float(fault[0]), fault[1:-1].copy(), int(fault[-1])

    def trajectory(self, memory: np.ndarray, rows: int, j: int, mode: str, controls: bool,
                   run: Run) -> Trajectory:
        """The first ``rows`` rows and ``j`` intervals of a run, as views of its block."""
        start, n, m = self.start, self.n, self.m
        t, x, u = start["t_out"], start["x_out"], start["u_out"]
        return Trajectory(
            memory[t:t + rows], memory[x:x + rows * n].reshape(rows, n),
            memory[u:u + rows * m].reshape(rows, m) if controls else None, mode,
            memory[start["t_samples"]:start["t_samples"] + j + 1],
            memory[start["stretch"]:start["stretch"] + j],
            memory[start["u_end"]:start["u_end"] + j * m].reshape(j, m) if mode == "pi" else None,
            run.epsilon, run.substeps)


def simulate_batch(runtime: Runtime, X0, t0: float | None = None,
                   t_final: float | None = None, *, mode: str = "pi",
                   params: dict | None = None, gamma: float | None = None,
                   epsilon: float | None = None, substeps: int | None = None,
                   threads: int | None = None, keep: str = "all", controls: bool = True,
                   plant_params: dict | None = None, noise=None, failures: str = "raise",
                   bounds: Bounds = Bounds(),
                   slow_down: float | None = None) -> TrajectoryBatch:
    """Simulate from every row of X0 (B, n) on ``threads`` threads (default: all cores).

    The threads run inside the compiled code, which releases the GIL. Returns ``t`` (N,),
    ``x`` (B, N, n) and ``u`` (B, N, m) (``None`` with ``controls=False``, to save memory);
    under limits in mode ``"pi"`` each member has its own clock (see
    :class:`TrajectoryBatch`, which also lists the per-member results: ``status``,
    ``failure_time``, ``max_abs_u``, ``control_energy``). Raises SimulationError listing the
    members that failed.

    Robustness studies (mode ``"pi"`` only): ``plant_params`` overrides some of the
    parameters for the plant only (the controller keeps ``params``: a model mismatch);
    ``noise`` (B, intervals, n) is added to the state the controller samples at each
    sampling instant (measurement errors; the plant integrates the true state).

    ``limits``, ``rate_limits``, ``smooth``, ``hold`` and ``slow_down`` are those of
    :func:`simulate`. ``failures="keep"`` returns instead of raising when members fail: a failed member's
    rows after its failure are NaN and its ``status`` says why.
    """
    library = runtime.c
    if failures not in ("raise", "keep"):
        raise ArgumentError(f"failures must be 'raise' or 'keep', got {failures!r}")
    X0 = _initial_states(X0, runtime.n)
    run = settings(runtime, t0=t0, t_final=t_final, epsilon=epsilon, gamma=gamma,
                   substeps=substeps, mode=mode, keep=keep, params=params, bounds=bounds,
                   slow_down=slow_down)
    threads = min(os.cpu_count() or 1, MAX_THREADS) if threads is None \
        else whole(threads, "threads", 1, MAX_THREADS)
    own_clock = run.options.own_clock and mode == "pi"
    B = X0.shape[0]
    check_output(run.rows(), B, 1 + runtime.n + runtime.m, keep, run.intervals)
    out = _BatchOutputs.empty(run, B, runtime.n, runtime.m, own_clock, controls)
    plant, noise = _robustness(runtime, run, B, params, plant_params, noise)
    library["simulate_batch"](
        B=B, X0=X0, t0=run.t0, intervals=run.intervals, substeps=run.substeps,
        eps=run.epsilon, gamma=run.gamma, p=run.p, options=run.structure, plant_p=plant,
        noise=noise, effort=out.effort, mode=MODES.index(mode), keep=KEEP.index(keep),
        threads=threads, t_per_member=int(own_clock), t_out=out.t, x_out=out.x, u_out=out.u,
        t_samples=out.t_samples, stretch=out.stretch, used=out.used, status=out.status,
        fault=out.fault)
    members = [int(b) for b in np.flatnonzero(out.status)]
    if members and not own_clock:  # member 0 writes the shared grid, and it may have failed
        out.t = np.where(np.isnan(out.t), _grid(run), out.t)
    if members and failures == "raise":
        raise _batch_failure(runtime, out, members)
    longest = int(out.used.max(initial=0)) if not members else run.intervals
    return runtime.named(out.trajectory(run, mode, longest))


def _initial_states(X0, n: int) -> np.ndarray:
    refuse_complex(X0, "X0")
    X0 = np.ascontiguousarray(X0, dtype=np.float64)
    if X0.ndim != 2 or X0.shape[1] != n:
        raise ArgumentError(f"X0 must have shape (B, {n}), got {X0.shape}")
    if not np.all(np.isfinite(X0)):
        raise ArgumentError("X0 must hold finite numbers")
    if X0.shape[0] == 0:
        raise ArgumentError("X0 holds no initial state: give at least one row")
    return X0


@dataclass
class _BatchOutputs:
    """What the C batch fills in; a member's rows after its failure or its last interval are
    NaN."""

    t: np.ndarray            # (rows,) or (B, rows) when every member keeps its own clock
    x: np.ndarray            # (B, rows, n)
    u: np.ndarray | None     # (B, rows, m), None when the controls are not kept
    t_samples: np.ndarray    # (B, intervals + 1)
    stretch: np.ndarray      # (B, intervals + 1)
    used: np.ndarray         # (B,) intervals run
    status: np.ndarray       # (B,) codes
    fault: np.ndarray        # (B, n + 2): time, last good state, obstacle entered (or -1)
    effort: np.ndarray       # (B, m + 1): max |u_k| and the integral of |u|^2

    @classmethod
    def empty(cls, run: Run, B: int, n: int, m: int, own_clock: bool, controls: bool):
        """Uninitialized trajectories (the C loop writes every row or pads it with NaN: one
        pass over the memory, not two), NaN-filled schedules."""
        rows, J = run.rows(), run.intervals
        return cls(t=np.empty((B, rows) if own_clock else rows), x=np.empty((B, rows, n)),
                   u=np.empty((B, rows, m)) if controls else None,
                   t_samples=np.full((B, J + 1), np.nan), stretch=np.full((B, J + 1), np.nan),
                   used=np.zeros(B, dtype=np.int_), status=np.zeros(B, dtype=np.intc),
                   fault=unwritten_faults(B, n), effort=np.zeros((B, m + 1)))

    def trajectory(self, run: Run, mode: str, longest: int) -> TrajectoryBatch:
        """The batch cut to the rows of its longest member."""
        rows, B, m = run.rows(longest), self.x.shape[0], self.effort.shape[1] - 1
        return TrajectoryBatch(
            self.t[..., :rows], self.x[:, :rows], None if self.u is None else self.u[:, :rows],
            mode, self.t_samples[:, :longest + 1], self.stretch[:, :longest], self.used.copy(),
            status=self.status.astype(int),
            failure_time=np.where(self.status != OK, self.fault[:, 0], np.nan),
            max_abs_u=np.full((B, m), np.nan) if mode == "gradient" else self.effort[:, :-1],
            control_energy=self.effort[:, -1].copy())


def _batch_failure(runtime: Runtime, out: _BatchOutputs, members: list) -> SimulationError:
    first = members[0]
    error = runtime.fault(int(out.status[first]), float(out.fault[first, 0]),
                          out.fault[first, 1:-1], int(out.fault[first, -1]))
    return SimulationError(
        f"{len(members)} of {len(out.status)} batch members failed (members {members[:10]}"
        f"{'...' if len(members) > 10 else ''}); member {first}: {error}",
        time=error.time, state=error.state, members=members)


def _grid(run: Run) -> np.ndarray:
    """The times of the rows of an unstretched run, computed as the C loop computes them
    (t_j = t0 + j eps, then t_j + s h with h = eps / substeps)."""
    j = np.arange(run.intervals + 1, dtype=np.float64)
    starts = run.t0 + j * run.epsilon
    if run.keep == "final":
        return starts[-1:]
    if run.keep == "samples":
        return starts
    steps = starts[:-1, None] + np.arange(run.substeps) * (run.epsilon / run.substeps)
    return np.append(steps.reshape(-1), starts[-1])


def _robustness(runtime: Runtime, run: Run, members: int, params, plant_params, noise):
    """The plant's parameter vector and the noise array (each None when not asked)."""
    if (plant_params is not None or noise is not None) and run.mode != "pi":
        raise ArgumentError("plant_params and noise are for pi_eps runs (mode='pi'): the "
                            "controller samples the state at the sampling instants")
    plant = None
    if plant_params is not None:
        if not isinstance(plant_params, dict):
            raise ArgumentError(f"plant_params must be a dict, got {plant_params!r}")
        plant = runtime.params({**(params or {}), **plant_params})
    if noise is not None:
        try:
            noise = np.ascontiguousarray(noise, dtype=np.float64)
        except (TypeError, ValueError):
            raise ArgumentError("noise must be an array of numbers") from None
        shape = (members, run.intervals, runtime.n)
        if noise.shape != shape:
            raise ArgumentError(f"noise must have shape {shape} (members, intervals, "
                                f"states), got {noise.shape}")
        if not np.all(np.isfinite(noise)):
            raise ArgumentError("noise must hold finite numbers")
    return plant, noise
