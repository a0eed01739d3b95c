"""What the paper claims about its examples (section 5), checked on the shipped models."""

from __future__ import annotations

import numpy as np
import pytest

from gradflow_codegen.frontend.model import load_model

from .conftest import ROOT
from .documented import assert_documented
from .kitty import xc, yc

MODELS = ROOT / "models"


def distance(trajectory, target):
    return np.linalg.norm(trajectory.x - np.asarray(target), axis=-1)


def test_exponential_stabilization_stays_under_the_paper_bound(generated):
    package = generated(MODELS / "unicycle_stabilize.yaml")
    target, gamma, epsilon = np.array([1, -1, np.pi]), 1.0, 0.1
    trajectory = package.simulate([0, 0, 0], 0, 6, keep="samples")
    t = trajectory.t
    bound = np.linalg.norm(target) * np.exp(-2 * gamma * (t - epsilon))
    on = t >= epsilon - 1e-12
    assert np.all(distance(trajectory, target)[on] <= bound[on])
    classical = package.simulate([0, 0, 0], 0, 6, mode="classical")
    assert distance(classical, target)[-1] < 1e-2
    assert np.all(np.diff(distance(classical, target)[::500]) < 0)


def test_polynomial_stabilization_stays_under_the_paper_bound(generated):
    package = generated(MODELS / "unicycle_polynomial.yaml")
    target, gamma, epsilon = np.array([0.5, -0.5, np.pi / 2]), 1.0, 0.1
    trajectory = package.simulate([0, 0, 0], 0, 10, keep="samples")
    on = trajectory.t >= epsilon - 1e-12
    t = trajectory.t[on]
    bound = (np.linalg.norm(target) ** -2 + 8 * gamma * (t - epsilon)) ** -0.5
    assert np.all(distance(trajectory, target)[on] <= bound)
    classical = package.simulate([0, 0, 0], 0, 10, mode="classical")
    assert distance(classical, target)[-1] < 0.2 < distance(classical, target)[0]


def test_pi_eps_solutions_converge_to_the_gradient_flow(generated):
    """Largest deviation at the sampling instants on [0, 2] from the exact gradient flow
    x* + (x0 - x*) exp(-2 gamma t), as eps halves; observed order at least 0.4."""
    package = generated(MODELS / "unicycle_stabilize.yaml")
    target = np.array([1, -1, np.pi])
    errors = []
    for epsilon in (0.2, 0.1, 0.05, 0.025):
        trajectory = package.simulate([0, 0, 0], 0, 2, epsilon=epsilon, keep="samples")
        exact = target - target * np.exp(-2 * trajectory.t)[:, None]
        errors.append(np.max(np.linalg.norm(trajectory.x - exact, axis=1)))
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(orders >= 0.4), (errors, orders)
    assert np.log2(errors[0] / errors[-1]) / 3 >= 0.4
    for key, order in zip(("gallery.stabilize.order1", "gallery.stabilize.order2",
                           "gallery.stabilize.order3"), orders):
        assert_documented(key, order, absolute=0.006)


@pytest.mark.parametrize("mode, bound", [("pi", 0.8), ("classical", 1.3)])
def test_lipschitz_kink_is_tracked_with_bounded_error(generated, mode, bound):
    package = generated(MODELS / "unicycle_track_kink.yaml")
    trajectory = package.simulate(t_final=40, mode=mode)
    t = trajectory.t
    reference = np.stack([t, 0.5 * np.abs(t - 10), 0 * t], axis=1)
    error = np.linalg.norm(trajectory.x - reference, axis=1)
    assert np.max(error[t >= 5]) <= bound
    assert error[0] > bound  # it did have to catch up
    assert_documented(f"gallery.kink.{mode}", np.max(error[t >= 5]))


@pytest.mark.parametrize("mode", ["pi", "classical"])
def test_non_lipschitz_parabola_error_grows(generated, mode):
    package = generated(MODELS / "unicycle_track_parabola.yaml")
    trajectory = package.simulate(t_final=30, mode=mode)
    t = trajectory.t
    reference = np.stack([t, 0.1 * t**2, 0 * t], axis=1)
    error = np.linalg.norm(trajectory.x - reference, axis=1)
    windows = [np.max(error[(t >= start) & (t < start + 5)]) for start in range(5, 30, 5)]
    assert np.all(np.diff(windows) > 0), windows
    assert windows[-1] > 1.5 * windows[0]
    assert_documented(f"gallery.parabola.{mode}", windows[-1] / windows[0], relative=0.03)


@pytest.mark.parametrize("epsilon", [0.25, 0.1])
@pytest.mark.parametrize("mode", ["pi", "classical"])
def test_obstacles_are_avoided_and_the_target_reached(generated, epsilon, mode):
    package = generated(MODELS / "unicycle_obstacles.yaml")
    obstacles = load_model(str(MODELS / "unicycle_obstacles.yaml")).objective.obstacles
    trajectory = package.simulate(mode=mode, epsilon=epsilon)  # every RK4 substep
    clearance = obstacles.clearances(trajectory.x[:, list(obstacles.coordinates)])
    assert clearance.min() > 0.2, clearance.min()  # never inside an obstacle nor outside W
    assert trajectory.t[-1] == pytest.approx(100)
    final = np.linalg.norm(trajectory.x[-1] - [-2, 1, 0])
    assert final < 1e-2
    keys = {  # the gallery's, spelled out: tests/test_documented.py sees what is asserted
        (0.25, "pi"): ("gallery.obstacles.pi.clearance", "gallery.obstacles.pi.final"),
        (0.25, "classical"): ("gallery.obstacles.classical.clearance",
                              "gallery.obstacles.classical.final"),
        (0.1, "pi"): ("gallery.obstacles_eps0.1.pi.clearance", "gallery.obstacles_eps0.1.pi.final"),
        (0.1, "classical"): ("gallery.obstacles_eps0.1.classical.clearance",
                             "gallery.obstacles_eps0.1.classical.final")}
    clearance_key, final_key = keys[epsilon, mode]
    assert_documented(clearance_key, clearance.min(), relative=0.02)
    assert_documented(final_key, final)


def test_kitty_tracking_feasible_beats_infeasible(generated):
    """The paper: oscillations from the non-feasible reference shrink when it is feasible."""
    errors = {}
    for name in ("unicycle_track_kitty", "unicycle_track_kitty_feasible"):
        package = generated(MODELS / f"{name}.yaml")
        trajectory = package.simulate()  # every RK4 step, as the gallery draws it
        s = 0.1 * trajectory.t
        reference = 0.01 * np.stack([xc(s), yc(s)], axis=1)
        late = trajectory.t >= 0.25 * trajectory.t[-1]  # the last three quarters
        errors[name] = np.max(np.linalg.norm(trajectory.x[late, :2] - reference[late], axis=1))
    assert errors["unicycle_track_kitty_feasible"] < 0.5 * errors["unicycle_track_kitty"], errors
    assert_documented("gallery.kitty.error", errors["unicycle_track_kitty"], relative=0.02)
    assert_documented("gallery.kitty_feasible.error", errors["unicycle_track_kitty_feasible"],
                      relative=0.02)
    assert_documented("gallery.kitty_feasible.smaller", errors["unicycle_track_kitty"]
                      / errors["unicycle_track_kitty_feasible"], relative=0.02)


@pytest.mark.parametrize("epsilon", [0.25, 0.1])
def test_safe_sampling_keeps_the_artificial_potential_out_of_the_obstacles(generated, epsilon):
    """docs/method.md, obstacles: with K = 0.1 the artificial potential's pi_eps run used to
    reach the target only by crossing obstacles (a sampled step jumped over the 1/phi
    barrier). Safe sampling keeps every interval's reach within half the clearance: no RK4
    step enters an obstacle, and the run stays where the potential's barrier holds it."""
    path = ROOT / "tests" / "models" / "unicycle_obstacles_artificial.yaml"
    package, obstacles = generated(path), load_model(str(path)).objective.obstacles
    trajectory = package.simulate(mode="pi", epsilon=epsilon)
    clearance = obstacles.clearances(trajectory.x[:, list(obstacles.coordinates)])
    assert clearance.min() > 0


@pytest.mark.parametrize("K", [2, 3])
def test_navigation_with_small_K_stalls_in_a_local_minimum(generated, tmp_path, K):
    text = (MODELS / "unicycle_obstacles.yaml").read_text()
    path = tmp_path / "unicycle_obstacles.yaml"
    path.write_text(text.replace("K: 5", f"K: {K}"))
    package = generated(path)
    trajectory = package.simulate(mode="pi", keep="final")
    assert np.linalg.norm(trajectory.x[-1] - [-2, 1, 0]) > 0.1


@pytest.mark.parametrize("K", [6, 8, 10])
def test_navigation_with_large_K_is_too_flat_to_get_anywhere(generated, tmp_path, K):
    """docs/method.md, obstacles: K = 6, 8, 10 give a potential so flat that the robot barely moves."""
    text = (MODELS / "unicycle_obstacles.yaml").read_text()
    path = tmp_path / "unicycle_obstacles.yaml"
    path.write_text(text.replace("K: 5", f"K: {K}"))
    trajectory = generated(path).simulate(mode="pi", keep="final")
    assert np.linalg.norm(trajectory.x[-1] - [1, -1, 0]) < 1.5  # moved little in 100 s
    assert np.linalg.norm(trajectory.x[-1] - [-2, 1, 0]) > 2.5  # and is nowhere near x*


def test_beyond_the_unicycle_the_potential_falls_as_the_gallery_says(generated):
    """The three-input integrator and the time-varying fields (their gallery pages), and
    the fully actuated robot, whose solutions follow the gradient flow without dithers."""
    integrator = generated(MODELS / "nonholonomic_integrator_3.yaml")
    run = integrator.simulate(keep="samples")
    potential = integrator.potential(run.x, run.t)
    assert potential[-1] < 1e-12 < potential[0], potential[[0, -1]]
    assert_documented("gallery.integrator3.start", potential[0], relative=0.01)
    varying = generated(MODELS / "unicycle_varying_gains.yaml")
    run = varying.simulate(keep="samples")
    assert_documented("gallery.varying_gains.pi", varying.potential(run.x, run.t)[-1],
                      relative=0.2)  # (stated with one digit)
    robot = generated(MODELS / "omnidirectional_robot.yaml")
    flow = robot.simulate(mode="gradient")
    for mode in ("classical", "pi"):  # no dithers: only a frozen (pi) or not (classical)
        run = robot.simulate(mode=mode)
        distance = np.max(np.linalg.norm(run.x - flow.x, axis=1))
        if mode == "classical":  # the flow itself, up to Dormand-Prince's tolerance
            assert distance < 1e-9, distance
        else:
            assert_documented("gallery.omnidirectional.pi", distance, relative=0.02)
