"""Degree 3 (docs/method.md, degree 3): the car and the chained form, their claims, and the basis rules."""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest
import yaml
from scipy.integrate import solve_ivp

from gradflow_codegen.derivation.frequencies import default_frequencies, resonance
from gradflow_codegen.frontend.basis_entries import Bracket
from gradflow_codegen.errors import ModelError
from gradflow_codegen.frontend.model import load_model

from .conftest import ROOT, assert_close, slope
from .documented import assert_documented

MODELS = ROOT / "models"
CHAINED, CAR = MODELS / "chained_form_4.yaml", MODELS / "car_stabilize.yaml"
PARK, OBSTACLES = MODELS / "car_parallel_park.yaml", MODELS / "car_obstacles.yaml"
EPSILONS = [0.1, 0.05, 0.025, 0.0125]


@pytest.mark.parametrize("path", [CHAINED, CAR], ids=["chained", "car"])
def test_one_interval_moves_eps_F_a_up_to_eps_to_the_four_thirds(path, generated, rng):
    """x(t_j + eps) - x(t_j) - eps F a = O(eps^(4/3)) for random states and a (DOP853)."""
    package = generated(path)
    for _ in range(3):
        x0, a = rng.uniform(-0.5, 0.5, 4), rng.uniform(-1, 1, 4)
        errors = []
        for eps in EPSILONS:
            def rhs(t, x):
                return package.vector_fields(x, t) @ package.control_law(a, t, 0.0, eps)
            end = solve_ivp(rhs, (0, eps), x0, method="DOP853", rtol=1e-12, atol=1e-14).y[:, -1]
            errors.append(np.linalg.norm(end - x0 - eps * package.F(x0) @ a))
        assert slope(EPSILONS, errors) >= 1.2, errors


@pytest.mark.slow
@pytest.mark.parametrize("path", [CHAINED, CAR], ids=["chained", "car"])
def test_pi_eps_converges_to_the_gradient_flow(path, generated):
    """Max error at the sampling instants on [0, 2] as eps halves 0.1 -> 0.0125; the prototype's
    prototype: orders 0.6-0.8 (chained form 0.089, 0.055, 0.035, 0.024)."""
    package = generated(path)
    errors = []
    for eps in EPSILONS:
        settings = dict(t_final=2.0, epsilon=eps, substeps=100, keep="samples")
        pi = package.simulate(**settings)
        flow = package.simulate(mode="gradient", **settings)
        errors.append(np.max(np.abs(pi.x - flow.x)))
    assert slope(EPSILONS, errors) >= 0.5, errors
    assert errors[-1] < 0.03, errors
    if path == CHAINED:
        for k, error in enumerate(errors, 1):
            assert_documented(f"gallery.chained4.error{k}", error, relative=0.02)
    else:
        for k in range(1, len(errors)):
            assert_documented(f"gallery.car.order{k}", math.log2(errors[k - 1] / errors[k]),
                              absolute=0.006)


@pytest.mark.parametrize("path, by", [(CHAINED, 9.0), (CAR, 9.0)], ids=["chained", "car"])
def test_degree_3_systems_are_stabilized(path, by, generated):
    package = generated(path)
    trajectory = package.simulate(keep="samples")  # between samples it oscillates, O(eps^(1/3))
    distance = np.linalg.norm(trajectory.x, axis=1)
    assert np.all(distance[trajectory.t >= by] < 1e-3)
    # exponentially: a factor of at least 5 every 3 time units after t = 3
    at = [distance[np.searchsorted(trajectory.t, t)] for t in (3, 6, 9)]
    assert at[1] < at[0] / 5 and at[2] < at[1] / 5, at
    if path == CHAINED:
        assert_documented("gallery.chained4.final", distance[-1], relative=0.02)
    else:  # the first sampling instant from which it stays within 1e-3
        assert_documented("gallery.car.below", trajectory.t[np.flatnonzero(distance >= 1e-3)[-1] + 1],
                          absolute=0.051)
        classical = package.simulate(mode="classical", keep="final")  # docs/guide.md
        assert_documented("car.classical", np.linalg.norm(classical.x[-1]), relative=0.05)


def test_the_car_parks_sideways(generated):
    package = generated(PARK)
    trajectory = package.simulate()
    target = np.array(package.TARGET)
    end = trajectory.x[-1]
    assert np.hypot(*(end[:2] - target[:2])) < 1e-12  # (the gallery: within 1e-12 at t = 15)
    assert abs(end[2] - target[2]) < 0.02 and abs(end[3]) < 0.02
    assert np.max(np.abs(trajectory.x[:, 1] - 0.25)) >= 0.25  # it really moved sideways


def test_the_car_avoids_the_obstacles_with_its_steering_bounded(generated):
    package = generated(OBSTACLES)
    model = load_model(str(OBSTACLES))
    phi_max = dict(model.plant.parameters)["phi_max"]
    for mode in ("pi", "gradient"):
        trajectory = package.simulate(mode=mode)  # every RK4 step is a row
        clearance = model.objective.obstacles.clearances(trajectory.x[:, :2])
        steering = np.max(np.abs(trajectory.x[:, 3]))
        final = np.linalg.norm(trajectory.x[-1] - package.TARGET)
        assert clearance.min() > 0.2, (mode, clearance.min())
        assert steering < 0.5 * phi_max and final < 1e-3
        if mode == "pi":
            assert_documented("gallery.car_obstacles.clearance", clearance.min(), relative=0.02)
            assert_documented("gallery.car_obstacles.steering", steering / phi_max,
                              relative=0.02)
            assert_documented("gallery.car_obstacles.final", final)


def test_the_package_keeps_the_nested_basis(generated):
    package = generated(CAR)
    assert package.BASIS == {"fields": ["drive", "steer"],
                             "brackets": [["drive", "steer"], ["drive", ["drive", "steer"]]],
                             "kappa": [1, 3]}
    assert package.brackets([0.1, 0.2, 0.3, 0.4]).shape == (4, 2)


def test_the_c_loop_runs_the_symbolic_degree_3_law_and_the_controller_matches_it(generated):
    package = generated(CAR)
    settings = dict(t_final=0.6, substeps=60)
    run = package.simulate(limits={}, **settings)
    # the loop's controls are the law derived by sympy (control_law), a frozen at each t_j
    for j, t_j in enumerate(run.t_samples[:-1]):
        rows = slice(j * 60, (j + 1) * 60)
        a = package.coefficients(run.x[j * 60], t_j)
        law = package.control_law(np.tile(a, (60, 1)), run.t[rows], np.full(60, t_j))
        assert_close(run.u[rows], law, 1e-11, f"controls of interval {j}")
    limited = package.simulate(limits={"drive": 5.0, "steer": 5.0}, **settings)
    controller = package.SampledController(limits={"drive": 5.0, "steer": 5.0})
    assert limited.stretch.max() > 1
    for t, x, u in list(zip(limited.t, limited.x, limited.u))[:-1]:
        assert_close(controller(x, t), u, 1e-9, f"controller at t = {t}")


# -- the basis rules --------------------------------------------------------------------

def test_the_screen_rederives_the_degree_3_defaults():
    pair, first, second = Bracket((0, 1)), Bracket((0, 0, 1)), Bracket((1, 0, 1))
    # the car and the chained form: (1, 2) resonates (kappa + kappa = k3 on [[f_i,f_j],f_j])
    assert default_frequencies((pair, first)) == (1, 3)
    clash = resonance((pair, first), (1, 2))
    assert clash is not None and clash.size == Fraction(4, 3) and len(clash.letters) == 3
    # the (2,3,5) system: (1, 2, 5) resonates by 1 + 4 = 5, (1, 2, 3) by 2 + 4 = 6
    assert default_frequencies((pair, first, second)) == (1, 5, 3)
    assert resonance((pair, first, second), (1, 2, 5)).size == Fraction(7, 6)
    assert resonance((pair, first, second), (1, 2, 3)).size == 1
    assert resonance((pair, first), (1, 1)) is not None  # an S2 kappa equal to an S3 k
    assert resonance((pair, first, second), (1, 5, 3)) is None


def write(tmp_path, basis) -> str:
    data = yaml.safe_load(CAR.read_text())
    data["basis"] = basis
    path = tmp_path / "car.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return str(path)


@pytest.mark.parametrize("brackets, field, message", [
    ([["drive", ["steer"]]], "basis.brackets[0][1]", "inner pair"),
    ([[["drive", "steer"], "steer"]], "basis.brackets[0][0]", "control name first"),
    ([["steer", ["drive", "drive"]]], "basis.brackets[0][1]", "identically zero"),
    ([["drive", ["drive", ["drive", ["drive", "steer"]]]]], "basis.brackets[0][1][1]",
     "degree 5"),
    ([["drive", ["steer", ["drive", "steer"]]]], "basis.brackets[0]", "changes the outer field"),
    ([["drive", ["steer", "wheel"]]], "basis.brackets[0][1][1]", "one of the controls"),
    ([["drive", "steer"], ["drive", ["steer", "drive"]], ["drive", ["drive", "steer"]]],
     "basis.brackets[2]", "listed twice"),
])
def test_malformed_nested_brackets_are_refused_naming_the_entry(brackets, field, message,
                                                                tmp_path):
    path = write(tmp_path, {"fields": ["drive", "steer"], "brackets": brackets})
    with pytest.raises(ModelError) as error:
        load_model(path)
    assert f": {field}:" in str(error.value) and message in str(error.value), str(error.value)


def test_three_distinct_fields_are_refused_with_what_would_be_needed(tmp_path):
    data = yaml.safe_load(CAR.read_text())
    data["vector_fields"]["extra"] = [0, 0, 1, 0]
    data["basis"] = {"fields": ["drive", "steer", "extra"],
                     "brackets": [["drive", ["steer", "extra"]]]}
    path = tmp_path / "three.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    with pytest.raises(ModelError, match=r"basis\.brackets\[0\]: the bracket of drive with "
                                         r"\[steer, extra\] brackets three different fields"):
        load_model(str(path))


FIVE = {"name": "system_235", "states": ["x1", "x2", "x3", "x4", "x5"],
        "vector_fields": {"f1": [1, 0, 0, 0, 0], "f2": [0, 1, "x1", "x1**2/2", "x1*x2"]},
        "potential": "x1**2 + x2**2 + x3**2 + x4**2 + x5**2",
        "basis": {"fields": ["f1", "f2"],
                  "brackets": [["f1", "f2"], ["f1", ["f1", "f2"]], ["f2", ["f1", "f2"]]]},
        "simulation": {"x0": [0.5, -0.5, 0.3, 0.2, -0.1], "substeps": 100}}


@pytest.mark.parametrize("kappa, field, message", [
    ([1, 2], "basis.kappa", "expected 3 naturals"),
    ([1, 2, 3], "basis.kappa[2]", "the word (f1 f2 f1) of [f1, [f1, f2]]'s cos(2w), "
                                  "[f1, [f1, f2]]'s cos(4w) and [f2, [f1, f2]]'s cos(6w)"),
    ([10, 2, 5], "basis.kappa[2]", "[f1, f2]'s sin(10w) and [f2, [f1, f2]]'s cos(10w)"),
    ([1, 2, 5], "basis.kappa[2]", "eps^(7/6)"),
])
def test_bad_or_resonant_frequencies_exit_2(kappa, field, message, tmp_path, capsys):
    from gradflow_codegen.cli import main

    data = {**FIVE, "basis": {**FIVE["basis"], "kappa": kappa}}
    path = tmp_path / "system_235.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    assert main([str(path), "-o", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and field in err[0] and message in err[0], err
    assert not (tmp_path / "out").exists()


def test_the_235_system_runs_with_the_screened_frequencies(tmp_path, generated):
    path = tmp_path / "system_235.yaml"
    path.write_text(yaml.safe_dump(FIVE, sort_keys=False))
    package = generated(path)
    assert package.BASIS["kappa"] == [1, 5, 3]
    trajectory = package.simulate(t_final=12, keep="samples")
    assert np.linalg.norm(trajectory.x[-1]) < 1e-2 * np.linalg.norm(trajectory.x[0])
