"""Park the MuJoCo car (car.xml) with the generated controller of models/car_mujoco.yaml.

    python examples/car/drive.py [-o OUTDIR] [--t-final T]

generates the model, runs its ``SampledController`` at 500 Hz on the measured pose (the
rear axle's position, the chassis' yaw, the steering angle of the equivalent bicycle from
the two knuckles), at the model's own eps and gamma: the drive command (m/s of the rear
axle) becomes the rear wheels' speed targets, the steering rate (rad/s) is integrated into
the steering angle the knuckles' position servos follow (Ackermann geometry on both). It
reports the final error, whether every command kept its limit and rate limit, the rear
wheels' slip and torque saturation, and writes a figure of the path and the commands.
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
MODEL = ROOT / "models" / "car_mujoco.yaml"
MJCF = HERE / "car.xml"
RATE = 500            # Hz, the control loop
WHEEL_RADIUS = 0.05   # m, as in car.xml
HALF_TRACK = 0.15     # m
#: |slip speed| (wheel rim against ground, m/s) above which a rear wheel counts as spinning.
SPIN = 0.05


@dataclass
class Run:
    """One run on the plant, one row per control tick."""

    t: np.ndarray         # (N,)
    pose: np.ndarray      # (N, n) the measured state (x, y, heading, steering angle phi ...),
                          # angles unwrapped
    controls: np.ndarray  # (N, 2) drive (m/s) and steer (rad/s) from the controller
    torque: np.ndarray    # (N, 2) the rear wheels' servo torques, N m
    torque_limit: float   # the rear servos' torque limit, N m
    slip: np.ndarray      # (N, 2) the rear wheels' slip speed (rim minus ground), m/s
    held: np.ndarray      # (N,) whether the controller's interval holds at the target

    def report(self, package) -> dict:
        """What the run asked of the car: peaks and tick-to-tick changes against the limits,
        slip and torque saturation."""
        limits = np.array([package.LIMITS[c] for c in package.CONTROLS])
        rates = np.array([package.RATE_LIMITS[c] for c in package.CONTROLS])
        change = np.abs(np.diff(self.controls, axis=0))
        return {"peak / limit": np.max(np.abs(self.controls), axis=0) / limits,
                "change / (rate limit dt)": np.max(change, axis=0) * RATE / rates,
                "spinning share": float(np.mean(np.any(np.abs(self.slip) > SPIN, axis=1))),
                "largest slip": float(np.max(np.abs(self.slip))),
                "saturated share": float(np.mean(np.any(
                    np.abs(self.torque) >= 0.99 * self.torque_limit, axis=1)))}


def ackermann(phi: float, length: float, half_track: float = HALF_TRACK) -> tuple[float, float]:
    """(left, right) knuckle angles of the bicycle steering angle phi (the inner wheel turns
    more: both axles' normals meet on the rear axle's line)."""
    t = math.tan(phi)
    return (math.atan(length * t / (length - half_track * t)),
            math.atan(length * t / (length + half_track * t)))


def bicycle(left: float, right: float, length: float, half_track: float = HALF_TRACK) -> float:
    """The bicycle angle the two knuckle angles stand for (their inverses, averaged)."""
    from_left = math.atan(length * math.tan(left) / (length + half_track * math.tan(left)))
    from_right = math.atan(length * math.tan(right) / (length - half_track * math.tan(right)))
    return 0.5 * (from_left + from_right)


class Car:
    """The plant: MuJoCo's model and data, measured and commanded as the controller sees it."""

    def __init__(self, length: float, mjcf: Path = MJCF, wheel_radius: float = WHEEL_RADIUS,
                 half_track: float = HALF_TRACK):
        import mujoco

        self.mujoco = mujoco
        self.model = mujoco.MjModel.from_xml_path(str(mjcf))
        self.data = mujoco.MjData(self.model)
        self.length, self.wheel_radius, self.half_track = length, wheel_radius, half_track
        mujoco.mj_forward(self.model, self.data)
        self.joint = {name: self.model.joint(name) for name in
                      ("steer_left", "steer_right", "rear_left", "rear_right")}
        self.actuator = {name: self.model.actuator(name).id for name in
                         ("rear_left", "rear_right", "steer_left", "steer_right")}
        self.axle = self.model.site("rear_axle").id
        self.torque_limit = float(self.model.actuator("rear_left").forcerange[1])

    def yaw(self) -> float:
        """The chassis' yaw in (-pi, pi]."""
        w, qx, qy, qz = self.data.qpos[3:7]
        return math.atan2(2 * (w * qz + qx * qy), 1 - 2 * (qy * qy + qz * qz))

    def measure(self) -> np.ndarray:
        """x, y of the rear axle, the yaw in (-pi, pi], the bicycle steering angle."""
        d = self.data
        left = d.qpos[self.joint["steer_left"].qposadr[0]]
        right = d.qpos[self.joint["steer_right"].qposadr[0]]
        x, y = d.site_xpos[self.axle][:2]
        return np.array([x, y, self.yaw(), bicycle(left, right, self.length, self.half_track)])

    def command(self, speed: float, phi: float) -> None:
        """Rear wheel speeds for the axle speed (each wheel on its own radius of the turn)
        and the knuckle angles of phi."""
        turn = math.tan(phi) / self.length
        ctrl, half = self.data.ctrl, self.half_track
        ctrl[self.actuator["rear_left"]] = speed * (1 - half * turn) / self.wheel_radius
        ctrl[self.actuator["rear_right"]] = speed * (1 + half * turn) / self.wheel_radius
        ctrl[self.actuator["steer_left"]], ctrl[self.actuator["steer_right"]] = \
            ackermann(phi, self.length, half)

    def rear(self) -> tuple[np.ndarray, np.ndarray]:
        """The rear servos' torques and the rear wheels' slip speeds (rim minus the ground
        speed of the wheel's centre along the heading)."""
        d = self.data
        torque = np.array([d.actuator_force[self.actuator[n]] for n in ("rear_left", "rear_right")])
        yaw = self.yaw()
        heading = np.array([math.cos(yaw), math.sin(yaw)])
        forward, spin = d.qvel[0:2] @ heading, d.qvel[5]  # the chassis' speed and yaw rate
        slip = []
        for name, side in (("rear_left", 1.0), ("rear_right", -1.0)):
            rim = d.qvel[self.joint[name].dofadr[0]] * self.wheel_radius
            slip.append(rim - (forward - side * self.half_track * spin))
        return torque, np.array(slip)


def drive(package, t_final: float, rate: int = RATE, car: Car | None = None,
          noise: tuple[float, float] | None = None, seed: int = 0, **settings) -> Run:
    """Run the controller (the model's eps, gamma, limits, rate limits, hold and sampling,
    unless ``settings`` override them) on the car (default: car.xml) for t_final seconds
    from rest at the origin. noise: (position m, angle rad) standard deviations of Gaussian
    measurement noise added to what the controller is given (angle noise on the states in
    radians)."""
    car = car or Car(package.PARAMETERS["L"])
    substeps = round(1.0 / (rate * car.model.opt.timestep))
    controller = package.SampledController(**settings)
    angles = [package.STATES.index(name) for name in package.ANGLES]
    ticks, n = int(round(t_final * rate)), len(package.STATES)
    rng = np.random.default_rng(seed)
    radians = [k for k, name in enumerate(package.STATES)
               if k in angles or package.UNITS["states"].get(name) == "rad"]
    scale = np.array([noise[1] if k in radians else noise[0] for k in range(n)]) \
        if noise else None
    rows = {"t": np.empty(ticks), "pose": np.empty((ticks, n)), "controls": np.empty((ticks, 2)),
            "torque": np.empty((ticks, 2)), "slip": np.empty((ticks, 2)),
            "held": np.zeros(ticks, dtype=bool)}
    phi_command, unwrapped = 0.0, None
    for k in range(ticks):
        t = k / rate
        measured = car.measure()
        given = measured if scale is None else measured + scale * rng.standard_normal(n)
        speed, steer = controller(given, t)
        phi_command += steer / rate  # the steering rate, integrated over the tick
        car.command(speed, phi_command)
        car.mujoco.mj_step(car.model, car.data, nstep=substeps)
        if unwrapped is None:
            unwrapped = measured.copy()
        else:
            step = measured - unwrapped
            step[angles] = np.remainder(step[angles] + math.pi, 2 * math.pi) - math.pi
            unwrapped = unwrapped + step
        rows["t"][k] = t
        rows["pose"][k] = unwrapped
        rows["controls"][k] = speed, steer
        rows["torque"][k], rows["slip"][k] = car.rear()
        rows["held"][k] = controller.holding
    return Run(torque_limit=car.torque_limit, **rows)


def errors(run: Run, target) -> tuple[float, float]:
    """The final position error (m) and heading error (rad)."""
    return (float(np.hypot(*(run.pose[-1, :2] - np.asarray(target[:2])))),
            abs(math.remainder(run.pose[-1, 2] - target[2], 2 * math.pi)))


def figure(run: Run, kinematic, package, path: Path,
           title: str = "car_mujoco: parallel parking, no slow-down",
           robot: tuple[str, str] = ("MuJoCo car, 500 Hz", "tab:red"), extra=(),
           legend_below: bool = False) -> None:
    """The path against simulate()'s prediction, and both commands against their limits.
    robot: the plant path's label and colour; extra: more paths on the plane, as (x, y,
    colour, label); legend_below: the plane's legend under it (a wide, flat plane)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (plane, speed, steer) = plt.subplots(1, 3, figsize=(14, 4))
    plane.plot(kinematic.x[:, 0], kinematic.x[:, 1], color="0.6", linewidth=2.5,
               label="simulate() (kinematic pi_eps)")
    plane.plot(run.pose[:, 0], run.pose[:, 1], color=robot[1], linewidth=1, label=robot[0])
    for x, y, color, label in extra:
        plane.plot(x, y, color=color, linewidth=0.6, label=label)
    plane.plot(*package.TARGET[:2], "k*", markersize=12, label="target")
    plane.set_aspect("equal")
    plane.set_xlabel("x (m)")
    plane.set_ylabel("y (m)")
    if legend_below:
        plane.legend(loc="upper center", bbox_to_anchor=(0.5, -0.45), fontsize=8, ncol=2)
    else:
        plane.legend(loc="best", fontsize=8)
    plane.set_title(title)
    for ax, k, name in ((speed, 0, "drive"), (steer, 1, "steer")):
        unit = package.UNITS["controls"][name]
        ax.plot(run.t, run.controls[:, k], linewidth=0.7, label=f"{name} command")
        for sign in (-1, 1):
            ax.axhline(sign * package.LIMITS[name], color="k", linestyle=":", linewidth=1)
        ax.set_xlabel("t (s)")
        ax.set_ylabel(f"{name} ({unit})")
        ax.set_title(f"{name}: limit {package.LIMITS[name]:g} {unit}, rate limit "
                     f"{package.RATE_LIMITS[name]:g} {unit}/s")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    sys.path.insert(0, str(ROOT))
    from gradflow_codegen.codegen.pipeline import generate, import_package

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("-o", "--outdir", default=str(ROOT / "build" / "car_example"))
    parser.add_argument("--t-final", type=float, default=30.0)
    args = parser.parse_args(argv)
    outdir = Path(args.outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    _, result = generate(str(MODEL), outdir / "packages")
    package = import_package(result.path)
    run = drive(package, args.t_final)
    kinematic = package.simulate(t_final=args.t_final)
    position, heading = errors(run, package.TARGET)
    print(f"final position error {position:.4f} m, heading error {heading:.4f} rad")
    for key, value in run.report(package).items():
        print(f"{key}: {np.round(value, 4)}")
    figure(run, kinematic, package, outdir / "car_mujoco.png")
    print(f"wrote {outdir / 'car_mujoco.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
