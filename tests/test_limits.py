"""Actuator limits by local time scaling (docs/method.md, actuator limits): exact bounds, the same sampled path,
faster than one global slow-down, and the sampling-instant bookkeeping of the controller."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from gradflow_codegen.errors import ModelError
from gradflow_codegen.frontend.model import load_model

from .conftest import MODELS, ROOT, assert_close
from .reference import Reference

UNICYCLE = ROOT / "models" / "unicycle_stabilize.yaml"
FEASIBLE = ROOT / "models" / "unicycle_track_kitty_feasible.yaml"


def time_invariant(path: Path) -> bool:
    model = load_model(str(path))
    t = model.time_symbol
    return not any(t in expr.free_symbols
                   for expr in (model.objective.potential, *model.controller.feedforward,
                                *(e for column in model.plant.vector_fields for e in column)))


INVARIANT = [path for path in MODELS if time_invariant(path)]


def stage_controls(package, trajectory, substeps, epsilon):
    """u at every RK4 stage of a limited pi run, rebuilt from the package's own functions:
    on interval j the law frozen at t_j, on the nominal clock, divided by c_j."""
    rows = []
    tau = np.arange(2 * substeps + 1) * epsilon / (2 * substeps)
    for j, (tj, c) in enumerate(zip(trajectory.t_samples[:-1], trajectory.stretch)):
        a = package.coefficients(trajectory.x[j * substeps], tj)
        theta = package.SIMULATION["t0"] + j * epsilon  # the schedule the law follows
        stack = np.broadcast_to(a, (len(tau), len(a)))
        rows.append(package.control_law(stack, theta + tau, theta, epsilon) / c)
    return np.concatenate(rows)


#: The paper's pi_eps: no bound, no warp, no hold, every interval eps long (a model's rate
#: limits, hold or adaptive sampling would apply otherwise).
FREE = {"limits": {}, "rate_limits": {}, "smooth": False, "hold": 0, "sampling": "fixed"}


def nominal_limits(package, fraction, t_final=None):
    """Limits at a fraction of the unlimited run's largest |u_k|."""
    peak = np.max(np.abs(package.simulate(t_final=t_final, **FREE).u), axis=0)
    return {name: float(fraction * value) for name, value in zip(package.CONTROLS, peak)}


#: Where a coefficient of a crosses zero (the car from rest, the car among obstacles), the
#: law's sqrt|a| and cbrt|a| turn the rounding of a (1e-16) into 1e-8 ... 1e-6 of the
#: dithers: the two runs agree to that floor there, and to 1e-15 elsewhere.
SAMPLED_TOLERANCE = {"car_parallel_park": 1e-7, "car_obstacles": 1e-6, "car_mujoco": 1e-8}


@pytest.mark.parametrize("path", INVARIANT, ids=[path.stem for path in INVARIANT])
def test_limits_hold_at_every_stage_and_keep_the_sampled_path(path, generated):
    package = generated(path)
    horizon = min(package.SIMULATION["t_final"], 10.0)  # enough for the limits to bind
    limits = nominal_limits(package, 0.3, horizon)
    bound = np.array(list(limits.values()))
    substeps, epsilon = package.SIMULATION["substeps"], package.EPSILON
    limited = package.simulate(t_final=horizon, **{**FREE, "limits": limits})
    stages = stage_controls(package, limited, substeps, epsilon)
    assert np.all(np.abs(stages) <= bound * (1 + 1e-12)), "a stage exceeds its limit"
    # the stored rows are the first stage of each step
    J = len(limited.stretch)
    m = len(package.CONTROLS)
    assert_close(limited.u[:-1], stages.reshape(J, 2 * substeps + 1, m)[:, :-1:2]
                 .reshape(-1, m), 1e-10, "stored controls")
    assert limited.stretch.max() > 1.5, "the limits should bind"
    nominal = package.simulate(t_final=horizon, **FREE)
    assert J < len(nominal.stretch) and np.all(nominal.stretch == 1)
    assert_close(limited.x[::substeps], nominal.x[::substeps][:J + 1],
                 SAMPLED_TOLERANCE.get(path.stem, 1e-9), "sampled states")
    assert_close(np.diff(limited.t_samples), epsilon * limited.stretch, 1e-12, "schedule")


def test_local_stretch_beats_one_global_slow_down(generated):
    package = generated(UNICYCLE)
    target = np.array([1.0, -1.0, np.pi])
    limits = {"f1": 1.0, "f2": 3.0}

    def reach(trajectory):
        distance = np.linalg.norm(trajectory.x - target, axis=1)
        assert distance[-1] < 0.05, "the run must reach the target"
        return trajectory.t[np.argmax(distance < 0.05)]

    local = package.simulate(t_final=60, limits=limits)
    slow = float(local.stretch.max())  # the one factor that meets the limits on this path
    globally = package.simulate(t_final=60 * slow, gamma=package.GAMMA / slow,
                                epsilon=package.EPSILON * slow, limits={})
    peak = np.max(np.abs(globally.u), axis=0)
    assert np.all(peak <= np.array([1.0, 3.0]) * (1 + 1e-9))
    assert reach(local) <= 0.6 * reach(globally)


def test_the_slow_down_leaves_the_path_and_shrinks_the_controls(generated):
    package = generated(UNICYCLE)
    slow = 3.0
    nominal = package.simulate(limits={})
    slowed = package.simulate(t_final=package.SIMULATION["t_final"] * slow,
                              gamma=package.GAMMA / slow, epsilon=package.EPSILON * slow,
                              limits={})
    assert_close(slowed.x, nominal.x, 1e-12, "path")
    assert_close(slowed.u * slow, nominal.u, 1e-12, "controls")
    assert_close(slowed.t, nominal.t * slow, 1e-12, "time")


def test_time_varying_models_keep_the_bound_and_lag(generated):
    package = generated(FEASIBLE)
    limits = {"f1": 1.5, "f2": 4.0}
    substeps, epsilon = package.SIMULATION["substeps"], package.EPSILON
    limited = package.simulate(t_final=10, limits=limits)
    stages = stage_controls(package, limited, substeps, epsilon)
    assert np.all(np.abs(stages) <= np.array([1.5, 4.0]) * (1 + 1e-12))
    assert limited.t[-1] >= 10 - 1e-9
    # the schedule lags the model's clock by eps * sum(c_j - 1)
    lag = limited.t_samples[-1] - (package.SIMULATION["t0"] + len(limited.stretch) * epsilon)
    assert_close(lag, epsilon * np.sum(limited.stretch - 1), 1e-9, "lag")
    classical = package.simulate(t_final=10, mode="classical", limits=limits)
    assert np.all(np.abs(classical.u) <= np.array([1.5, 4.0]) * (1 + 1e-12))


@pytest.mark.parametrize("mode", ["classical", "gradient"])
def test_continuous_modes_run_the_dither_clock_slower(mode, generated):
    package = generated(UNICYCLE)
    limits = {"f1": 1.0, "f2": 3.0}
    limited = package.simulate(t_final=40, mode=mode, limits=limits)
    assert np.array_equal(limited.t, package.simulate(t_final=40, mode=mode, limits={}).t)
    if mode == "classical":
        assert np.all(np.abs(limited.u) <= np.array([1.0, 3.0]) * (1 + 1e-12))
    assert limited.stretch.max() > 2
    assert np.linalg.norm(limited.x[-1] - [1, -1, np.pi]) < 0.05


def test_the_controller_honours_limits_like_the_loop(generated):
    package = generated(UNICYCLE)
    limits = {"f1": 1.0, "f2": 3.0}
    trajectory = package.simulate(t_final=5, limits=limits)
    controller = package.SampledController(limits=limits)
    for t, x, u in zip(trajectory.t[:-1], trajectory.x[:-1], trajectory.u[:-1]):
        assert_close(controller(x, t), u, 1e-9, f"controller at t = {t}")
    assert controller.stretch == trajectory.stretch[-1]
    assert controller.t_sample == trajectory.t_samples[-2]
    assert_close(controller.next_sample, trajectory.t_samples[-1], 1e-12)
    assert_close(controller.a, package.coefficients(trajectory.x[-51], trajectory.t_samples[-2]),
                 1e-12, "a")


def test_a_controller_ticking_at_k_dt_samples_on_time(generated):
    package = generated(UNICYCLE)
    controller = package.SampledController()
    resampled_at, previous = [], None
    for k in range(3000):  # 2 ms ticks; 12 of the 60 instants k * 0.002 are an ulp short
        t = k * 0.002
        controller([0.1 + 1e-3 * k, 0.2, 0.3], t)  # a late sample would freeze another state
        if controller.t_sample != previous:
            resampled_at.append(k)
            previous = controller.t_sample
    assert resampled_at == list(range(0, 3000, 50))
    assert sum(k * 0.002 < (k // 50) * 0.1 for k in range(0, 3000, 50)) > 0, \
        "the test must include ticks that fall an ulp short"


def test_control_law_is_the_papers_law_in_absolute_time(generated, derived, rng):
    package, reference = generated(FEASIBLE), Reference(derived(FEASIBLE))
    for _ in range(10):
        a, t_sample = rng.standard_normal(3), float(rng.uniform(0, 5))
        t = t_sample + float(rng.uniform(0, 0.1))
        assert_close(package.control_law(a, t, t_sample), reference.law(
            a, t, package.EPSILON), 1e-12, "law")
    with pytest.raises(package.ArgumentError, match="t_sample must not be after t"):
        package.control_law(a, 1.0, 1.5)


@pytest.mark.parametrize("model", ["unicycle_track_kitty_feasible", "chained_form_4",
                                   "chained_form_5"])
def test_the_c_law_is_the_derived_law_at_every_degree(generated, derived, rng, model):
    """control_law runs the C law (gradflow_law.c freeze and dithers): at degrees 2, 3 and 4,
    with a feedforward, for one point and a stack, it is the law sympy derived (eq. (4) with
    the dithers (6), the degree-3/4 amplitudes c eps^(1/d - 1))."""
    path = ROOT / "models" / f"{model}.yaml"
    package, reference = generated(path), Reference(derived(path))
    eps = package.EPSILON
    for scale in (1e-6, 1.0, 1e3):
        a = scale * rng.standard_normal((6, len(package.STATES)))
        t_sample = rng.uniform(0, 5, 6)
        t = t_sample + rng.uniform(0, eps, 6)
        expected = np.array([reference.sampled_law(*point, eps) for point in zip(a, t, t_sample)])
        assert_close(package.control_law(a, t, t_sample), expected, 1e-12, f"{model} stack")
        assert_close(package.control_law(a[0], t[0], t_sample[0]), expected[0], 1e-12, model)


def test_batches_keep_one_clock_per_member(generated):
    package = generated(UNICYCLE)
    limits = {"f1": 1.0, "f2": 3.0}
    X0 = np.array([[0.0, 0.0, 0.0], [0.8, -0.9, 3.0], [-1.0, 1.0, 0.5]])
    batch = package.simulate_batch(X0, t_final=6, limits=limits, threads=2)
    assert batch.t.shape == batch.x.shape[:2]
    for b, x0 in enumerate(X0):
        single = package.simulate(x0, t_final=6, limits=limits)
        rows = len(single.t)
        assert batch.intervals[b] == len(single.stretch)
        # (the batch's vector sin and cos are within 4 ulp: tests/test_lanes.py)
        assert_close(batch.t[b, :rows], single.t, 1e-12, "times")
        assert_close(batch.x[b, :rows], single.x, 1e-12, "states")
        assert np.all(np.isnan(batch.x[b, rows:]))
    assert len(set(batch.intervals)) > 1


def test_bad_limits_at_run_time(generated):
    package = generated(UNICYCLE)
    for limits, message in [({"f9": 1.0}, "unknown control 'f9'"), ({"f1": 0}, "positive"),
                            ({"f1": -1}, "positive"), ({"f1": float("nan")}, "finite"),
                            ([1, 2], "dict")]:
        with pytest.raises(package.ArgumentError, match=message):
            package.simulate(limits=limits)
        with pytest.raises(package.ArgumentError, match=message):
            package.SampledController(limits=limits)


@pytest.mark.parametrize("limits, field, message", [
    ("{f1: -1}", "controller.limits.f1", "positive"),
    ("{f1: 0}", "controller.limits.f1", "positive"),
    ("{f1: .inf}", "controller.limits.f1", "finite number"),
    ("{f9: 1}", "controller.limits.f9", "one of the controls"),
    ("[1, 2]", "controller.limits", "mapping"),
])
def test_bad_limits_in_the_model_file(limits, field, message, tmp_path):
    text = UNICYCLE.read_text().replace("controller: {gamma: 1.0, epsilon: 0.1}",
                                        f"controller: {{gamma: 1.0, epsilon: 0.1, limits: {limits}}}")
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(ModelError) as error:
        load_model(str(path))
    assert field in str(error.value) and message in str(error.value)


def test_declared_limits_are_the_default(tmp_path, generated):
    text = UNICYCLE.read_text().replace("controller: {gamma: 1.0, epsilon: 0.1}",
                                        "controller: {gamma: 1.0, epsilon: 0.1, "
                                        "limits: {f1: 1.0, f2: 2*1.5}}").replace(
        "name: unicycle_stabilize", "name: unicycle_limited")
    path = tmp_path / "unicycle_limited.yaml"
    path.write_text(text)
    package = generated(path)
    assert package.LIMITS == {"f1": 1.0, "f2": 3.0}
    trajectory = package.simulate()
    assert np.all(np.abs(trajectory.u) <= np.array([1.0, 3.0]) * (1 + 1e-12))
    assert trajectory.stretch.max() > 1
    assert np.all(package.simulate(limits={}).stretch == 1)


def test_feasibility_statistics_of_a_run(generated):
    from gradflow_codegen.analysis.feasibility import control_statistics

    package = generated(UNICYCLE)
    substeps, epsilon = package.SIMULATION["substeps"], package.EPSILON
    trajectory = package.simulate(limits={})
    statistics = control_statistics(package, trajectory, limits={})
    u = trajectory.u
    instants = np.arange(substeps, len(trajectory.t) - 1, substeps)
    for k, s in enumerate(statistics):
        assert s.peak == np.max(np.abs(u[:, k]))
        # the loop's own control at the end of each interval, against the next one's first
        assert s.jump == np.max(np.abs(u[instants, k] - trajectory.u_end[:-1, k]))
        assert s.jump > 0.1
        assert s.rate == np.max(np.abs(np.diff(u[:, k])) / np.diff(trajectory.t))
        assert math.isinf(s.limit)
    limited = package.simulate(limits={"f1": 1.0, "f2": 3.0})
    for s in control_statistics(package, limited, {"f1": 1.0, "f2": 3.0}):
        assert s.peak <= s.limit * (1 + 1e-12)


def test_a_limit_too_small_for_a_stretch_is_refused_everywhere(generated, tmp_path, capsys):
    """5e-324 is positive, but bound / U overflows: the stretch and the clock would be
    inf and NaN. The model file, the command line and the Python API refuse it."""
    from gradflow_codegen.cli import main

    package = generated(UNICYCLE)
    with pytest.raises(package.ArgumentError, match=r"limits\['f1'\] must be at least 1e-12"):
        package.simulate(t_final=1, limits={"f1": 5e-324})
    assert main(["simulate", str(UNICYCLE), "--limit", "f1=5e-324", "-o",
                 str(tmp_path / "build")]) == 2
    assert "--limit: a limit must be at least 1e-12" in capsys.readouterr().err
    path = tmp_path / "tiny.yaml"
    text = UNICYCLE.read_text()
    path.write_text(text.replace("controller: {", "controller: {limits: {f1: 5.0e-324}, ", 1))
    assert "5.0e-324" in path.read_text()
    with pytest.raises(ModelError, match=r"controller\.limits\.f1: a limit must be at least"):
        load_model(str(path))
