"""The generated controller on a physics-engine plant: MuJoCo's differential drive
(examples/diffdrive/), at 500 Hz on the measured pose, within its wheel-rate limits."""

from __future__ import annotations

import importlib.util
import math
import sys

import numpy as np
import pytest

from gradflow_codegen.analysis.feasibility import parked_time

from .conftest import ROOT
from .documented import assert_documented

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
    assert_documented("diffdrive.position", 100 * np.hypot(*(run.pose[-1, :2] - target[:2])))
    assert_documented("diffdrive.heading", drive.heading_error(run, target[2]))
    assert_documented("diffdrive.change", np.max(np.abs(np.diff(run.commands, axis=0))) * drive.RATE)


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
    assert_documented("car.parked", parked_time(run.t, run.pose, package.TARGET, [2]))
    assert_documented("car.position", 100 * position)
    assert_documented("car.heading", heading)
    assert_documented("car.peak", float(np.max(report["peak / limit"])))
    assert_documented("car.change", float(np.max(report["change / (rate limit dt)"])))
    assert_documented("car.slip", report["largest slip"])
    # what the page says of fixed sampling on the same car
    fixed = drive.drive(package, t_final=50.0, sampling="fixed")
    assert_documented("car.fixed_parked", parked_time(fixed.t, fixed.pose, package.TARGET, [2]))


TRUCK = ROOT / "models" / "truck_trailer.yaml"


@pytest.mark.slow
def test_the_truck_with_a_trailer_parks_within_150_s(generated):
    """A 1:10 RC truck pulling a passive trailer on a hitch (degree 4), 0.3 m sideways, at the
    model's own settings (1 m/s, 2.5 m/s^2, adaptive sampling): within 5 cm and 0.05 rad of
    the spot (both headings) within 150 s, every command and tick-to-tick change within its
    limits, no jack-knife (the hitch angle stays below 60 degrees); until it is parked the
    rear tyres spin or their servos saturate on less than 3 % of the ticks (2.5 m/s^2 is
    close to what 1.3 kg on the driven axle can transmit to a 2.7 kg train)."""
    truck, package = example("truck_trailer"), generated(TRUCK)
    run = truck.drive(package, t_final=80.0)  # (parked after about 54 s)
    parked = truck.parked_at(run, package.TARGET)
    assert parked <= 150.0
    position, heading = truck.car_example.errors(run, package.TARGET)
    assert position < 0.05 and heading < 0.05, (position, heading)
    assert truck.largest_hitch_angle(run) < math.radians(60)
    report = run.report(package)
    assert np.all(report["peak / limit"] <= 1 + 1e-9), report
    assert np.all(report["change / (rate limit dt)"] <= 1 + 1e-6), report
    manoeuvre = run.t <= parked
    spinning = np.mean(np.any(np.abs(run.slip[manoeuvre]) > truck.car_example.SPIN, axis=1))
    saturated = np.mean(np.any(np.abs(run.torque[manoeuvre]) >= 0.99 * run.torque_limit,
                               axis=1))
    assert spinning < 0.03 and saturated < 0.03, (spinning, saturated)
    assert_documented("truck.spinning", 100 * spinning, relative=0.1)
    assert_documented("truck.parked", parked)
    for key, sampling in (("truck.kinematic_fixed", "fixed"),  # the kinematic model, as
                          ("truck.kinematic_adaptive", "adaptive")):  # the page compares
        kinematic = package.simulate(t_final=250.0, sampling=sampling, hold=0)
        assert_documented(key, parked_time(kinematic.t, kinematic.x, package.TARGET, [2, 4]))
    parked = {}  # docs/method.md: at the sampling instants (a long interval's dithers sweep
    for key, epsilon in (("truck.fixed_0.1", 0.1), ("truck.fixed_0.4", 0.4),  # through the
                         ("truck.fixed_0.8", 0.8)):  # spot between them, long before it parks)
        kinematic = package.simulate(t_final=400.0, sampling="fixed", epsilon=epsilon, hold=0,
                                     keep="samples")
        parked[epsilon] = parked_time(kinematic.t, kinematic.x, package.TARGET, [2, 4])
        assert_documented(key, parked[epsilon])
    assert parked[0.4] < min(parked[0.1], parked[0.8])  # neither the shortest nor the longest
    assert_documented("truck.position", 100 * position)
    assert_documented("truck.hitch", truck.largest_hitch_angle(run))


def releases_near(run, target, within: float = 0.02) -> int:
    """How often the hold released (a held tick followed by one that is not) while the true
    position was within `within` of the target."""
    released = np.flatnonzero(run.held[:-1] & ~run.held[1:]) + 1
    distance = np.hypot(run.pose[released, 0] - target[0], run.pose[released, 1] - target[1])
    return int(np.sum(distance < within))


@pytest.mark.slow
@pytest.mark.parametrize("name, t_final, seeds", [
    ("diffdrive", 40.0, (1, 2)), ("car", 30.0, (1, 2)),
    ("truck_trailer", 110.0, (1,)),  # (its first sample within the hold: about 96 s)
])
def test_noise_does_not_restart_a_manoeuvre_at_the_target(generated, name, t_final, seeds):
    """2 mm / 0.01 rad of measurement noise: the hold starts at the target and no release
    (a restarted manoeuvre) happens while the robot is within 2 cm of it."""
    module = example(name)
    package = generated({"diffdrive": MODEL, "car": CAR, "truck_trailer": TRUCK}[name])
    target = np.asarray(package.TARGET)
    for seed in seeds:
        run = module.drive(package, t_final=t_final, noise=(0.002, 0.01), seed=seed)
        assert np.any(run.held), (name, seed)
        assert releases_near(run, target) == 0, (name, seed)
