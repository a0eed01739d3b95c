"""Adaptive sampling and tight bounds under limits (docs/method.md, park fast): each
interval's nominal length is chosen among eps 2^k by the model's prediction of the fastest
descent of log P per second, and the stretch comes from a dense evaluation of the warped
controls with a proven margin, so the binding interval uses nearly all of U or A."""

from __future__ import annotations

import re

import numpy as np
import pytest

from gradflow_codegen.analysis.feasibility import parked_time
from gradflow_codegen.cli import main

from .conftest import ROOT

UNICYCLE = ROOT / "models" / "unicycle_stabilize.yaml"
LIMITS = {"f1": 1.0, "f2": 3.0}
RATES = {"f1": 2.0, "f2": 10.0}
BOUNDS = np.array([1.0, 3.0])
RATE_BOUNDS = np.array([2.0, 10.0])
#: (start, parameters: the target) of the issue's tasks
TO_TARGET = ([0.0, 0.0, 0.0], None)                            # to (1, -1, pi)
SIDEWAYS = ([0.0, 0.3, 0.0], {"xs1": 0, "xs2": 0, "xs3": 0})   # 0.3 m sideways


def time_to(trajectory, target) -> float:
    """The first time within 5 cm of the target's (x1, x2) and 0.05 rad of its x3."""
    return parked_time(trajectory.t, trajectory.x, target, [2])


def target_of(params) -> np.ndarray:
    return np.array([1.0, -1.0, np.pi]) if params is None else np.zeros(3)


def parked(package, task, sampling, t_final=60.0):
    x0, params = task
    return package.simulate(x0, 0.0, t_final, limits=LIMITS, rate_limits=RATES, smooth=True,
                            sampling=sampling, params=params)


@pytest.mark.parametrize("task, fixed_at_least, adaptive_at_most", [
    (TO_TARGET, 25.0, 20.0), (SIDEWAYS, 10.0, 7.0)], ids=["to-target", "sideways"])
def test_adaptive_sampling_parks_faster_within_every_limit(generated, task, fixed_at_least,
                                                           adaptive_at_most):
    package = generated(UNICYCLE)
    target = target_of(task[1])
    fixed, adaptive = parked(package, task, "fixed"), parked(package, task, "adaptive")
    assert time_to(fixed, target) > fixed_at_least
    assert time_to(adaptive, target) <= adaptive_at_most
    assert time_to(adaptive, target) < 0.5 * time_to(fixed, target)
    for run in (fixed, adaptive):
        assert np.all(np.abs(run.u) <= BOUNDS * (1 + 1e-9))
        rates = np.abs(np.diff(run.u, axis=0)) / np.diff(run.t)[:, None]
        assert np.all(rates <= RATE_BOUNDS * (1 + 1e-3))  # across sampling instants too
    lengths = adaptive.lengths
    assert np.allclose(np.log2(lengths / package.EPSILON),
                       np.round(np.log2(lengths / package.EPSILON)))  # eps 2^k
    assert lengths.max() >= 4 * package.EPSILON
    assert np.all(fixed.lengths == pytest.approx(package.EPSILON))


def test_tight_bounds_let_the_binding_interval_use_nine_tenths_of_the_budget(generated):
    """Each interval's stretch comes from the warped controls evaluated densely (with a
    proven margin): the binding row reaches >= 0.9 of its limit or rate limit; the
    closed-form bounds alone left a third of A unused."""
    package = generated(UNICYCLE)
    substeps = 400
    for sampling in ("fixed", "adaptive"):
        run = package.simulate([0, 0, 0], 0, 20, limits=LIMITS, rate_limits=RATES, smooth=True,
                               sampling=sampling, substeps=substeps)
        used = []
        for j in range(len(run.stretch)):
            if run.stretch[j] <= 1:
                continue  # limits inactive: nothing binds
            u = run.u[j * substeps:(j + 1) * substeps + 1]
            t = run.t[j * substeps:(j + 1) * substeps + 1]
            speed = np.max(np.abs(u) / BOUNDS)
            rate = np.max(np.abs(np.diff(u, axis=0)) / np.diff(t)[:, None] / RATE_BOUNDS)
            used.append(max(speed, rate))
        assert len(used) > 5
        assert min(used) >= 0.9 and max(used) <= 1 + 1e-3, (sampling, min(used))


def test_each_longer_interval_decreases_the_potential_as_predicted(generated):
    """In the model the prediction is the simulation (the same RK4 steps): an interval
    longer than eps was chosen because its P decreases, and it does."""
    package = generated(UNICYCLE)
    run = package.simulate([0, 0.3, 0], 0, 10, params=SIDEWAYS[1], limits=LIMITS,
                           rate_limits=RATES, smooth=True, sampling="adaptive", keep="samples")
    P = package.potential(run.x[:len(run.lengths) + 1], run.t_samples[:len(run.lengths) + 1],
                          params=SIDEWAYS[1]).ravel()
    longer = run.lengths > 1.5 * package.EPSILON
    assert longer.sum() >= 3
    assert np.all(P[1:][longer] < P[:-1][longer])


def test_adaptive_sampling_without_limits_keeps_its_own_clock(generated):
    package = generated(UNICYCLE)
    run = package.simulate([0, 0, 0], 0, 6, limits={}, sampling="adaptive", keep="samples")
    assert np.all(run.stretch == 1)
    assert np.all(np.diff(run.t_samples) == pytest.approx(run.lengths))
    assert run.t_samples[-1] >= 6 - 1e-9 and len(run.lengths) <= 60
    batch = package.simulate_batch(np.array([[0, 0, 0], [0.5, 0.5, 0]]), 0, 6, limits={},
                                   sampling="adaptive", keep="samples")
    assert batch.t.shape[0] == 2  # every member on its own clock
    np.testing.assert_allclose(batch.x[0, :len(run.t)], run.x, rtol=0, atol=1e-12)


def test_the_controller_chooses_the_intervals_the_loop_runs(generated):
    """One implementation: SampledController (the firmware's C) sampled at the loop's
    instants with the loop's states chooses the same lengths and stretches."""
    package = generated(UNICYCLE)
    run = package.simulate([0, 0.3, 0], 0, 8, params=SIDEWAYS[1], limits=LIMITS,
                           rate_limits=RATES, smooth=True, sampling="adaptive", keep="samples")
    controller = package.SampledController(SIDEWAYS[1], limits=LIMITS, rate_limits=RATES,
                                           smooth=True, sampling="adaptive")
    for j in range(len(run.lengths)):
        controller(run.x[j], run.t_samples[j])
        assert controller.length == pytest.approx(run.lengths[j], rel=1e-12)
        assert controller.stretch == pytest.approx(run.stretch[j], rel=1e-9)
        assert controller.next_sample == pytest.approx(run.t_samples[j + 1], rel=1e-9)


def test_max_epsilon_caps_the_intervals(generated):
    package = generated(UNICYCLE)
    run = package.simulate([0, 0.3, 0], 0, 10, params=SIDEWAYS[1], limits=LIMITS,
                           rate_limits=RATES, smooth=True, keep="samples",
                           sampling={"mode": "adaptive", "max_epsilon": 0.4})
    assert run.lengths.max() == pytest.approx(0.4)


@pytest.mark.parametrize("sampling, message", [
    ("often", r"sampling must be one of \['fixed', 'adaptive'\]"),
    ({"mode": "adaptive", "max_epsilon": 0.05}, "max_epsilon must be at least epsilon = 0.1"),
    ({"mode": "adaptive", "max_epsilon": float("nan")}, "must be finite"),
    ({"mode": "adaptive", "max_epsilon": float("inf")}, "must be finite"),
    ({"mode": "adaptive", "max_epsilon": -1}, "must be positive"),
    ({"mode": "adaptive", "longest": 1}, "a dict with 'mode'"),
])
def test_bad_sampling_is_refused_by_every_entry_point(generated, sampling, message):
    package = generated(UNICYCLE)
    with pytest.raises(package.ArgumentError, match=message):
        package.simulate(sampling=sampling)
    with pytest.raises(package.ArgumentError, match=message):
        package.simulate_batch(np.zeros((1, 3)), sampling=sampling)
    with pytest.raises(package.ArgumentError, match=message):
        package.SampledController(sampling=sampling)


def test_the_c_controller_refuses_a_bad_sampling_setting(generated):
    package = generated(UNICYCLE)
    runtime = package._RUNTIME
    c, p, where = runtime.c, np.array([1.0, -1.0, np.pi]), np.zeros(2, dtype=np.intc)
    field = [name for name, _ in runtime_fields(package)].index("sampling")
    for sampling, longest in ((2, 0.0), (-1, 0.0), (1, float("nan")), (1, -1.0),
                              (1, float("inf")), (1, 0.05)):
        options = runtime.options().structure(runtime.options_type)
        options.sampling, options.max_epsilon = sampling, longest
        assert c["check_settings"](p=p, gamma=1.0, eps=0.1, t0=0.0, options=options,
                                   where=where) != 0
        assert where[0] == field, (sampling, longest)
    options.sampling, options.max_epsilon = 1, 0.0  # 0: 64 eps
    assert c["check_settings"](p=p, gamma=1.0, eps=0.1, t0=0.0, options=options,
                               where=where) == 0


def runtime_fields(package):
    import importlib

    return importlib.import_module(f"{package.__name__}._runtime.constants").SETTING_FIELDS


@pytest.mark.parametrize("options, field, message", [
    (["--sampling", "adaptive", "--max-epsilon", "0.01"], "max_epsilon",
     "at least epsilon"),
    (["--sampling", "adaptive", "--max-epsilon", "nan"], "--max-epsilon", "positive"),
    (["--max-epsilon", "1"], "--max-epsilon", "--sampling adaptive"),
])
def test_bad_sampling_options_exit_2(options, field, message, tmp_path, capsys):
    status = main(["simulate", str(UNICYCLE), "-o", str(tmp_path / "out"), *options])
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2 and len(err) == 1, err
    assert field in err[0] and message in err[0], err[0]


def test_the_command_line_runs_adaptive_sampling(tmp_path, capsys):
    assert main(["simulate", str(UNICYCLE), "-o", str(tmp_path / "out"), "--limit", "f1=1",
                 "--limit", "f2=3", "--sampling", "adaptive", "--t-final", "20"]) == 0
    assert "adaptive" in capsys.readouterr().out


def test_a_hold_survives_one_noisy_sample_and_releases_after_three(generated):
    """Held at the target, a single measurement (or two) beyond twice the hold does not
    restart the manoeuvre; three consecutive ones do."""
    package = generated(UNICYCLE)
    target = [[1.0, -1.0, np.pi]]
    intervals = 20
    for spikes, released in (((5,), False), ((5, 6), False), ((5, 7), False),
                             ((5, 6, 7), True)):
        noise = np.zeros((1, intervals, 3))
        noise[0, list(spikes), 0] = 0.5
        run = package.simulate_batch(np.array(target), 0, intervals * 0.1, hold=0.05,
                                     noise=noise, keep="samples")
        moved = np.abs(run.x[0] - target[0]).max() > 0
        assert moved == released, spikes


def test_check_predicts_the_time_to_the_target_with_both_samplings(tmp_path, capsys):
    model = ROOT / "models" / "car_mujoco.yaml"
    assert main(["check", str(model), "-o", str(tmp_path / "out")]) == 0
    out = capsys.readouterr().out
    line = next(line for line in out.splitlines() if "predicted time" in line)
    fixed, adaptive = (float(value) for value in re.findall(r"([0-9.]+) s with", line))
    assert adaptive < 0.5 * fixed, line
    assert "controller.sampling: adaptive" in line
    assert "no actuator limits" not in out  # the model declares them


def test_a_sweep_runs_adaptive_sampling(tmp_path):
    from gradflow_codegen.studies.sweep import sweep

    tables = {sampling: sweep(str(UNICYCLE), {"t_final": [60.0]}, x0=np.array([[0, 0, 0]]),
                              limits=LIMITS, rate_limits=RATES, smooth=True, sampling=sampling,
                              build=tmp_path / "build")
              for sampling in ("fixed", "adaptive")}
    fixed, adaptive = (float(tables[k]["time_to_tolerance"].iloc[0]) for k in tables)
    assert adaptive < 0.6 * fixed, (fixed, adaptive)
