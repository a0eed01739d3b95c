"""Angles: measured headings in any branch, wrap() in expressions, and check's warning."""

from __future__ import annotations

import math

import numpy as np
import pytest
import sympy

from gradflow_codegen.analysis.check import check_text
from gradflow_codegen.derivation.derive import derive
from gradflow_codegen.errors import ModelError
from gradflow_codegen.frontend.expressions import parse_expression
from gradflow_codegen.frontend.model import load_model

from .conftest import ROOT, assert_close

UNICYCLE = ROOT / "models" / "unicycle_stabilize.yaml"
DIFFDRIVE = ROOT / "models" / "diffdrive.yaml"


@pytest.fixture(scope="module")
def angled(tmp_path_factory):
    """unicycle_stabilize (target heading exactly pi, P not periodic) with x3 an angle."""
    path = tmp_path_factory.mktemp("angles") / "unicycle_angles.yaml"
    path.write_text(UNICYCLE.read_text().replace("name: unicycle_stabilize",
                                                 "name: unicycle_angles\nangles: [x3]"))
    return path


def wrapped(heading):
    return math.atan2(math.sin(heading), math.cos(heading))


def test_wrapped_headings_give_the_continuous_headings_controls(angled, generated):
    package = generated(angled)
    assert package.ANGLES == ["x3"]
    trajectory = package.simulate(t_final=3)
    headings = trajectory.x[:, 2]
    assert headings.max() > math.pi and headings.min() < math.pi, "must cross the target pi"
    make = package.SampledController
    continuous, branch = make(), make()
    jumps = 0
    for t, x in zip(trajectory.t[:-1:3], trajectory.x[:-1:3]):
        measured = np.array([x[0], x[1], wrapped(x[2])])
        jumps += measured[2] < 0
        assert_close(branch(measured, t), continuous(x, t), 1e-9, f"u at t = {t}")
    assert jumps > 0, "the measured heading must jump at +-pi"
    # without unwrapping (a fresh controller at each call) the same measurement steers away
    row = int(np.argmax(headings))
    x, t = trajectory.x[row], trajectory.t[row]
    assert not np.allclose(make()([x[0], x[1], wrapped(x[2])], t), make()(x, t))


def test_check_warns_when_P_is_not_periodic_in_an_angle(angled):
    text = check_text(derive(load_model(str(angled))))
    assert "warning: angles: P is not 2 pi-periodic in x3" in text
    assert "2 - 2*cos(x3" in text
    assert "warning" not in check_text(derive(load_model(str(DIFFDRIVE))))


def test_wrap_is_in_minus_pi_to_pi_with_derivative_one():
    a = sympy.Symbol("a", real=True)
    expr = parse_expression("wrap(a)", {"a": a})
    f = sympy.lambdify(a, expr)
    for value in [0.0, 1.0, 3.0, 3.2, -3.2, 7.0, -100.0, math.pi]:
        result = f(value)
        assert -math.pi < result <= math.pi + 1e-15
        assert abs(math.remainder(result - value, 2 * math.pi)) < 1e-12
    derivative = sympy.lambdify(a, sympy.diff(expr, a))
    assert all(abs(derivative(v) - 1) < 1e-12 for v in [0.1, 2.0, -3.0, 10.0])


@pytest.mark.parametrize("angles, field, message", [
    ("[x9]", "angles[0]", "one of the states"),
    ("[xs1]", "angles[0]", "one of the states"),
    ("[x3, x3]", "angles", "listed twice"),
    ("x3", "angles", "a list"),
])
def test_bad_angles(angles, field, message, tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text(UNICYCLE.read_text() + f"angles: {angles}\n")
    with pytest.raises(ModelError) as error:
        load_model(str(path))
    assert f": {field}:" in str(error.value) and message in str(error.value)


def test_the_c_controller_unwraps_angles_itself(angled, generated):
    """The firmware path: controller_step called directly, without the Python wrapper."""
    import ctypes

    package = generated(angled)
    c = package._RUNTIME.c
    trajectory = package.simulate(t_final=3)

    def controller():
        state = ctypes.create_string_buffer(c["controller_size"]())
        p = package._RUNTIME.params(None)
        assert c["controller_init"](c=state, p=p, gamma=package.GAMMA,
                                    eps=package.EPSILON, t0=0.0, options=None) == 0
        return state

    continuous, branch = controller(), controller()
    u_continuous, u_branch = np.empty(2), np.empty(2)
    jumps = 0
    for t, x in zip(trajectory.t[:-1:3], trajectory.x[:-1:3]):
        measured = np.array([x[0], x[1], wrapped(x[2])])
        jumps += measured[2] < 0
        x = np.ascontiguousarray(x)
        assert c["controller_step"](c=continuous, x=x, t=t, u=u_continuous) == 0
        assert c["controller_step"](c=branch, x=measured, t=t, u=u_branch) == 0
        assert_close(u_branch, u_continuous, 1e-9, f"u at t = {t}")
    assert jumps > 0
