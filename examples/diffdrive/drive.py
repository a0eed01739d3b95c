"""Drive the MuJoCo differential-drive robot (diffdrive.xml) with the generated controller.

    python examples/diffdrive/drive.py [-o OUTDIR]

generates models/diffdrive.yaml, runs its ``SampledController`` at 500 Hz on the measured
pose (the heading from the chassis quaternion, wrapped to (-pi, pi] as a tracker gives it,
plus optional measurement noise), turns (v, omega) into wheel-rate commands for the
velocity servos through the model's actuator matrix (its wheel budget: the controller keeps
every wheel within its limit and rate limit), and writes a figure of the path against
``simulate()``'s kinematic prediction and an animation of the run.
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass
from pathlib import Path
from types import SimpleNamespace

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
MODEL = ROOT / "models" / "diffdrive.yaml"
MJCF = HERE / "diffdrive.xml"
RATE = 500           # Hz, the control loop


@dataclass
class Run:
    """One run on the plant, one row per control tick."""

    t: np.ndarray          # (N,)
    pose: np.ndarray       # (N, 3) true x, y and the heading unwrapped (for plotting)
    measured: np.ndarray   # (N,) the heading as measured, in (-pi, pi]
    controls: np.ndarray   # (N, 2) v, omega from the controller
    commands: np.ndarray   # (N, 2) wheel-rate commands, rad/s
    held: np.ndarray       # (N,) whether the controller held at the target (commands 0)
    wheel_limit: float     # the model's wheel budget, rad/s


def measure(data) -> np.ndarray:
    """x, y of the chassis and its heading (yaw) in (-pi, pi]."""
    w, qx, qy, qz = data.qpos[3:7]
    heading = math.atan2(2 * (w * qz + qx * qy), 1 - 2 * (qy * qy + qz * qz))
    return np.array([data.qpos[0], data.qpos[1], heading])


def drive(package, t_final: float, rate: int = RATE, noise=(0.0, 0.0), seed: int = 0) -> Run:
    """Run the controller on the plant from the model's x0 for t_final seconds; ``noise``:
    the standard deviations (m, rad) of Gaussian errors on the measured position and
    heading."""
    import mujoco

    model = mujoco.MjModel.from_xml_path(str(MJCF))
    data = mujoco.MjData(model)
    x0 = package.SIMULATION["x0"]
    data.qpos[0:2] = x0[0:2]
    data.qpos[3:7] = [math.cos(x0[2] / 2), 0.0, 0.0, math.sin(x0[2] / 2)]
    mujoco.mj_forward(model, data)
    substeps = round(1.0 / (rate * model.opt.timestep))
    wheel_limit = float(package.LIMITS["left"])  # within the servos' range
    assert wheel_limit <= model.actuator_ctrlrange[0, 1]
    controller = package.SampledController()  # the model's wheel budget, smoothing and hold
    wheels = package.actuator_matrix()        # (left, right) = M (v, omega)
    rng = np.random.default_rng(seed)
    sigma = np.array([noise[0], noise[0], noise[1]])
    ticks = int(round(t_final * rate))
    rows = {"t": np.empty(ticks), "pose": np.empty((ticks, 3)), "measured": np.empty(ticks),
            "controls": np.empty((ticks, 2)), "commands": np.empty((ticks, 2)),
            "held": np.zeros(ticks, dtype=bool)}
    heading = None
    for k in range(ticks):
        t = k / rate
        true = measure(data)
        measured = true + sigma * rng.standard_normal(3)
        measured[2] = math.remainder(measured[2], 2 * math.pi)
        u = controller(measured, t)
        command = wheels @ u
        data.ctrl[:] = command
        mujoco.mj_step(model, data, nstep=substeps)
        heading = true[2] if heading is None else \
            heading + math.remainder(true[2] - heading, 2 * math.pi)
        rows["t"][k], rows["measured"][k] = t, measured[2]
        rows["pose"][k] = (true[0], true[1], heading)
        rows["controls"][k], rows["commands"][k] = u, command
        rows["held"][k] = controller.holding
    return Run(wheel_limit=wheel_limit, **rows)


def deviation(run: Run, kinematic) -> float:
    """The largest distance between the plant's path and the kinematic prediction at the
    same times (positions only)."""
    x = np.interp(run.t, kinematic.t, kinematic.x[:, 0])
    y = np.interp(run.t, kinematic.t, kinematic.x[:, 1])
    return float(np.max(np.hypot(run.pose[:, 0] - x, run.pose[:, 1] - y)))


def heading_error(run: Run, target: float) -> float:
    return abs(math.remainder(run.pose[-1, 2] - target, 2 * math.pi))


def figure(run: Run, kinematic, target, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (plane, wheels) = plt.subplots(1, 2, figsize=(11, 4.5))
    plane.plot(kinematic.x[:, 0], kinematic.x[:, 1], color="0.6", linewidth=2.5,
               label="simulate() (kinematic, pi_eps with limits)")
    plane.plot(run.pose[:, 0], run.pose[:, 1], color="tab:blue", linewidth=1,
               label="MuJoCo plant, 500 Hz controller")
    plane.plot(*target[:2], "k*", markersize=12, label="target")
    plane.set_aspect("equal")
    plane.set_xlabel("x (m)")
    plane.set_ylabel("y (m)")
    plane.legend(loc="best", fontsize=8)
    plane.set_title("diffdrive: path")
    wheels.plot(run.t, run.commands[:, 0], linewidth=0.6, label="left")
    wheels.plot(run.t, run.commands[:, 1], linewidth=0.6, label="right")
    for sign in (-1, 1):
        wheels.axhline(sign * run.wheel_limit, color="k", linestyle=":", linewidth=1)
    wheels.set_xlabel("t (s)")
    wheels.set_ylabel("wheel-rate command (rad/s)")
    wheels.set_title(f"wheel rates (budget {run.wheel_limit:g} rad/s)")
    wheels.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    sys.path.insert(0, str(ROOT))
    from gradflow_codegen.codegen.pipeline import generate, import_package
    from gradflow_codegen.frontend.model import load_model
    from gradflow_codegen.viz.animate import animate

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("-o", "--outdir", default=str(ROOT / "build" / "diffdrive_example"))
    parser.add_argument("--t-final", type=float, default=60.0)
    args = parser.parse_args(argv)
    outdir = Path(args.outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    model, result = generate(str(MODEL), outdir / "packages")
    package = import_package(result.path)
    run = drive(package, args.t_final)
    kinematic = package.simulate(t_final=args.t_final)
    target = np.array(package.TARGET)
    figure(run, kinematic, target, outdir / "diffdrive_mujoco.png")
    animate(model, SimpleNamespace(t=run.t, x=run.pose, mode="MuJoCo"),
            str(outdir / "diffdrive_mujoco.gif"), position=(0, 1, 2))
    print(f"final position error {np.hypot(*(run.pose[-1, :2] - target[:2])):.4f} m, "
          f"heading error {heading_error(run, target[2]):.4f} rad")
    print(f"largest wheel-rate command {np.max(np.abs(run.commands)):.3f} rad/s "
          f"(budget {run.wheel_limit:g}); largest "
          f"tick-to-tick change {np.max(np.abs(np.diff(run.commands, axis=0))) * RATE:.3g} "
          f"rad/s^2 (rate limit {package.RATE_LIMITS['left']:g}); largest distance from the "
          "kinematic prediction "
          f"{deviation(run, kinematic):.4f} m")
    print(f"wrote {outdir / 'diffdrive_mujoco.png'} and {outdir / 'diffdrive_mujoco.gif'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
