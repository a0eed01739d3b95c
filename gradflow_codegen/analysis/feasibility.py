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
    """Per control, along one run: max |u|, the largest jump at a sampling instant (pi_eps
    only; 0 for continuous modes) and the largest |du/dt| inside the intervals."""

    name: str
    peak: float
    jump: float
    rate: float
    limit: float


def control_statistics(package, trajectory, substeps: int, epsilon: float,
                       limits: dict | None = None, *, gamma: float | None = None,
                       params: dict | None = None) -> list[ControlStatistics]:
    """The statistics of every control of a ``keep="all"`` trajectory, run with these
    ``substeps``, ``epsilon``, ``gamma`` and ``params`` (None: the model's): the jumps are
    measured against the law the run itself froze."""
    u, t = trajectory.u, trajectory.t
    limits = package.LIMITS if limits is None else limits
    if trajectory.mode == "gradient":
        return []
    peak = np.max(np.abs(u), axis=0)
    steps = np.diff(t)
    inside = (np.arange(1, len(t)) % substeps) != 0  # the pair does not cross a t_j
    if trajectory.mode != "pi":
        inside[:] = True
    rates = np.abs(np.diff(u, axis=0))[inside] / steps[inside, None]
    rate = np.max(rates, axis=0, initial=0.0)
    jump = np.zeros(len(package.CONTROLS))
    intervals = len(trajectory.stretch)
    if trajectory.mode == "pi" and intervals > 1:
        # u just before t_j: the law frozen at t_{j-1} at the end of its interval (stacked)
        before = np.arange(intervals - 1)
        a = package.coefficients(trajectory.x[before * substeps], trajectory.t_samples[before],
                                 params, gamma)
        theta = trajectory.t_samples[0] + before * epsilon  # the schedule starts with the run
        left = package.control_law(a, theta + epsilon, theta, epsilon, params) \
            / trajectory.stretch[before, None]
        jump = np.max(np.abs(u[(before + 1) * substeps] - left), axis=0)
    return [ControlStatistics(name, float(peak[k]), float(jump[k]), float(rate[k]),
                              float(limits.get(name, math.inf)))
            for k, name in enumerate(package.CONTROLS)]


def distance_to_target(package, x: np.ndarray, t=None, params=None) -> np.ndarray:
    """|x - x*(t)| per row (x* at each row's time when ``t`` is given, else TARGET), with the
    angles' differences wrapped to (-pi, pi]."""
    target = package.TARGET if t is None else package.target(t, params)
    difference = np.asarray(x, dtype=float) - np.asarray(target, dtype=float)
    for name in package.ANGLES:
        k = package.STATES.index(name)
        difference[..., k] = np.angle(np.exp(1j * difference[..., k]))
    return np.sqrt(np.einsum("...i,...i->...", difference, difference))


def reach_time(package, trajectory, tolerance: float = REACH_TOLERANCE) -> float:
    """The first time the run comes within ``tolerance`` of the target (NaN: never, or no
    target declared)."""
    if package.TARGET is None:
        return math.nan
    close = distance_to_target(package, trajectory.x, trajectory.t) <= tolerance
    return float(trajectory.t[np.argmax(close)]) if np.any(close) else math.nan


def schedule_lag(trajectory, t0: float, epsilon: float) -> float:
    """How far the controller's schedule (t0 + j eps) is behind the clock at the last
    sampling instant: eps * sum(c_j - 1) in pi_eps runs."""
    if trajectory.stretch is None or len(trajectory.stretch) == 0:
        return 0.0
    return float(trajectory.t_samples[-1] - (t0 + len(trajectory.stretch) * epsilon))


def format_statistics(statistics: list[ControlStatistics]) -> list[str]:
    """One line per control, for the command line."""
    lines = []
    for s in statistics:
        limit = "" if math.isinf(s.limit) else f" (limit {s.limit:.4g})"
        jump = f", largest jump at a sampling instant {s.jump:.4g}" if s.jump else ""
        lines.append(f"  {s.name}: max |u| {s.peak:.4g}{limit}{jump}, max |du/dt| {s.rate:.4g}")
    return lines


#: check's "flat" warning: the gradient flow would cover less than this share of the way.
FLAT_SHARE = 0.01


def flat_potential_warning(package, model) -> str | None:
    """A warning when |grad P| at x0 is so small that the gradient flow, at that speed,
    would move less than 1 % of the way to the target in t_final - t0."""
    if model.target is None:
        return None
    x0 = np.asarray(model.x0, dtype=float)
    way = float(distance_to_target(package, x0[None, :], [model.t0])[0])
    gradient = package.gradient(x0, model.t0)
    if not np.all(np.isfinite(gradient)):
        return (f"warning: grad P is not finite at x0 (P = {package.potential(x0, model.t0):.3g}):"
                " the potential overflows or underflows there (a navigation function's "
                "product of many obstacle functions does on large maps); use potential: "
                "{barrier: {target: ...}}")
    speed = model.gamma * float(np.linalg.norm(gradient))
    if not (way > 0 and speed * (model.t_final - model.t0) < FLAT_SHARE * way):
        return None
    return (f"warning: the potential is flat here: |grad P(x0)| = {speed / model.gamma:.3g}, "
            f"so the gradient flow would move about {speed * (model.t_final - model.t0):.3g} "
            f"in t_final - t0 of the {way:.3g} to the target (less than {FLAT_SHARE:.0%}); "
            "on a cluttered map use potential: {barrier: {target: ...}} instead of the "
            "navigation function")


def jump_warning(package, model, trajectory) -> str | None:
    """A warning when a sampled step eps |a_j| of the pi_eps run is longer than the clearance
    at its sampling instant (the sampled path can jump over an obstacle there)."""
    if model.obstacles is None or trajectory.mode != "pi" or not len(trajectory.t_samples):
        return None
    substeps = (len(trajectory.t) - 1) // max(len(trajectory.t_samples) - 1, 1)
    rows = trajectory.x[::substeps][:len(trajectory.t_samples)]
    times = trajectory.t_samples[:len(rows)]
    steps = model.epsilon * np.linalg.norm(package.coefficients(rows, times), axis=1)
    position = rows[:, list(model.obstacles.coordinates)]
    clearance = np.min(model.obstacles.distances(position, times), axis=1)
    jumps = np.flatnonzero(steps > clearance)
    if not len(jumps):
        return None
    first = jumps[0]
    return (f"warning: the sampled step eps |a| exceeds the clearance at {len(jumps)} of "
            f"{len(rows)} sampling instants (first at t = {times[first]:.4g}: step "
            f"{steps[first]:.3g}, clearance {clearance[first]:.3g}): the sampled path can jump "
            "over an obstacle; lower epsilon or gamma")
