"""The package runtime (gradflow_codegen/runtime.py, each package's ``_runtime.py``): the
one singularity test, and the Python loop that runs without a compiler against the C loop."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from gradflow_codegen import runtime

from .conftest import ROOT, assert_close

TESTS = ROOT / "tests" / "models"
MODELS = ROOT / "models"


def fallback_of(package, monkeypatch) -> runtime.Runtime:
    """The same package's runtime over CasADi's serialized functions (no compiled library)."""
    monkeypatch.setenv("GRADFLOW_FORCE_FALLBACK", "1")
    with pytest.warns(RuntimeWarning, match="serialized"):
        fallback = runtime.Runtime(package._RUNTIME.spec, Path(package.__file__).parent)
    assert not fallback.compiled and package.COMPILED
    return fallback


@pytest.mark.parametrize("model, x0, mode, t_final", [
    ("singular_at_t1", None, "pi", None),
    ("singular_at_t1", None, "classical", None),
    ("overflow", [8.0, 0, 0], "pi", None),
    ("blow_up", None, "gradient", None),
    ("blow_up", None, "classical", 3.0),
])
def test_the_fallback_fails_with_the_compiled_loops_error_at_the_same_time(
        model, x0, mode, t_final, generated, monkeypatch):
    package = generated(TESTS / f"{model}.yaml")
    fallback = fallback_of(package, monkeypatch)
    with pytest.raises(package.SimulationError) as compiled:
        package.simulate(x0, mode=mode, t_final=t_final, keep="final")
    with pytest.raises(runtime.SimulationError) as python:
        fallback.simulate(x0, mode=mode, t_final=t_final, keep="final")
    assert str(python.value) == str(compiled.value)
    assert python.value.time == compiled.value.time
    assert_close(python.value.state, compiled.value.state, 1e-12, "state at the fault")


LOOPS = [(model, mode, False) for model in ("unicycle_stabilize", "nonholonomic_integrator_3",
                                            "unicycle_track_kitty_feasible")
         for mode in ("pi", "classical", "gradient")]
# under limits: every mode on the unicycle, and the feedforward's bound on the kitty model
LOOPS += [("unicycle_stabilize", mode, True) for mode in ("pi", "classical", "gradient")]
LOOPS += [("unicycle_track_kitty_feasible", "pi", True)]


@pytest.mark.parametrize("model, mode, limited", LOOPS,
                         ids=[f"{'limited' if lim else 'unlimited'}-{mode}-{model}"
                              for model, mode, lim in LOOPS])
def test_the_fallback_runs_the_compiled_loops_steps(model, mode, limited, generated,
                                                    monkeypatch):
    package = generated(MODELS / f"{model}.yaml")
    fallback = fallback_of(package, monkeypatch)
    # the Python Dormand-Prince sub-steps of classical runs are slow: fewer intervals there
    intervals = 2 if mode == "classical" else 12
    settings = dict(t0=0.3, t_final=0.3 + intervals * 0.1, epsilon=0.1, gamma=0.7, substeps=24)
    if limited:  # a third of the unlimited peaks: the limits bind
        peaks = np.max(np.abs(package.simulate(mode="pi", limits={}, **settings).u), axis=0)
        settings["limits"] = dict(zip(package.CONTROLS, peaks / 3))
    compiled = package.simulate(mode=mode, **settings)
    python = fallback.simulate(mode=mode, **settings)
    # the error-controlled sub-steps of the continuous modes may choose differently where
    # rounding puts an error estimate at its threshold: they agree to their tolerance there
    tolerance = 1e-12 if mode == "pi" or not (limited or mode == "classical") else 1e-9
    assert (compiled.stretch.max() > 1.5) == limited
    assert_close(python.t, compiled.t, 1e-13, "times")
    assert_close(python.x, compiled.x, tolerance, "states")
    assert_close(python.u, compiled.u, tolerance, "controls")
    assert_close(python.stretch, compiled.stretch, tolerance, "stretch")
    X0 = np.asarray(package.SIMULATION["x0"]) + np.array([[0.0], [0.2]])
    batch = fallback.simulate_batch(X0, mode=mode, keep="samples", controls=False, **settings)
    assert batch.u is None
    assert_close(batch.x, package.simulate_batch(X0, mode=mode, keep="samples", **settings).x,
                 tolerance, "batch states")


def test_the_fallback_controller_and_coefficients_agree(generated, monkeypatch, rng):
    package = generated(MODELS / "nonholonomic_integrator_3.yaml")
    fallback = fallback_of(package, monkeypatch)
    for _ in range(10):
        x, t = rng.standard_normal(6), float(rng.uniform(0, 5))
        assert_close(fallback.coefficients(x, t), package.coefficients(x, t), 1e-12, "a")
    compiled_controller, python_controller = package.SampledController(), None

    class Controller(runtime.SampledController):
        runtime = fallback

    python_controller = Controller()
    for t in np.arange(0, 1, 0.013):
        x = rng.standard_normal(6)
        assert_close(python_controller(x, t), compiled_controller(x, t), 1e-9, "u")


def test_solve_checked_is_the_c_loops_singularity_test():
    F = np.array([[1.0, 2.0], [3.0, 4.0]])
    assert_close(runtime.solve_checked(F, [1.0, 1.0]), np.linalg.solve(F, [1.0, 1.0]), 1e-14)
    # A pivot at the tolerance of the largest entry is singular; just above it is not.
    scale = 1e3
    almost = np.array([[scale, 0.0], [0.0, scale * runtime.SINGULAR_TOL]])
    assert runtime.is_singular(almost)
    almost[1, 1] *= 1.01
    assert not runtime.is_singular(almost)
    assert runtime.is_singular(np.array([[1.0, np.nan], [0.0, 1.0]]))
    assert runtime.solve_checked(np.eye(2), [np.inf, 0.0]) is None
    # Tall matrices: whether the columns are dependent.
    assert runtime.is_singular(np.array([[1.0, 2.0], [2.0, 4.0], [3.0, 6.0]]))
    assert not runtime.is_singular(np.array([[1.0, 0.0], [0.0, 1.0], [1.0, 1.0]]))


def test_bad_arguments_are_argument_errors(generated):
    package = generated(MODELS / "unicycle_stabilize.yaml")
    for call, message in [
        (lambda: package.simulate(t_final="abc"), "t_final must be a number"),
        (lambda: package.simulate([None, 0, 0]), "x0 must be 3 finite numbers"),
        (lambda: package.simulate_batch(np.zeros((2, 3)), threads=257), "threads must be"),
        (lambda: package.simulate_batch(np.zeros((2, 3)), threads=0), "threads must be"),
        (lambda: package.coefficients([0, 0, 0], None), "t must be a number"),
        (lambda: package.potential([0, 0, 0], "abc"), "t must be a number"),
        (lambda: package.simulate(t0=-1e308, t_final=1e308), "intervals"),
        (lambda: package.simulate(epsilon=5e-324), "epsilon must be at least"),
        (lambda: package.simulate(t_final=1e6), "GiB"),
        (lambda: package.simulate(t_final=0, substeps=2 ** 31), "substeps"),
        (lambda: package.simulate_batch(np.zeros((0, 3))), "no initial state"),
    ]:
        with pytest.raises(package.ArgumentError, match=message):
            call()
    assert issubclass(package.ArgumentError, ValueError)


def test_an_overflowing_gain_is_not_called_singular(generated):
    package = generated(ROOT / "models" / "unicycle_stabilize.yaml")
    with pytest.raises(package.SimulationError, match="NaN or Inf") as caught:
        package.simulate(gamma=1e308, t_final=1)
    assert "singular" not in str(caught.value)


@pytest.mark.parametrize("epsilon", [1e-300, 1e-10])
def test_an_epsilon_too_small_for_doubles_is_refused(generated, epsilon):
    package = generated(ROOT / "models" / "unicycle_stabilize.yaml")
    with pytest.raises(package.ArgumentError, match="epsilon must be at least 1e-09"):
        package.SampledController(epsilon=epsilon)
    with pytest.raises(package.ArgumentError, match="epsilon must be at least"):
        package.simulate(epsilon=epsilon, t_final=1e-9)
