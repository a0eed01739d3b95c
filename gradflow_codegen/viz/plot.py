"""Figures in the paper's colours: classical blue, pi_eps green, gradient flow red,
references and bounds dark blue; obstacles as grey disks."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

COLOURS = {"classical": "tab:blue", "pi": "tab:green", "gradient": "tab:red"}
LABELS = {"classical": "classical solution", "pi": r"$\pi_\varepsilon$-solution",
          "gradient": r"gradient flow $\dot{\bar x} = -\gamma\nabla P$"}
REFERENCE_COLOUR = "navy"


@dataclass
class Curves:
    """What one figure shows: trajectories by mode and the optional extras."""

    title: str
    states: Sequence[str]
    trajectories: Mapping[str, object]            # mode -> object with t, x
    potentials: Mapping[str, np.ndarray] = field(default_factory=dict)  # mode -> P(t)
    reference: tuple[np.ndarray, np.ndarray] | None = None  # (t, x*(t) (N, n))
    bound: tuple[np.ndarray, np.ndarray, str] | None = None  # (t, bound, label) on |x - x*|
    distance: Mapping[str, np.ndarray] = field(default_factory=dict)  # mode -> |x - x*|
    obstacles: object = None                      # .sugar.Obstacles
    plane: tuple[int, int] = (0, 1)
    heading: int | None = None                    # draw the robot along the pi_eps path
    trailers: tuple = ()                          # (heading index, hitch length) behind it
    units: Mapping[str, str] = field(default_factory=dict)  # state -> unit, for the axes
    time_unit: str = ""                           # the time's unit (s when states have units)

    def label(self, index: int) -> str:
        """The axis label of state ``index``: its name and, when declared, its unit."""
        name = self.states[index]
        unit = self.units.get(name)
        return f"${_tex(name)}$" + (f" ({unit})" if unit else "")


def plot(curves: Curves, path: str) -> None:
    """Draw state components against time, the (x_i, x_j) plane, and P or |x - x*|."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(curves.states)
    figure = plt.figure(figsize=(12, max(6.0, 2.0 * n)), constrained_layout=True)
    grid = figure.add_gridspec(n, 2)
    figure.suptitle(curves.title)
    for index in range(n):
        _state_panel(figure.add_subplot(grid[index, 0]), curves, index)
    if n == 1:  # no plane to draw: the potential's panel takes the right column
        _progress_panel(figure.add_subplot(grid[:, 1]), curves)
    else:
        split = max(1, n // 2 + n % 2)
        _plane_panel(figure.add_subplot(grid[:split, 1]), curves)
        _progress_panel(figure.add_subplot(grid[split:, 1]), curves)
    figure.savefig(path, dpi=110, format="png")
    plt.close(figure)


def _state_panel(axes, curves: Curves, index: int) -> None:
    """State component ``index`` against time, for every mode (and the reference)."""
    for mode, trajectory in curves.trajectories.items():
        axes.plot(trajectory.t, trajectory.x[:, index], color=COLOURS[mode],
                  label=LABELS[mode], linewidth=1.0)
    if curves.reference is not None:
        axes.plot(curves.reference[0], curves.reference[1][:, index], "--",
                  color=REFERENCE_COLOUR, label=r"reference $x^*(t)$", linewidth=1.2)
    axes.set_ylabel(curves.label(index))
    axes.grid(alpha=0.3)
    if index == len(curves.states) - 1:
        axes.set_xlabel("$t$" + (f" ({curves.time_unit})" if curves.time_unit else ""))
    if index == 0:
        axes.legend(fontsize=8, loc="best")


def _plane_panel(plane, curves: Curves) -> None:
    """The (x_i, x_j) plane with the obstacles, the paths and their starting points."""
    i, j = curves.plane
    if curves.obstacles is not None and tuple(curves.obstacles.coordinates) == (i, j):
        _draw_obstacles(plane, curves.obstacles, _snapshot_times(curves))
    for mode, trajectory in curves.trajectories.items():
        plane.plot(trajectory.x[:, i], trajectory.x[:, j], color=COLOURS[mode],
                   label=LABELS[mode], linewidth=1.0)
        plane.plot(trajectory.x[0, i], trajectory.x[0, j], "o", color="black", markersize=4)
    if curves.reference is not None:
        plane.plot(curves.reference[1][:, i], curves.reference[1][:, j], "--",
                   color=REFERENCE_COLOUR, label=r"reference $x^*(t)$", linewidth=1.2)
    if curves.heading is not None and "pi" in curves.trajectories:
        _draw_robots(plane, curves.trajectories["pi"], i, j, curves.heading, curves.trailers)
    plane.set_xlabel(curves.label(i))
    plane.set_ylabel(curves.label(j))
    plane.set_aspect("equal", adjustable="datalim")
    plane.grid(alpha=0.3)
    plane.legend(fontsize=8, loc="best")


def _progress_panel(lower, curves: Curves) -> None:
    """|x - x*| (with the paper's bound) when given, else P along each solution."""
    if curves.distance:
        for mode, values in curves.distance.items():
            lower.semilogy(curves.trajectories[mode].t, values, color=COLOURS[mode],
                           label=LABELS[mode], linewidth=1.0)
        if curves.bound is not None:
            lower.semilogy(curves.bound[0], curves.bound[1], "--", color=REFERENCE_COLOUR,
                           label=curves.bound[2], linewidth=1.2)
        a, b = (_tex(curves.states[k]) for k in curves.plane)
        lower.set_ylabel(r"$\|x(t) - x^*\|$" if curves.reference is None
                         else f"$\\|({a}, {b}) - ({a}^*, {b}^*)\\|$")
    else:
        for mode, values in curves.potentials.items():
            lower.plot(curves.trajectories[mode].t, values, color=COLOURS[mode],
                       label=LABELS[mode], linewidth=1.0)
        if any(np.all(v > 0) for v in curves.potentials.values()):
            lower.set_yscale("log")
        lower.set_ylabel(r"$P(x(t), t)$")
    lower.set_xlabel("$t$" + (f" ({curves.time_unit})" if curves.time_unit else ""))
    lower.grid(alpha=0.3)
    lower.legend(fontsize=8, loc="best")


def _draw_robots(axes, trajectory, i: int, j: int, heading: int, trailers=(),
                 count: int = 12) -> None:
    """The robot as a triangle at ``count`` instants along the path, each trailer as a
    smaller one on its axle, hitch lengths behind the one before it, with the drawbar."""
    import matplotlib.patches as patches

    from .animate import frame_rows, robot_outline

    xy = trajectory.x[:, [i, j]]
    size = 0.04 * float(max(np.ptp(xy[:, 0]), np.ptp(xy[:, 1]), 1e-6))
    for row in frame_rows(len(trajectory.t), count):
        axes.add_patch(patches.Polygon(robot_outline(*xy[row], trajectory.x[row, heading],
                                                     size), facecolor="none",
                                       edgecolor="0.2", linewidth=0.8))
        hitch = xy[row]
        for angle_index, length in trailers:
            angle = trajectory.x[row, angle_index]
            axle = hitch - length * np.array([np.cos(angle), np.sin(angle)])
            axes.plot(*np.stack([hitch, axle]).T, color="0.45", linewidth=0.7)
            axes.add_patch(patches.Polygon(robot_outline(*axle, angle, 0.7 * size),
                                           facecolor="0.85", edgecolor="0.35", linewidth=0.7))
            hitch = axle


#: How many instants a moving obstacle is drawn at (faint early, dark late).
MOVING_SNAPSHOTS = 5


def _snapshot_times(curves: Curves) -> np.ndarray:
    """Instants at equal shares of the first path's length: where the robot was when the
    moving obstacles are drawn (the time axis would crowd them after it has arrived)."""
    if not curves.trajectories:
        return np.zeros(1)
    trajectory = next(iter(curves.trajectories.values()))
    steps = np.linalg.norm(np.diff(trajectory.x[:, list(curves.plane)], axis=0), axis=1)
    travelled = np.concatenate([[0.0], np.cumsum(steps)])
    if travelled[-1] <= 0:
        return np.linspace(trajectory.t[0], trajectory.t[-1], MOVING_SNAPSHOTS)
    shares = np.linspace(0.0, travelled[-1], MOVING_SNAPSHOTS)
    return trajectory.t[np.minimum(np.searchsorted(travelled, shares), len(travelled) - 1)]


def _draw_obstacles(axes, obstacles, times) -> None:
    """The workspace and the disks; moving ones at the given instants, labelled."""
    import matplotlib.patches as patches

    instants = times if obstacles.moving else times[:1]
    for k, instant in enumerate(instants):
        workspace, disks = obstacles.drawing(instant)
        shade = 0.25 + 0.6 * (k + 1) / len(instants)
        if workspace is not None and k == 0:
            (cx, cy), radius = workspace
            axes.set_xlim(cx - 1.05 * radius, cx + 1.05 * radius)
            axes.set_ylim(cy - 1.05 * radius, cy + 1.05 * radius)
            axes.set_autoscale_on(False)
        if workspace is not None:
            axes.add_patch(patches.Circle(workspace[0], workspace[1], fill=False,
                                          edgecolor="black", linewidth=1.2, alpha=shade))
        for center, radius in disks:
            axes.add_patch(patches.Circle(center, radius, facecolor="0.75", edgecolor="0.35",
                                          alpha=shade if obstacles.moving else 1.0))
            if obstacles.moving:
                axes.annotate(f"t={instant:.3g}", center, fontsize=6, ha="center",
                              va="center")


#: State names drawn as their Greek letter (theta1 -> theta_1 as the letter, subscript 1).
GREEK = frozenset("alpha beta gamma delta epsilon zeta eta theta iota kappa lambda mu nu xi "
                  "pi rho sigma tau upsilon phi chi psi omega Gamma Delta Theta Lambda Xi Pi "
                  "Sigma Phi Psi Omega".split())


def _tex(name: str) -> str:
    """x1 -> x_{1} (letters then digits; a Greek letter's name as the letter: theta0 ->
    \\theta_{0}), any other name as upright text with its underscores escaped (x_1 ->
    \\mathrm{x\\_1}: mathtext would read x_1's _ as a subscript)."""
    stripped = name.rstrip("0123456789")
    digits = name[len(stripped):]
    letter = "\\" + stripped if stripped in GREEK else stripped
    if stripped in GREEK and not digits:
        return letter
    if digits and stripped.isalpha():
        return f"{letter}_{{{digits}}}"
    return r"\mathrm{" + name.replace("_", r"\_") + "}"
