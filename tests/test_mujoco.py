"""The generated controller on a physics-engine plant: MuJoCo's differential drive
(examples/diffdrive/), at 500 Hz on the measured pose, within its wheel-rate limits."""

from __future__ import annotations

import importlib.util
import math
import sys

import numpy as np
import pytest

from .conftest import ROOT

mujoco = pytest.importorskip("mujoco", reason="mujoco is a test dependency (pip install -e .[test])")

MODEL = ROOT / "models" / "diffdrive.yaml"
#: The plant's path stays this close to simulate()'s kinematic prediction (measured 0.145 m:
#: the servos and the chassis' inertia round the zigzag's corners).
PATH_TOLERANCE = 0.2


def example():
    spec = importlib.util.spec_from_file_location(
        "diffdrive_example", ROOT / "examples" / "diffdrive" / "drive.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclass looks itself up there
    spec.loader.exec_module(module)
    return module


@pytest.mark.slow
def test_the_robot_reaches_its_target_within_limits_on_the_plant(generated):
    drive, package = example(), generated(MODEL)
    run = drive.drive(package, t_final=40.0)
    target = np.array(package.TARGET)
    assert np.hypot(*(run.pose[-1, :2] - target[:2])) < 0.02
    assert drive.heading_error(run, target[2]) < 0.05
    # what the limits promise: |v| <= 0.5, |omega| <= 3 give wheel rates <= 19 rad/s
    limits = package.LIMITS
    assert np.all(np.abs(run.controls) <= np.array([limits["v"], limits["omega"]]) * (1 + 1e-9))
    bound = (limits["v"] + drive.HALF_TRACK * limits["omega"]) / drive.WHEEL_RADIUS
    assert np.max(np.abs(run.commands)) <= min(bound, run.wheel_limit)
    assert drive.deviation(run, package.simulate(t_final=40.0)) < PATH_TOLERANCE
    # the controller was fed the tracker's heading in (-pi, pi]
    assert np.all(np.abs(run.measured) <= math.pi)
