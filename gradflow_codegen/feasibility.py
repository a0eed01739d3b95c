"""What a run asks of the actuators, and how long it takes to arrive (issue: real robots).

Pure functions over a generated package and its trajectories: the largest |u_k|, the
largest jump of u_k at a sampling instant, the largest |du_k/dt| inside the intervals, and
the time to come within a tolerance of the model's target (angles compared modulo 2 pi).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: "Reached" means within this distance of the target (DESIGN 1c's measurements).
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
                       limits: dict | None = None) -> list[ControlStatistics]:
    """The statistics of every control of a ``keep="all"`` trajectory."""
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
        a = package.coefficients(trajectory.x[before * substeps], trajectory.t_samples[before])
        theta = trajectory.t_samples[0] + before * epsilon  # the schedule starts with the run
        left = package.control_law(a, theta + epsilon, theta, epsilon) \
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
    return np.linalg.norm(difference, axis=-1)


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
