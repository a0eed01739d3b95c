"""The generated package run against independent computations (sympy + lambdify + scipy)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from .conftest import MODEL_IDS, MODELS, ROOT, assert_close
from .reference import Reference

UNICYCLE = ROOT / "models" / "unicycle_stabilize.yaml"
VARYING = ROOT / "models" / "unicycle_varying_gains.yaml"
TESTS = ROOT / "tests" / "models"


def points(model, reference, rng, count=30):
    """Random (x, t) around x0 over the horizon, inside the domain of P."""
    found = 0
    while found < count:
        x = np.asarray(model.simulation.x0) + rng.standard_normal(model.n)
        t = float(rng.uniform(model.simulation.t0, model.simulation.t_final))
        with np.errstate(all="ignore"):
            if not np.isfinite(reference.potential(x, t)):
                continue
        found += 1
        yield x, t


@pytest.mark.parametrize("path", MODELS, ids=MODEL_IDS)
def test_generated_functions_match_sympy(path, generated, derived, rng):
    package, d = generated(path), derived(path)
    reference = Reference(d)
    gamma, epsilon = 0.8, 0.05
    for x, t in points(d.model, reference, rng):
        assert_close(package.vector_fields(x, t), reference.fields(x, t), 1e-12, "fields")
        assert_close(package.F(x, t), reference.F(x, t), 1e-12, "F")
        if d.basis.brackets:
            assert_close(package.brackets(x, t), reference.brackets(x, t), 1e-12, "brackets")
        assert_close(package.potential(x, t), reference.potential(x, t), 1e-12, "P")
        assert_close(package.gradient(x, t), reference.gradient(x, t), 1e-12, "grad P")
        a = reference.coefficients(x, t, gamma)
        assert_close(package.coefficients(x, t, None, gamma), a, 1e-10, "a")
        assert_close(package.control(x, t, None, gamma, epsilon),
                     reference.law(a, t, epsilon), 1e-9, "u")


@pytest.mark.parametrize("path, t0, epsilon", [(UNICYCLE, 0.0, None), (VARYING, 0.0, None),
                                               (VARYING, 0.5, 0.08)],
                         ids=["unicycle", "time-varying", "t0-off-the-grid"])
def test_pi_eps_matches_dop853_at_the_sampling_instants(path, t0, epsilon, generated, derived):
    """Against DOP853 of the paper's sampled loop, dithers in absolute time: also when t0 is
    not a multiple of eps (the phase ran from t_j for a while: 3.1e-2 off there)."""
    package, d = generated(path), derived(path)
    x0, gamma = np.asarray(d.model.simulation.x0), d.model.controller.gamma
    epsilon = epsilon or d.model.controller.epsilon
    trajectory = package.simulate(x0, t0, t0 + 30 * epsilon, epsilon=epsilon, keep="samples",
                                  substeps=100)
    expected = Reference(d).pi_samples(x0, t0, 30, epsilon, gamma)
    assert_close(trajectory.t, t0 + np.arange(31) * epsilon, 1e-12, "sampling instants")
    assert_close(trajectory.x, expected, 1e-6, "states")


def observed_order(errors):
    return [np.log2(coarse / fine) for coarse, fine in zip(errors, errors[1:])]


def test_gradient_mode_is_fourth_order(generated, derived):
    package, reference = generated(UNICYCLE), Reference(derived(UNICYCLE))
    x0 = np.array([0.3, -0.2, 0.5])
    exact = reference.gradient_flow(x0, 0.0, 2.0, 1.0)
    errors = [np.max(np.abs(package.simulate(x0, 0.0, 2.0, mode="gradient",
                                             substeps=s).x[-1] - exact)) for s in (5, 10, 20)]
    assert all(3.6 <= order <= 4.4 for order in observed_order(errors)), errors


@pytest.mark.parametrize("path, crosses", [(VARYING, False), (UNICYCLE, True)],
                         ids=["time-varying", "unicycle"])
def test_classical_solutions_are_within_1e_7_of_dop853_at_default_settings(path, crosses,
                                                                           generated, derived):
    """sqrt|a| has a kink of unbounded slope where a bracket coefficient changes sign: fixed
    RK4 steps lost their order there (1.4e-5 on the unicycle); the error-controlled
    sub-steps do not."""
    package, reference = generated(path), Reference(derived(path))
    model = derived(path).model
    trajectory = package.simulate(mode="classical")
    samples = trajectory.t[::model.simulation.substeps]
    a_bracket = package.coefficients(trajectory.x[::model.simulation.substeps], samples)[:, -1]
    assert np.any(np.sign(a_bracket) != np.sign(a_bracket[0])) == crosses

    def rhs(t, y):
        return reference.fields(y, t) @ reference.law(
            reference.coefficients(y, t, model.controller.gamma), t, model.controller.epsilon)

    exact = solve_ivp(rhs, (model.simulation.t0, samples[-1]),
                      np.asarray(model.simulation.x0, dtype=float), method="DOP853",
                      rtol=1e-11, atol=1e-13, t_eval=samples).y.T
    assert np.max(np.abs(trajectory.x[::model.simulation.substeps] - exact)) <= 1e-7


def test_trajectory_shapes_and_sampling_instants(generated):
    package = generated(UNICYCLE)
    trajectory = package.simulate([0, 0, 0], 0.5, 1.5, epsilon=0.1, substeps=8)
    assert trajectory.t.shape == (10 * 8 + 1,)
    assert trajectory.x.shape == (81, 3) and trajectory.u.shape == (81, 2)
    assert_close(trajectory.t[::8], 0.5 + 0.1 * np.arange(11), 1e-12, "sampling instants")
    assert np.all(np.diff(trajectory.t) > 0)
    final = package.simulate([0, 0, 0], 0.5, 1.5, epsilon=0.1, substeps=8, keep="final")
    assert final.x.shape == (1, 3) and np.array_equal(final.x[0], trajectory.x[-1])


def test_recorded_controls_are_the_direct_formula_for_nonzero_t0(generated):
    """The C loop tabulates the dithers once per run; they must equal the formula."""
    package = generated(VARYING)
    t0 = 0.37
    trajectory = package.simulate([0.2, -0.1, 0.4], t0, t0 + 1.0, mode="classical",
                                  substeps=16)
    for t, x, u in zip(trajectory.t[:-1:5], trajectory.x[:-1:5], trajectory.u[:-1:5]):
        assert_close(u, package.control(x, t), 1e-9, f"u at t = {t}")
    pi = package.simulate([0.2, -0.1, 0.4], t0, t0 + 1.0, mode="pi", substeps=16)
    controller = package.SampledController(t0=t0)
    for t, x, u in zip(pi.t[:-1], pi.x[:-1], pi.u[:-1]):
        assert_close(controller(x, t), u, 1e-9, f"controller at t = {t}")


def test_sampled_controller_freezes_a_between_sampling_instants(generated):
    package = generated(UNICYCLE)
    controller = package.SampledController(epsilon=0.1)
    first = controller([0, 0, 0], 0.0)
    assert_close(first, package.control([0, 0, 0], 0.0), 1e-12)
    # a is frozen: a different state inside the interval changes nothing but the dithers
    later = controller([5, 5, 5], 0.05)
    a = package.coefficients([0, 0, 0], 0.0)
    expected = np.array([a[0] + 2 * np.sqrt(np.pi * abs(a[2]) / 0.1) * np.sign(a[2])
                         * np.cos(2 * np.pi * 0.05 / 0.1),
                         a[1] + 2 * np.sqrt(np.pi * abs(a[2]) / 0.1)
                         * np.sin(2 * np.pi * 0.05 / 0.1)])
    assert_close(later, expected, 1e-12)
    resampled = controller([5, 5, 5], 0.1)  # the next sampling instant: a from this state
    assert_close(resampled, package.control([5, 5, 5], 0.1), 1e-12)
    with pytest.raises(ValueError, match="before"):
        controller([0, 0, 0], 0.05)
    controller.reset()
    assert_close(controller([0, 0, 0], 0.0), first, 0)


def test_batch_equals_single_runs_on_any_thread_count(generated, rng):
    package = generated(UNICYCLE)
    X0 = rng.standard_normal((7, 3))
    singles = np.stack([package.simulate(x0, 0, 1.0).x for x0 in X0])
    try:  # libm lane by lane: the single runs bit for bit (vector lanes: tests/test_lanes.py)
        package.lane_math("libm")
        for threads in (1, 2, 3):
            batch = package.simulate_batch(X0, 0, 1.0, threads=threads)
            assert batch.x.shape == (7, 501, 3) and batch.u.shape == (7, 501, 2)
            assert np.array_equal(batch.x, singles)
        final = package.simulate_batch(X0, 0, 1.0, keep="final", controls=False)
        assert final.u is None and np.array_equal(final.x[:, 0], singles[:, -1])
    finally:
        package.lane_math("best")


def test_parameters_and_gains_change_at_run_time(generated):
    package = generated(UNICYCLE)
    trajectory = package.simulate(t_final=8, params={"xs1": -2.0, "xs3": 0.5}, gamma=1.5)
    assert_close(trajectory.x[-1], [-2.0, -1.0, 0.5], 1e-3, "final state")
    with pytest.raises(ValueError, match="unknown parameter 'nope'"):
        package.simulate(params={"nope": 1})
    with pytest.raises(ValueError, match="parameter xs1 must be finite"):
        package.simulate(params={"xs1": float("nan")})
    with pytest.raises(ValueError, match="epsilon must be positive"):
        package.simulate(epsilon=0)
    with pytest.raises(ValueError, match="mode must be one of"):
        package.simulate(mode="euler")
    with pytest.raises(ValueError, match="x0 must have 3 entries"):
        package.simulate([0, 0])


def test_coarse_steps_warn(generated):
    package = generated(UNICYCLE)
    with pytest.warns(RuntimeWarning, match="coarse for the fastest dither"):
        package.simulate(t_final=0.5, substeps=4)


def test_singular_F_on_the_path_names_time_and_state(generated):
    package = generated(TESTS / "singular_at_t1.yaml")
    with pytest.raises(package.SimulationError, match=r"singular.* at t = 1 \(state x1 = ") as info:
        package.simulate()
    assert_close(info.value.time, 1.0, 1e-12, "fault time")
    assert info.value.state.shape == (3,)
    with pytest.raises(package.SimulationError, match="singular") as info:
        package.simulate_batch(np.zeros((3, 3)))
    assert info.value.members == [0, 1, 2]
    with pytest.raises(package.SimulationError, match="singular"):
        package.coefficients([0, 0, 0], 1.0)


def test_non_finite_states_are_reported(generated):
    package = generated(TESTS / "blow_up.yaml")
    with pytest.raises(package.SimulationError, match=r"NaN or Inf at t = [\d.]+ \(state x1 = ")\
            as info:
        package.simulate(mode="gradient")
    assert 0 < info.value.time < 5 and np.all(np.isfinite(info.value.state))


def test_overflowing_potential_is_reported_with_time_state_and_members(generated):
    package = generated(TESTS / "overflow.yaml")
    with pytest.raises(package.SimulationError, match=r"NaN or Inf at t = 0 \(state x1 = 8"):
        package.simulate([8.0, 0, 0])
    X0 = np.array([[0, 0, 0], [8.0, 0, 0], [0.5, 0.1, 0], [9.0, 1, 1]])
    with pytest.raises(package.SimulationError, match=r"2 of 4 batch members failed \(members "
                                                      r"\[1, 3\]\); member 1") as info:
        package.simulate_batch(X0, t_final=0.5)
    assert info.value.members == [1, 3]
    assert_close(info.value.state, [8.0, 0, 0], 1e-12, "fault state")
    fine = package.simulate_batch(X0[[0, 2]], t_final=0.5)
    assert np.all(np.isfinite(fine.x))


@pytest.mark.parametrize("path", [UNICYCLE, VARYING, ROOT / "models" / "nonholonomic_integrator_3.yaml"],
                         ids=["unicycle", "time-varying", "n6"])
def test_every_model_function_takes_a_stack_of_states(path, generated, rng):
    package = generated(path)
    n = len(package.STATES)
    X = np.asarray(package.SIMULATION["x0"]) + 0.3 * rng.standard_normal((7, n))
    T = rng.uniform(0, 2, 7)
    for name in ("vector_fields", "brackets", "F", "potential", "gradient", "coefficients",
                 "control"):
        function = getattr(package, name)
        stacked = function(X, T)
        assert stacked.shape[0] == 7
        assert_close(stacked, np.array([function(x, t) for x, t in zip(X, T)]), 1e-13, name)
        assert_close(function(X, 0.5), np.array([function(x, 0.5) for x in X]), 1e-13, name)
    A = package.coefficients(X, T)
    law = package.control_law(A, T + 0.03, T)
    assert_close(law, np.array([package.control_law(a, t + 0.03, t) for a, t in zip(A, T)]),
                 1e-13, "control_law")
    with pytest.raises(package.ArgumentError, match="one number or 7 numbers"):
        package.potential(X, np.zeros(3))
    with pytest.raises(package.ArgumentError, match=r"shape \(N, "):
        package.potential(np.zeros((7, n + 1)))


@pytest.mark.parametrize("settings", [{"gamma": 0.25}, {"slow_down": 30.0}])
def test_the_largest_jump_is_the_runs_own(generated, settings):
    """With gamma or a slow-down other than the model's, the jump at each sampling instant
    is the run's (a controller with those settings, just before and at t_j), as the compiled
    loop recorded it: not recomputed with the model's gamma (it was: 9.394 reported where
    the run's jump is 1.593)."""
    from gradflow_codegen.analysis.feasibility import control_statistics

    package = generated(UNICYCLE)
    substeps = 50
    run = package.simulate(t_final=3 * settings.get("slow_down", 1), substeps=substeps,
                           limits={}, **settings)
    (drive, turn) = control_statistics(package, run, {})
    controller = package.SampledController(limits={}, **settings)
    jumps = []
    for j in range(1, len(run.t_samples) - 1):
        t_j = run.t_samples[j]
        controller(run.x[(j - 1) * substeps], run.t_samples[j - 1])
        before = controller(run.x[j * substeps - 1], t_j - 1e-8)  # outside the tolerance
        jumps.append(np.abs(controller(run.x[j * substeps], t_j) - before))
    largest = np.max(jumps, axis=0)
    assert_close([drive.jump, turn.jump], largest, 1e-4, "largest jumps")


@pytest.mark.parametrize("mode, keep", [("pi", "all"), ("pi", "samples"), ("classical", "all"),
                                        ("gradient", "final")])
def test_a_kept_batch_whose_first_member_failed_still_has_its_time_grid(generated, mode, keep):
    """The shared t is written by member 0; when it fails, the rest of the grid is the one
    the C loop uses (bit for bit), so the other members' rows keep their times."""
    package = generated(TESTS / "overflow.yaml")
    batch = package.simulate_batch([[8.0, 0, 0], [0.5, 0.1, 0]], t_final=0.5, mode=mode,
                                   keep=keep, failures="keep")
    assert list(batch.status != 0) == [True, False]
    alone = package.simulate([0.5, 0.1, 0], t_final=0.5, mode=mode, keep=keep)
    assert np.array_equal(batch.t, alone.t)
    assert_close(batch.x[1], alone.x, 1e-13, "the good member")


def test_a_failed_members_rows_after_its_failure_are_nan(generated):
    """The batch's arrays are not initialized in Python: the C loop pads a member's rows
    after its failure with NaN, keeps the good members' rows and the shared times."""
    package = generated(TESTS / "blow_up.yaml")  # escapes to infinity from x1 = 1, not from 0
    X0 = [[0.0, 0.0], [1.0, 0.0], [0.0, 0.0]]
    batch = package.simulate_batch(X0, failures="keep", keep="samples")
    assert list(batch.status != 0) == [False, True, False]
    failed_at = int(np.searchsorted(batch.t, batch.failure_time[1]))
    assert 0 < failed_at < len(batch.t), "the member must fail inside the run"
    assert np.all(np.isfinite(batch.x[1, :failed_at])) and np.all(np.isnan(batch.x[1, failed_at + 1:]))
    assert np.all(np.isnan(batch.u[1, failed_at + 1:]))
    assert np.all(np.isfinite(batch.x[[0, 2]])) and np.array_equal(batch.x[0], batch.x[2])


def test_repeated_settings_are_checked_once_and_never_confused(generated):
    """A call with the arguments of an earlier one reuses its checked settings; a changed
    dict, a value of another type or a bad value is checked again (and refused alike)."""
    package = generated(UNICYCLE)
    runtime = package._RUNTIME
    runtime.settings_cache.clear()
    first = package.simulate(t_final=0.5, limits={"f1": 1.0})
    kept = len(runtime.settings_cache)
    again = package.simulate(t_final=0.5, limits={"f1": 1.0})
    assert len(runtime.settings_cache) == kept and np.array_equal(first.x, again.x)
    limits = {"f1": 1.0}
    package.simulate(t_final=0.5, limits=limits)
    limits["f1"] = 0.5  # the same dict, changed: checked and run with its new value
    slower = package.simulate(t_final=0.5, limits=limits)
    assert np.abs(slower.u[:, 0]).max() <= 0.5 * (1 + 1e-12) < np.abs(first.u[:, 0]).max()
    with pytest.raises(package.ArgumentError, match="hold must be"):
        package.simulate(t_final=0.5, hold=-1.0)
    with pytest.raises(package.ArgumentError, match="hold must be"):
        package.simulate(t_final=0.5, hold=-1.0)  # refused again, not remembered
    with pytest.warns(RuntimeWarning, match="coarse"):
        package.simulate(t_final=0.5, substeps=2)
    with pytest.warns(RuntimeWarning, match="coarse"):
        package.simulate(t_final=0.5, substeps=2)  # warned at every call
    with pytest.warns(RuntimeWarning, match="coarse"):
        package.simulate(t_final=0.5, substeps=1)
    with pytest.raises(package.ArgumentError, match="substeps must be a whole number"):
        package.simulate(t_final=0.5, substeps=True)  # == 1 and hashed alike: another key
    with pytest.raises(package.ArgumentError, match="limits"):
        package.simulate(t_final=0.5, limits=np.array([1.0, 2.0]))  # not a dict: refused
    package.simulate(t_final=0.5, params=None, epsilon=0.1)
    assert package.simulate(t_final=0.5, epsilon=np.float64(0.05)).epsilon == 0.05
    runtime.settings_cache.clear()
    for _ in range(2):  # floats, None and names: one key; an int among them: another
        package.simulate(t_final=0.5, epsilon=0.1, keep="final")
        package.simulate(t_final=0.5, epsilon=0.1, keep="final", substeps=50)
    assert len(runtime.settings_cache) == 2


def test_a_run_without_controls_keeps_none(generated):
    package = generated(UNICYCLE)
    full = package.simulate(t_final=1.0)
    lean = package.simulate(t_final=1.0, controls=False)
    assert lean.u is None and np.array_equal(lean.x, full.x) and np.array_equal(lean.t, full.t)
    assert lean.to_numpy().shape == (len(full.t), 4) and lean.columns() == ["t", "x1", "x2", "x3"]
    with pytest.raises(ValueError, match="controls=True"):
        lean.jumps()
