"""What a run asks of the actuators, and how long it takes to arrive.

Pure functions over a generated package and its trajectories: the largest |u_k|, the
largest jump of u_k at a sampling instant, the largest |du_k/dt| inside the intervals, and
the time to come within a tolerance of the model's target (angles compared modulo 2 pi).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: "Reached" means within this distance of the target (the limits' measurements).
REACH_TOLERANCE = 0.05


@dataclass(frozen=True)
class ControlStatistics:
    """Per control and per actuator, along one run: max |value|, the largest jump at a
    sampling instant (pi_eps only; 0 for continuous modes), the largest |d/dt| between
    consecutive steps including the sampling instants (a jump counts as jump / step), the
    limits in force (inf: none) and the unit (or "")."""

    name: str
    peak: float
    jump: float
    rate: float
    limit: float
    rate_limit: float = math.inf
    unit: str = ""


def control_statistics(package, trajectory, limits: dict | None = None,
                       rate_limits: dict | None = None, *,
                       params: dict | None = None) -> list[ControlStatistics]:
    """The statistics of every control and actuator of a ``keep="all"`` trajectory (the
    jumps are the run's own: the control starting each interval against the one that ended
    the interval before, as the compiled loop recorded them). ``limits``/``rate_limits``
    name the bounds shown (None: the package's)."""
    if trajectory.mode == "gradient":
        return []
    limits = package.LIMITS if limits is None else limits
    rate_limits = package.RATE_LIMITS if rate_limits is None else rate_limits
    rows = actuator_rows(package, params)
    values = trajectory.u @ rows.T
    steps = np.diff(trajectory.t)
    rates = np.abs(np.diff(values, axis=0)) / steps[:, None]
    jumps = np.abs(trajectory.jumps() @ rows.T)
    names = [*package.CONTROLS, *package.ACTUATORS]
    units = package.UNITS.get("controls", {})
    return [ControlStatistics(name, float(np.max(np.abs(values[:, k]))),
                              float(np.max(jumps[:, k], initial=0.0)),
                              float(np.max(rates[:, k], initial=0.0)),
                              float(limits.get(name, math.inf)),
                              float(rate_limits.get(name, math.inf)), units.get(name, ""))
            for k, name in enumerate(names)]


def actuator_rows(package, params=None) -> np.ndarray:
    """The rows y = M u of the controls (identity) and the actuators, an array (r, m)."""
    identity = np.eye(len(package.CONTROLS))
    if not package.ACTUATORS:
        return identity
    return np.vstack([identity, package.actuator_matrix(params)])


def distance_to_target(package, x: np.ndarray, t=None, params=None) -> np.ndarray:
    """|x - x*(t)| per row (x* at each row's time when ``t`` is given, else TARGET), with the
    angles' differences wrapped to [-pi, pi)."""
    target = package.TARGET if t is None else package.target(t, params)
    difference = np.asarray(x, dtype=float) - np.asarray(target, dtype=float)
    for name in package.ANGLES:
        k = package.STATES.index(name)
        difference[..., k] = np.remainder(difference[..., k] + math.pi, 2 * math.pi) - math.pi
    return np.sqrt(np.einsum("...i,...i->...", difference, difference))


def parked_time(t, states, target, headings, position: float = 0.05,
                angle: float = 0.05) -> float:
    """The first time (inf: never) the position (the first two states) is within
    ``position`` of the target's and every state in ``headings`` within ``angle`` of the
    target's, modulo 2 pi: "parked", as the parking benchmark and the robots' tests say it."""
    target = np.asarray(target, dtype=float)
    states = np.asarray(states)
    near = np.hypot(states[:, 0] - target[0], states[:, 1] - target[1]) < position
    headings = list(headings)
    if headings:
        error = np.abs(np.remainder(states[:, headings] - target[headings] + math.pi,
                                    2 * math.pi) - math.pi)
        near &= error.max(axis=1) < angle
    inside = np.flatnonzero(near)
    return float(np.asarray(t)[inside[0]]) if len(inside) else math.inf


def reach_time(package, trajectory, tolerance: float = REACH_TOLERANCE) -> float:
    """The first time the run comes within ``tolerance`` of the target (NaN: never, or no
    target declared)."""
    if package.TARGET is None:
        return math.nan
    close = distance_to_target(package, trajectory.x, trajectory.t) <= tolerance
    return float(trajectory.t[np.argmax(close)]) if np.any(close) else math.nan


#: ``check`` runs the nominal loop until the target is reached: the model's horizon, doubled
#: until the run arrives, up to this many times it (and at most MANOEUVRE_STEPS RK4 steps).
MANOEUVRE_HORIZONS = 64
MANOEUVRE_STEPS = 20_000_000


def manoeuvre(package, model, **settings):
    """The pi_eps run from the model's x0 until it comes within REACH_TOLERANCE of the target
    (the whole manoeuvre, so that its peak demands are the manoeuvre's), or over the model's
    horizon when it declares no target. Returns the run and whether it arrived. (A step
    too coarse for the dithers is not warned about here: ``check`` says so in its own line.)"""
    import warnings

    span, factor = model.simulation.t_final - model.simulation.t0, 1
    while True:
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", ".*: the step eps/", RuntimeWarning)
            run = package.simulate(t_final=model.simulation.t0 + factor * span, **settings)
        arrived = reach_time(package, run) == reach_time(package, run)  # not NaN
        steps = 2 * factor * span / (run.epsilon or model.controller.epsilon) * (run.substeps or 1)
        if package.TARGET is None or arrived or 2 * factor > MANOEUVRE_HORIZONS \
                or steps > MANOEUVRE_STEPS:
            return run, arrived
        factor *= 2


def schedule_lag(trajectory, t0: float, epsilon: float) -> float:
    """How far the controller's schedule (t0 plus the nominal intervals eps_j) is behind the
    clock at the last sampling instant: sum((c_j - 1) eps_j) in pi_eps runs."""
    if trajectory.stretch is None or len(trajectory.stretch) == 0:
        return 0.0
    return float(trajectory.t_samples[-1] - (t0 + np.sum(trajectory.lengths)))


def format_statistics(statistics: list[ControlStatistics]) -> list[str]:
    """One line per control and actuator, for the command line."""
    lines = []
    for s in statistics:
        unit = f" {s.unit}" if s.unit else ""
        rate_unit = (f" {s.unit}^2" if s.unit.endswith("/s") else f" {s.unit}/s") \
            if s.unit else ""
        limit = "" if math.isinf(s.limit) else f" (limit {s.limit:.4g})"
        rate_limit = "" if math.isinf(s.rate_limit) else f" (limit {s.rate_limit:.4g})"
        jump = f", largest jump at a sampling instant {s.jump:.4g}{unit}" if s.jump else ""
        lines.append(f"  {s.name}: max |u| {s.peak:.4g}{unit}{limit}{jump}, max |du/dt| "
                     f"{s.rate:.4g}{rate_unit}{rate_limit} (sampling instants included)")
    return lines


def schedule_lines(trajectory, epsilon: float) -> list[str]:
    """What the stretch did to the schedule: the largest factor and the longest open-loop
    interval (the longest the robot runs on one sample of the state); under adaptive
    sampling, the nominal intervals chosen."""
    if trajectory.mode != "pi" or trajectory.stretch is None or not len(trajectory.stretch):
        return []
    stretch, lengths = trajectory.stretch, trajectory.lengths
    lines = [f"  largest stretch {stretch.max():.3g} ({int(np.sum(stretch > 1))} of "
             f"{len(stretch)} intervals stretched); longest open-loop interval "
             f"{np.max(np.diff(trajectory.t_samples)):.4g} s"]
    longer = lengths > epsilon * (1 + 1e-9)
    if np.any(longer):
        lines.append(f"  adaptive sampling: {int(np.sum(longer))} of {len(lengths)} intervals "
                     f"longer than eps = {epsilon:g} (eps_j up to {lengths.max():.4g}, median "
                     f"{np.median(lengths):.4g})")
    return lines


#: check's "flat" warning: the gradient flow would cover less than this share of the way.
FLAT_SHARE = 0.01


def flat_potential_warning(package, model) -> str | None:
    """A warning when |grad P| at x0 is so small that the gradient flow, at that speed,
    would move less than 1 % of the way to the target in t_final - t0."""
    if model.objective.target is None:
        return None
    nominal = model.simulation
    x0 = np.asarray(nominal.x0, dtype=float)
    way = float(distance_to_target(package, x0[None, :], [nominal.t0])[0])
    gradient = package.gradient(x0, nominal.t0)
    if not np.all(np.isfinite(gradient)):
        value = package.potential(x0, nominal.t0)
        return (f"warning: grad P is not finite at x0 (P = {value:.3g}):"
                " the potential overflows or underflows there (a navigation function's "
                "product of many obstacle functions does on large maps); use potential: "
                "{barrier: {target: ...}}")
    speed = model.controller.gamma * float(np.linalg.norm(gradient))
    horizon = nominal.t_final - nominal.t0
    if not (way > 0 and speed * horizon < FLAT_SHARE * way):
        return None
    return (f"warning: the potential is flat here: |grad P(x0)| = "
            f"{speed / model.controller.gamma:.3g}, "
            f"so the gradient flow would move about {speed * horizon:.3g} "
            f"in t_final - t0 of the {way:.3g} to the target (less than {FLAT_SHARE:.0%}); "
            "on a cluttered map use potential: {barrier: {target: ...}} instead of the "
            "navigation function")


def jump_warning(package, model, trajectory) -> str | None:
    """A warning when a sampled step eps |a_j| of the pi_eps run is longer than the clearance
    at its sampling instant (the sampled path can jump over an obstacle there)."""
    if model.objective.obstacles is None or trajectory.mode != "pi" \
            or not len(trajectory.t_samples):
        return None
    substeps = (len(trajectory.t) - 1) // max(len(trajectory.t_samples) - 1, 1)
    rows = trajectory.x[::substeps][:len(trajectory.t_samples)]
    times = trajectory.t_samples[:len(rows)]
    steps = model.controller.epsilon * np.linalg.norm(package.coefficients(rows, times), axis=1)
    position = rows[:, list(model.objective.obstacles.coordinates)]
    clearance = np.min(model.objective.obstacles.distances(position, times), axis=1)
    jumps = np.flatnonzero(steps > clearance)
    if not len(jumps):
        return None
    first = jumps[0]
    return (f"warning: the sampled step eps |a| exceeds the clearance at {len(jumps)} of "
            f"{len(rows)} sampling instants (first at t = {times[first]:.4g}: step "
            f"{steps[first]:.3g}, clearance {clearance[first]:.3g}): the sampled path can jump "
            "over an obstacle; lower epsilon or gamma")
