"""The package runtime (gradflow_codegen/runtime/, each package's ``_runtime/``): the one
table of shared numbers that the compiled library reports back, the one singularity test,
a package without a compiled library, and a compiler that rejects the generated code."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from gradflow_codegen import runtime
from gradflow_codegen.runtime import constants
from gradflow_codegen.runtime.library import library_constants

from .conftest import ROOT

TESTS = ROOT / "tests" / "models"
MODELS = ROOT / "models"


@pytest.mark.parametrize("model", ["unicycle_stabilize", "chained_form_4"])
def test_the_compiled_library_reports_the_runtimes_numbers(model, generated):
    package = generated(MODELS / f"{model}.yaml")
    reported = library_constants(package._RUNTIME.c)
    expected = constants.c_table()
    assert len(reported) == len(expected)
    names = [name for name, _ in constants.C_CONSTANTS] + ["tableau"] * (
        len(expected) - len(constants.C_CONSTANTS))
    differing = [(name, got, want) for name, got, want in zip(names, reported, expected)
                 if got != want]
    assert not differing, differing
    # the table is what Python runs with too
    assert reported[0] == runtime.constants.SINGULAR_TOL == 1e-12


def test_the_headers_define_the_status_codes_from_the_table(generated):
    package = generated(MODELS / "unicycle_stabilize.yaml")
    header = (Path(package.__file__).parent / "unicycle_stabilize_controller.h").read_text()
    for code, (name, _, _) in enumerate(constants.STATUS_CODES):
        assert f"#define UNICYCLE_STABILIZE_{name} {code}" in header
    assert runtime.STATUS[constants.SINGULAR] == "F is singular or ill-conditioned"


def _generate_with(compiler: str, outdir: Path):
    """gradflow-gen in a fresh interpreter with CC set: the completed process."""
    env = {key: value for key, value in os.environ.items() if key != "PYTHONPATH"}
    env["CC"] = compiler
    return subprocess.run([sys.executable, "-m", "gradflow_codegen.cli",
                           str(MODELS / "unicycle_stabilize.yaml"), "-o", str(outdir)],
                          capture_output=True, text=True, env=env, timeout=300)


def test_a_compiler_that_rejects_the_generated_code_is_an_error_not_a_slow_package(tmp_path):
    compiler = tmp_path / "failing-cc"
    compiler.write_text("#!/bin/sh\necho 'unicycle_stabilize.c:1:1: error: boom' >&2\nexit 1\n")
    compiler.chmod(0o755)
    outdir = tmp_path / "out"
    result = _generate_with(str(compiler), outdir)
    assert result.returncode == 1, result.stderr
    assert "rejected the generated code" in result.stderr and "boom" in result.stderr
    assert "unicycle_stabilize.yaml" in result.stderr
    assert not (outdir / "unicycle_stabilize").exists()


def test_is_singular_pivots_against_the_largest_entry():
    # A pivot at the tolerance of the largest entry is singular; just above it is not.
    scale = 1e3
    almost = np.array([[scale, 0.0], [0.0, scale * constants.SINGULAR_TOL]])
    assert runtime.is_singular(almost)
    almost[1, 1] *= 1.01
    assert not runtime.is_singular(almost)
    assert runtime.is_singular(np.array([[1.0, np.nan], [0.0, 1.0]]))
    assert not runtime.is_singular(np.array([[0.0, 1.0], [1.0, 0.0]]))  # needs a row swap
    # Tall matrices: whether the columns are dependent.
    assert runtime.is_singular(np.array([[1.0, 2.0], [2.0, 4.0], [3.0, 6.0]]))
    assert not runtime.is_singular(np.array([[1.0, 0.0], [0.0, 1.0], [1.0, 1.0]]))


def test_is_singular_decides_as_the_c_law_does(generated):
    """The basis choice's Python test and the C law's elimination (coefficients) give one
    decision on F either side of the tolerance: singular_at_t1's F has pivots (t - 1)
    against entries of order 1."""
    package = generated(ROOT / "tests" / "models" / "singular_at_t1.yaml")
    rng = np.random.default_rng(7)
    decisions = []
    for exponent in np.linspace(-13.5, -10.5, 61):
        x = rng.uniform(-2, 2, 3)
        t = 1.0 + rng.choice([-1.0, 1.0]) * 10.0 ** exponent
        expected = runtime.is_singular(package.F(x, t))
        try:
            package.coefficients(x, t)
            singular = False
        except package.SimulationError as error:
            assert "singular" in str(error), error
            singular = True
        assert singular == expected, (x, t)
        decisions.append(singular)
    assert any(decisions) and not all(decisions), "the points must straddle the tolerance"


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


def test_large_stacks_are_evaluated_in_slices(generated):
    """A stack larger than one CasADi map's slice (8,192 points) is evaluated slice by slice,
    with the same values as point by point (a single map over 2 million points asked for
    7 GB of work arrays)."""
    package = generated(ROOT / "models" / "unicycle_stabilize.yaml")
    states = np.random.default_rng(3).standard_normal((20_000, 3))
    times = np.linspace(0.0, 1.0, 20_000)
    values = package.potential(states, times)
    assert values.shape == (20_000,)
    for k in (0, 8191, 8192, 19_999):
        assert values[k] == package.potential(states[k], times[k])
