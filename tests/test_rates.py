"""Rate limits, smooth controls, actuator budgets and holds (docs/method.md, rate limits):
each interval of the nominal pi_eps law runs on its own time law, chosen from bounds of the
nominal interval, so the sampled path stays the unlimited one."""

from __future__ import annotations

import numpy as np
import pytest

from .conftest import ROOT, assert_close

UNICYCLE = ROOT / "models" / "unicycle_stabilize.yaml"
DIFFDRIVE = ROOT / "models" / "diffdrive.yaml"
LIMITS = {"f1": 1.0, "f2": 3.0}
RATES = {"f1": 2.0, "f2": 10.0}
#: Relative slack of a bound met "exactly" (rounding of the stretch).
SLACK = 1e-9


def rates_inside(trajectory, substeps: int, across: bool) -> np.ndarray:
    """|du/dt| between consecutive RK4 steps (also across sampling instants when asked)."""
    rates = np.abs(np.diff(trajectory.u, axis=0)) / np.diff(trajectory.t)[:, None]
    if across:
        return rates
    inside = (np.arange(1, len(trajectory.t)) % substeps) != 0
    return rates[inside]


@pytest.mark.parametrize("smooth", [False, True])
def test_rate_limits_are_met_and_the_sampled_path_is_the_unlimited_one(generated, smooth):
    package = generated(UNICYCLE)
    substeps = 200
    run = package.simulate(t_final=40, substeps=substeps, limits=LIMITS, rate_limits=RATES,
                           smooth=smooth)
    free = package.simulate(t_final=40, substeps=substeps, limits={})
    bounds = np.array([LIMITS["f1"], LIMITS["f2"]])
    rates = np.array([RATES["f1"], RATES["f2"]])
    assert np.all(np.abs(run.u) <= bounds * (1 + SLACK))
    # between the RK4 steps of every interval; with the warp across the sampling instants too
    assert np.all(rates_inside(run, substeps, across=smooth) <= rates * (1 + 1e-3))
    intervals = len(run.stretch)
    assert intervals > 10 and run.stretch.max() > 5
    assert_close(run.x[::substeps][:intervals + 1], free.x[::substeps][:intervals + 1], 1e-8,
                 "sampled path")
    if smooth:
        assert np.all(run.u[::substeps] == 0) and np.all(run.u_end == 0)
        assert np.all(run.jumps() == 0)
    else:
        assert np.abs(run.jumps()).max() > 0.1  # the stretch alone leaves the jumps


def test_the_warped_controls_are_continuously_differentiable_across_sampling_instants(
        generated):
    """u_w = s'(r) / c u(theta) is 0 at both sides of t_j and so is its slope: the difference
    quotient over the first and the last step of an interval halves with the step."""
    package = generated(UNICYCLE)
    slopes = []
    for substeps in (400, 800):
        run = package.simulate(t_final=10, substeps=substeps, smooth=True, limits={})
        h = package.EPSILON / substeps
        j = np.arange(substeps, len(run.t) - 1, substeps)
        assert np.all(run.u[j] == 0)
        slopes.append([np.abs(run.u[j + 1]).max() / h, np.abs(run.u[j - 1]).max() / h])
    ratio = np.array(slopes[1]) / np.array(slopes[0])
    assert np.all((0.4 < ratio) & (ratio < 0.6)), ratio


def test_the_controller_runs_the_loops_law(generated):
    """SampledController (the C controller firmware links) and simulate share one law: fed
    the loop's states at the loop's step times, it returns the loop's controls."""
    package = generated(UNICYCLE)
    substeps = 50
    run = package.simulate(t_final=20, substeps=substeps, limits=LIMITS, rate_limits=RATES)
    controller = package.SampledController(limits=LIMITS, rate_limits=RATES)
    u = np.array([controller(x, t) for x, t in zip(run.x[:-1], run.t[:-1])])
    assert_close(u, run.u[:-1], 1e-10, "controls")


def test_slow_down_from_python_is_the_stretch_of_the_whole_controller(generated):
    package = generated(UNICYCLE)
    slow = package.simulate(slow_down=30.0, limits={})
    by_hand = package.simulate(epsilon=package.EPSILON * 30, gamma=package.GAMMA / 30,
                               t_final=package.SIMULATION["t_final"] * 30, limits={})
    assert np.array_equal(slow.x, by_hand.x) and np.array_equal(slow.t, by_hand.t)
    controller = package.SampledController(slow_down=30.0)
    assert controller.epsilon == package.EPSILON * 30 and controller.gamma == package.GAMMA / 30
    with pytest.raises(package.ArgumentError, match="slow_down"):
        package.simulate(slow_down=0)


def test_an_actuator_budget_bounds_the_wheels(generated):
    """The differential drive's wheels |(v -+ b omega) / r| <= limit: the shared budget,
    met at every step, with every wheel's rate within its rate limit."""
    package = generated(DIFFDRIVE)
    assert package.ACTUATORS == ["left", "right"]
    M = package.actuator_matrix()
    r, b = package.PARAMETERS["r"], package.PARAMETERS["b"]
    assert_close(M, np.array([[1 / r, -b / r], [1 / r, b / r]]), 1e-15, "M")
    substeps = 100
    run = package.simulate(substeps=substeps)
    wheels = run.u @ M.T
    limit, rate = package.LIMITS["left"], package.RATE_LIMITS["left"]
    assert np.all(np.abs(wheels) <= limit * (1 + SLACK))
    assert np.abs(wheels).max() > 0.9 * limit  # the budget is used, not split
    slopes = np.abs(np.diff(wheels, axis=0)) / np.diff(run.t)[:, None]
    assert np.all(slopes <= rate * (1 + 1e-3))


def test_hold_zeroes_the_controls_near_the_target_with_hysteresis(generated, rng):
    """With measurement noise the robot would dither at the target forever; a hold of D
    makes every control exactly 0 once a sample is within D, until one is beyond 2 D."""
    package = generated(UNICYCLE)
    eps, substeps, t_final = package.EPSILON, 20, 40.0
    intervals = round(t_final / eps)
    noise = rng.normal(0.0, [0.002, 0.002, 0.01], size=(1, intervals, 3))
    x0 = np.array([package.SIMULATION["x0"]])
    runs = {hold: package.simulate_batch(x0, t_final=t_final, substeps=substeps, noise=noise,
                                         hold=hold, limits={})
            for hold in (0.0, 0.05)}
    target = np.array(package.TARGET)
    for hold, run in runs.items():
        distance = np.linalg.norm(run.x[0] - target, axis=1)
        arrived = np.argmax(distance < 0.05)
        zero = np.all(run.u[0, arrived:] == 0, axis=1)
        if hold:
            assert zero.mean() >= 0.9
        else:
            assert zero.mean() == 0.0  # without a hold the dithers never stop
    with pytest.raises(package.ArgumentError, match="hold must be"):
        package.simulate(hold=-1.0)


def test_options_are_checked_in_c_too(generated):
    """The C controller refuses bad options itself (firmware has no Python in front)."""
    import ctypes

    package = generated(UNICYCLE)
    runtime = package._RUNTIME
    c = runtime.c
    for field, value in (("rate_limits", -1.0), ("limits", 0.0), ("hold", float("nan"))):
        options = runtime.options().structure(runtime.options_type)
        if field == "hold":
            options.hold = value
        else:
            getattr(options, field)[0] = value
        state = ctypes.create_string_buffer(c["controller_size"]())
        p = runtime.params(None)
        assert c["controller_init"](c=state, p=p, gamma=1.0, eps=0.1, t0=0.0,
                                    options=options) == 4  # BADARG


@pytest.mark.parametrize("text, field, message", [
    ("left: {value: v*omega, limit: 5}", "actuators.left.value", "coefficient of v uses"),
    ("left: {value: cos(theta)*v, limit: 5}", "actuators.left.value", "uses ['theta']"),
    ("left: {value: v + 1, limit: 5}", "actuators.left.value", "offset 1"),
    ("left: {value: v/r, limit: -5}", "actuators.left.limit", "positive"),
    ("left: {value: v/r, rate: 5}", "actuators.left.rate", "unknown key 'rate'"),
    ("v: {value: v, limit: 5}", "actuators.v", "is a control"),
    ("left: {value: w, limit: 5}", "actuators.left.value", "w"),
    ("left: {limit: 5}", "actuators.left", "missing key 'value'"),
])
def test_bad_actuators_are_refused_naming_the_field(tmp_path, capsys, text, field, message):
    from gradflow_codegen.cli import main

    model = tmp_path / "wheels.yaml"
    source = DIFFDRIVE.read_text()
    start = source.index("actuators:\n")
    end = source.index("units:")
    model.write_text(source[:start] + "actuators:\n  " + text + "\n" + source[end:])
    before = sorted(tmp_path.iterdir())
    assert main(["check", str(model), "-o", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert f"{field}:" in err and message in err, err
    assert sorted(tmp_path.iterdir()) == before


@pytest.mark.parametrize("text, field", [
    ("controller: {hold: 0.1}\ntarget: null", "target"),
    ("controller: {smooth: 1}", "controller.smooth"),
    ("controller: {rate_limits: {f9: 1}}", "controller.rate_limits.f9"),
    ("units: {states: {q: m}}", "units.states.q"),
    ("units: {controls: {f1: [m]}}", "units.controls.f1"),
])
def test_bad_robot_settings_are_refused(tmp_path, capsys, text, field):
    from gradflow_codegen.cli import main

    source = UNICYCLE.read_text().replace("controller: {gamma: 1.0, epsilon: 0.1}\n", "")
    model = tmp_path / "robot.yaml"
    model.write_text(source + text + "\n")
    assert main(["check", str(model), "-o", str(tmp_path / "out")]) == 2
    assert f"{field}" in capsys.readouterr().err


def test_a_hold_needs_a_target(tmp_path, capsys):
    from gradflow_codegen.cli import main

    source = UNICYCLE.read_text().replace("target: [xs1, xs2, xs3]", "")
    model = tmp_path / "robot.yaml"
    model.write_text(source.replace("controller: {gamma: 1.0, epsilon: 0.1}",
                                    "controller: {gamma: 1.0, epsilon: 0.1, hold: 0.1}"))
    assert main(["check", str(model), "-o", str(tmp_path / "out")]) == 2
    assert "controller.hold: a hold needs the point to hold at" in capsys.readouterr().err


def test_sweeps_take_rate_limits_and_holds(tmp_path):
    from gradflow_codegen.studies.sweep import sweep

    x0 = np.array([[0.0, 0.0, 0.0]])
    table = sweep(UNICYCLE, {"gamma": [1.0]}, x0, build=tmp_path / "build", limits=LIMITS,
                  rate_limits=RATES, hold=0.05)
    free = sweep(UNICYCLE, {"gamma": [1.0]}, x0, build=tmp_path / "build", limits=LIMITS)
    assert table["max_abs_u_f1"].iloc[0] < free["max_abs_u_f1"].iloc[0]


def test_every_rk4_stage_keeps_the_limits(generated):
    """The loop's controls at every RK4 stage (the step's start, middle and end on each
    interval's own time law), from the controller that shares the loop's law: within U, and
    their difference quotients within A, across the sampling instants too."""
    package = generated(UNICYCLE)
    substeps = 40
    run = package.simulate(t_final=30, substeps=substeps, limits=LIMITS, rate_limits=RATES)
    controller = package.SampledController(limits=LIMITS, rate_limits=RATES)
    times, controls = [], []
    for j, (t_j, c) in enumerate(zip(run.t_samples[:-1], run.stretch)):
        h = c * package.EPSILON / substeps
        state = run.x[j * substeps]  # a is frozen: the state only matters at t_j
        for i in range(2 * substeps):
            times.append(t_j + 0.5 * h * i)
            controls.append(controller(state, times[-1]))
    times, controls = np.array(times), np.array(controls)
    assert np.all(np.abs(controls) <= np.array(list(LIMITS.values())) * (1 + SLACK))
    slopes = np.abs(np.diff(controls, axis=0)) / np.diff(times)[:, None]
    assert np.all(slopes <= np.array(list(RATES.values())) * (1 + 1e-3))


@pytest.mark.parametrize("option", [["--gamma", "0.25"], ["--slow-down", "30"]])
def test_the_command_line_reports_the_runs_own_jumps(generated, tmp_path, capsys, option):
    """simulate's "largest jump" is the run's, with --gamma and --slow-down (it was
    recomputed with the model's gamma: 9.394 reported where the run's jump is 1.593)."""
    from gradflow_codegen.cli import main

    package = generated(UNICYCLE)
    assert main(["simulate", str(UNICYCLE), "-o", str(tmp_path / "out"), *option]) == 0
    out = capsys.readouterr().out
    settings = {"gamma": 0.25} if option[0] == "--gamma" else {"slow_down": 30.0}
    run = package.simulate(**settings)
    largest = np.abs(run.jumps()).max(axis=0)
    for name, value in zip(package.CONTROLS, largest):
        assert f"{name}: max |u| " in out and f"sampling instant {value:.4g}" in out, out


@pytest.mark.parametrize("rates, warped", [(RATES, True), ({}, False)])
def test_the_smoothing_default_is_the_same_in_python_and_in_c(generated, rates, warped):
    """A model that does not declare ``smooth`` warps exactly when a rate limit is finite:
    Python's controller given rate limits, and a C controller whose options_default rates
    are overwritten (smooth stays SMOOTH_AUTO), choose the same ramp."""
    import ctypes

    package = generated(UNICYCLE)
    runtime, c = package._RUNTIME, package._RUNTIME.c
    assert package.SMOOTH is None and not package.RATE_LIMITS
    python = package.SampledController(rate_limits=rates)
    x = np.array([1.0, -1.0, 0.5])
    python(x, 0.0)
    options = runtime.options_type()
    c["options_default"](options=options)
    for row, name in enumerate(package.CONTROLS):
        options.rate_limits[row] = rates.get(name, np.inf)
    state = ctypes.create_string_buffer(c["controller_size"]())
    p = runtime.params(None)
    assert c["controller_init"](c=state, p=p, gamma=package.GAMMA, eps=package.EPSILON,
                                t0=0.0, options=options) == 0
    u = np.empty(runtime.m)
    assert c["controller_step"](c=state, x=x, t=0.0, u=u) == 0
    interval = np.empty(5 + runtime.n)
    assert c["controller_interval"](c=state, out=interval) == 1
    ramp = python._interval()[4]
    assert (ramp > 0) == warped
    assert interval[3] == ramp
    assert interval[2] == python.stretch
