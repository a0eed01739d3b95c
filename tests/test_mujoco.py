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
#: Long enough to arrive within the wheel budget (about 33 s) and to sit there a while.
T_FINAL = 50.0


def example(name: str = "diffdrive"):
    spec = importlib.util.spec_from_file_location(
        f"{name}_example", ROOT / "examples" / name / "drive.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclass looks itself up there
    spec.loader.exec_module(module)
    return module


@pytest.mark.slow
def test_the_robot_reaches_its_target_within_its_wheel_budget_on_the_plant(generated):
    drive, package = example(), generated(MODEL)
    run = drive.drive(package, t_final=T_FINAL)
    target = np.array(package.TARGET)
    assert np.hypot(*(run.pose[-1, :2] - target[:2])) < 0.02
    assert drive.heading_error(run, target[2]) < 0.05
    # the wheel budget (an actuators block): every command within its limit, every
    # tick-to-tick change within rate_limit * dt, sampling instants included
    assert np.all(np.abs(run.commands) <= package.LIMITS["left"] * (1 + 1e-9))
    assert np.all(np.abs(np.diff(run.commands, axis=0))
                  <= package.RATE_LIMITS["left"] / drive.RATE * (1 + 1e-6))
    assert drive.deviation(run, package.simulate(t_final=T_FINAL)) < PATH_TOLERANCE
    # the controller was fed the tracker's heading in (-pi, pi]
    assert np.all(np.abs(run.measured) <= math.pi)


@pytest.mark.slow
def test_with_noise_the_hold_keeps_the_wheels_still_after_arrival(generated):
    """2 mm / 0.01 rad of measurement noise: without a hold the robot would dither at the
    target forever; with the model's hold the wheel commands are exactly 0 on at least 90 %
    of the ticks after it arrives (its first sample within the hold distance)."""
    drive, package = example(), generated(MODEL)
    target = np.array(package.TARGET)
    for seed in (3, 4):
        run = drive.drive(package, t_final=T_FINAL, noise=(0.002, 0.01), seed=seed)
        distance = np.hypot(run.pose[:, 0] - target[0], run.pose[:, 1] - target[1])
        assert np.any(run.held[: -5 * drive.RATE])  # arrived 5 s before the end, at least
        arrived = int(np.argmax(run.held))
        still = np.all(run.commands[arrived:] == 0, axis=1)
        assert still.mean() >= 0.9, (seed, still.mean())
        assert distance[-1] < 0.05 and drive.heading_error(run, target[2]) < 0.05


CAR = ROOT / "models" / "car_mujoco.yaml"


@pytest.mark.slow
def test_the_car_parks_at_the_models_own_settings(generated):
    """The rear-wheel-drive Ackermann car, 0.2 m sideways from its parking spot, at the
    model's own eps and gamma (no slow-down), parks within 30 s (adaptive sampling: 9.5 s to
    5 cm and 0.05 rad; 70 s or more with every interval eps long): rate limits and the warp
    keep every command
    within its limit and every tick-to-tick change within rate_limit * dt (sampling instants
    included), so the tyres do not spin and the car ends within 5 cm and 0.05 rad."""
    drive, package = example("car"), generated(CAR)
    run = drive.drive(package, t_final=30.0)
    position, heading = drive.errors(run, package.TARGET)
    assert position < 0.05 and heading < 0.05, (position, heading)
    report = run.report(package)
    assert np.all(report["peak / limit"] <= 1 + 1e-9), report
    assert np.all(report["change / (rate limit dt)"] <= 1 + 1e-6), report
    # the plant's side of it: no wheel spins, no servo sits at its torque limit
    assert report["spinning share"] < 0.01 and report["saturated share"] < 0.01, report
    assert run.controls[0].tolist() == [0.0, 0.0]  # no step from rest
