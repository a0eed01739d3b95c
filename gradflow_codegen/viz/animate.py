"""``simulate --animate F.gif``: the robot as a triangle moving along its path.

The frames are drawn with matplotlib and written by its Pillow writer (a GIF needs no
external program); a tqdm bar on stderr counts them while they render.
"""

from __future__ import annotations

import math

import numpy as np

#: At most this many frames (a long run is subsampled evenly), at this rate.
MAX_FRAMES = 240
FRAMES_PER_SECOND = 20


def robot_outline(x: float, y: float, heading: float, size: float) -> np.ndarray:
    """The corners of an isosceles triangle at (x, y) pointing along ``heading``."""
    corners = np.array([[1.0, 0.0], [-0.6, 0.5], [-0.6, -0.5]]) * size
    turn = np.array([[math.cos(heading), -math.sin(heading)],
                     [math.sin(heading), math.cos(heading)]])
    return corners @ turn.T + [x, y]


def frame_rows(count: int, frames: int = MAX_FRAMES) -> np.ndarray:
    """Which rows of a trajectory of ``count`` rows become frames (first and last included)."""
    return np.unique(np.linspace(0, count - 1, min(frames, count)).round().astype(int))


def headings(trajectory, position, heading_index):
    """The heading at each row: the state when declared, else the direction of motion."""
    if heading_index is not None:
        return trajectory.x[:, heading_index]
    step = np.gradient(trajectory.x[:, list(position)], axis=0)
    return np.arctan2(step[:, 1], step[:, 0])


def animate(model, trajectory, path: str, position) -> None:
    """Write the animation of ``trajectory`` to ``path`` (a .gif)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.animation import PillowWriter
    from matplotlib.patches import Circle, Polygon
    from tqdm import tqdm

    from ..errors import UsageError

    first, second, heading_index = position
    xy = trajectory.x[:, [first, second]]
    angle = headings(trajectory, (first, second), heading_index)
    rows = frame_rows(len(trajectory.t))
    figure, axes = plt.subplots(figsize=(5, 5), dpi=80)
    low, high = xy.min(axis=0), xy.max(axis=0)
    disks = []  # the obstacles' patches, moved frame by frame when they move
    if model.objective.obstacles is not None:
        workspace, shapes = model.objective.obstacles.drawing(trajectory.t[0])
        if workspace is not None:
            center, radius = np.array(workspace[0]), workspace[1]
            low, high = np.minimum(low, center - radius), np.maximum(high, center + radius)
            axes.add_patch(Circle(center, radius, fill=False, color="0.3"))
        disks = [axes.add_patch(Circle(center, radius, color="0.75"))
                 for center, radius in shapes]
    span = float(max(np.max(high - low), 1e-6))
    margin = 0.08 * span
    axes.set_xlim(low[0] - margin, high[0] + margin)
    axes.set_ylim(low[1] - margin, high[1] + margin)
    axes.set_aspect("equal")
    axes.set_xlabel(model.plant.states[first])
    axes.set_ylabel(model.plant.states[second])
    axes.plot(xy[:, 0], xy[:, 1], color="0.85", linewidth=1)
    trail, = axes.plot([], [], color="tab:blue", linewidth=1.5)
    robot = Polygon(robot_outline(*xy[0], angle[0], 0.05 * span), color="tab:red")
    axes.add_patch(robot)
    title = axes.set_title("")
    writer = PillowWriter(fps=FRAMES_PER_SECOND)
    try:
        with writer.saving(figure, path, dpi=80):
            for row in tqdm(rows, desc=f"animating {model.name}", unit="frame", leave=False):
                trail.set_data(xy[:row + 1, 0], xy[:row + 1, 1])
                robot.set_xy(robot_outline(*xy[row], angle[row], 0.05 * span))
                if model.objective.obstacles is not None and model.objective.obstacles.moving:
                    for patch, (center, radius) in zip(
                            disks, model.objective.obstacles.drawing(trajectory.t[row])[1]):
                        patch.set_center(center)
                        patch.set_radius(radius)
                title.set_text(f"{model.name} ({trajectory.mode}), "
                               f"{model.plant.time} = {trajectory.t[row]:.2f}")
                writer.grab_frame()
    except OSError as error:
        raise UsageError(f"cannot write {path}: {error.strerror or error}",
                         field="--animate") from None
    finally:
        plt.close(figure)
