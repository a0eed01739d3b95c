"""Park the MuJoCo truck with a trailer (truck_trailer.xml) with the generated controller of
models/truck_trailer.yaml.

    python examples/truck_trailer/drive.py [-o OUTDIR] [--t-final T]

generates the model (degree 4: the drive, the steering and three levels of brackets),
runs its ``SampledController`` at 500 Hz on the measured state (the truck's rear axle, its
yaw, the bicycle steering angle from the two knuckles, the trailer's yaw: the truck's plus
the hitch angle), at the model's own eps, gamma, limits and adaptive sampling, exactly as
examples/car/ drives the car (the same plant interface: rear-wheel speed servos, knuckles on
position servos). It reports the time to 5 cm and 0.05 rad, the final error, the largest
hitch angle (a jack-knife is 90 degrees or more), whether every command kept its limit and
rate limit, the rear wheels' slip and torque saturation, and writes a figure.
"""

from __future__ import annotations

import argparse
import importlib.util
import math
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
MODEL = ROOT / "models" / "truck_trailer.yaml"
MJCF = HERE / "truck_trailer.xml"
WHEEL_RADIUS = 0.04   # m, as in truck_trailer.xml
HALF_TRACK = 0.12     # m
#: Within this of the target's position (m) and of every heading (rad): parked.
PARKED = (0.05, 0.05)


def _car_example():
    """examples/car/drive.py: the plant interface and the control loop this example shares."""
    spec = importlib.util.spec_from_file_location("car_example", ROOT / "examples" / "car" /
                                                  "drive.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclass looks itself up there
    spec.loader.exec_module(module)
    return module


car_example = _car_example()


class Truck(car_example.Car):
    """The truck of truck_trailer.xml, measured with its trailer's heading."""

    def __init__(self, length: float):
        super().__init__(length, MJCF, WHEEL_RADIUS, HALF_TRACK)
        self.hitch = self.model.joint("hitch").qposadr[0]

    def measure(self) -> np.ndarray:
        """The car's four (x, y, yaw, phi) and the trailer's yaw in (-pi, pi]."""
        truck = super().measure()
        trailer = math.remainder(truck[2] + self.data.qpos[self.hitch], 2 * math.pi)
        return np.append(truck, trailer)


def drive(package, t_final: float, **settings):
    """Run the controller on the truck for t_final seconds from rest at the origin (see
    examples/car/drive.py's drive for ``settings``, ``noise`` and ``seed``)."""
    return car_example.drive(package, t_final, car=Truck(package.PARAMETERS["L"]), **settings)


def parked_at(run, target) -> float:
    """The first time within PARKED of the target, truck and trailer headings both (inf:
    never)."""
    sys.path.insert(0, str(ROOT))
    from gradflow_codegen.analysis.feasibility import parked_time

    return parked_time(run.t, run.pose, target, (2, 4), *PARKED)


def largest_hitch_angle(run) -> float:
    """max |theta0 - theta1| (rad) over the run."""
    return float(np.max(np.abs(np.remainder(run.pose[:, 2] - run.pose[:, 4] + math.pi,
                                            2 * math.pi) - math.pi)))


def figure(run, kinematic, package, path: Path) -> None:
    """The truck's and the trailer's paths against simulate()'s, and both commands (the
    car's figure, with the trailer's axle)."""
    hitch = package.PARAMETERS["d"]
    trailer = (run.pose[:, 0] - hitch * np.cos(run.pose[:, 4]),
               run.pose[:, 1] - hitch * np.sin(run.pose[:, 4]), "tab:orange",
               "its trailer's axle")
    car_example.figure(run, kinematic, package, path,
                       title="truck_trailer: 0.3 m sideways, adaptive sampling",
                       robot=("MuJoCo truck, 500 Hz", "tab:blue"), extra=(trailer,),
                       legend_below=True)


def main(argv: list[str] | None = None) -> int:
    sys.path.insert(0, str(ROOT))
    from gradflow_codegen.codegen.pipeline import generate, import_package

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("-o", "--outdir", default=str(ROOT / "build" / "truck_trailer_example"))
    parser.add_argument("--t-final", type=float, default=150.0)
    args = parser.parse_args(argv)
    outdir = Path(args.outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    _, result = generate(str(MODEL), outdir / "packages")
    package = import_package(result.path)
    run = drive(package, args.t_final)
    kinematic = package.simulate(t_final=args.t_final)
    position, heading = car_example.errors(run, package.TARGET)
    print(f"within {PARKED[0]} m and {PARKED[1]} rad at t = {parked_at(run, package.TARGET):.4g} s; "
          f"final position error {position:.4f} m, heading error {heading:.4f} rad; largest "
          f"hitch angle {largest_hitch_angle(run):.3f} rad")
    for key, value in run.report(package).items():
        print(f"{key}: {np.round(value, 4)}")
    figure(run, kinematic, package, outdir / "truck_trailer_mujoco.png")
    print(f"wrote {outdir / 'truck_trailer_mujoco.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
