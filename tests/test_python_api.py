"""Models from Python: text, mappings and sympy objects, compile_model(), and the notebook helpers."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import sympy as sp
import yaml

import gradflow_codegen as g
from gradflow_codegen.codegen.functions import build_functions
from gradflow_codegen.codegen.render import render_sources
from gradflow_codegen.derivation.derive import derive

from .conftest import ROOT

x1, x2, x3 = sp.symbols("x1 x2 x3", real=True)
xs1, xs2, xs3 = sp.symbols("xs1 xs2 xs3", real=True)


def unicycle(**overrides):
    settings = dict(states=[x1, x2, x3],
                    fields={"f1": sp.Matrix([sp.cos(x3), sp.sin(x3), 0]), "f2": sp.Matrix([0, 0, 1])},
                    potential=(x1 - xs1) ** 2 + (x2 - xs2) ** 2 + (x3 - xs3) ** 2,
                    parameters={xs1: 1, xs2: -1, xs3: sp.pi},
                    controller={"gamma": 1.0, "epsilon": 0.1},
                    simulation={"x0": [0, 0, 0], "t0": 0, "t_final": 6, "substeps": 50})
    settings.update(overrides)
    return g.model_from_sympy("unicycle_py", **settings)


EQUIVALENT_YAML = """\
name: unicycle_py
states: [x1, x2, x3]
parameters: {xs1: 1, xs2: -1, xs3: pi}
vector_fields:
  f1: [cos(x3), sin(x3), 0]
  f2: [0, 0, 1]
potential: (x1 - xs1)**2 + (x2 - xs2)**2 + (x3 - xs3)**2
controller: {gamma: 1.0, epsilon: 0.1}
simulation: {x0: [0, 0, 0], t0: 0, t_final: 6, substeps: 50}
"""


def test_a_model_from_sympy_generates_the_yaml_equivalents_files_byte_for_byte():
    from_sympy, from_yaml = unicycle(), g.load_model_text(EQUIVALENT_YAML, "unicycle_py.yaml")
    assert from_sympy.normalized == from_yaml.normalized and from_sympy.hash == from_yaml.hash
    files = [render_sources(d, build_functions(d), "key")
             for d in map(derive, (from_sympy, from_yaml))]
    assert files[0].keys() == files[1].keys()
    for name in files[0]:
        assert files[0][name] == files[1][name], name
    assert g.model_from_dict(yaml.safe_load(EQUIVALENT_YAML)).hash == from_yaml.hash


def test_compile_imports_the_package_from_the_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("GRADFLOW_CACHE", str(tmp_path / "cache"))
    package = g.compile_model(unicycle())
    assert Path(package.__file__).parent.parent.parent == tmp_path / "cache"
    trajectory = package.simulate()
    assert np.linalg.norm(trajectory.x[-1] - [1, -1, math.pi]) < 1e-4
    again = g.compile_model(ROOT / "models" / "unicycle_stabilize.yaml", outdir=tmp_path / "out")
    assert (tmp_path / "out" / "unicycle_stabilize" / "__init__.py").exists()
    assert again.NAME == "unicycle_stabilize"


@pytest.mark.parametrize("build, field, message", [
    (lambda: unicycle(fields={"f1": [x2 * sp.Symbol("y")], "f2": [0, 0, 1]}),
     "vector_fields.f1", "expected 3 expressions"),
    (lambda: unicycle(fields={"f1": [sp.Symbol("y"), 0, 0], "f2": [0, 0, 1]}),
     "vector_fields.f1[0]", "undeclared name 'y'"),
    (lambda: unicycle(fields={"f1": [sp.I * x1, 0, 0], "f2": [0, 0, 1]}),
     "vector_fields.f1[0]", "non-real"),
    (lambda: unicycle(fields={"f1": [sp.gamma(x1), 0, 0], "f2": [0, 0, 1]}),
     "vector_fields.f1[0]", "unknown function 'gamma'"),
    (lambda: unicycle(fields={"f1": sp.Matrix([[1, 0], [0, 1]]), "f2": [0, 0, 1]}),
     "vector_fields.f1", "3 x 1 Matrix"),
    (lambda: unicycle(potential=sp.Matrix([x1])), "potential", "Matrix"),
    (lambda: unicycle(potential=object()), "potential", "sympy expression"),
    (lambda: g.model_from_dict({"name": "a", 3: "b"}), None, "keys must be strings"),
    (lambda: g.model_from_dict({**yaml.safe_load(EQUIVALENT_YAML), "potential": object()}),
     "potential", "expected text, a number"),
    (lambda: g.load_model_text("name: [unclosed\n", "mine"), None, "not valid YAML"),
    (lambda: g.load_model_text(EQUIVALENT_YAML.replace("cos(x3)", "__import__('os')"), "mine"),
     "vector_fields.f1[0]", ""),
])
def test_bad_models_from_python_name_the_field(build, field, message):
    with pytest.raises(g.ModelError) as error:
        build()
    text = str(error.value)
    assert message in text, text
    if field is not None:
        assert f": {field}:" in text, text
    assert text.startswith(("<model unicycle_py>", "<dict>", "mine"))


def test_a_piecewise_potential_prints_as_where():
    m = unicycle(potential=sp.Piecewise((x1 ** 2, x1 > 0), (x1 ** 4, True)) + x2 ** 2 + x3 ** 2)
    assert "where(x1 > 0, x1**2, x1**4)" in m.normalized



def test_trajectories_for_notebooks(generated):
    package = generated(ROOT / "models" / "unicycle_stabilize.yaml")
    trajectory = package.simulate(t_final=1)
    table = trajectory.to_numpy()
    assert table.shape == (len(trajectory.t), 1 + 3 + 2)
    frame = trajectory.to_pandas()
    assert list(frame.columns) == ["t", "x1", "x2", "x3", "u_f1", "u_f2"]
    assert np.array_equal(frame.to_numpy(), table) and frame.attrs["mode"] == "pi"
    assert "Trajectory(mode=&#x27;pi&#x27;, N=" in trajectory._repr_html_()
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, ax = plt.subplots()
    assert trajectory.plot(ax) is ax and len(ax.lines) == 3
    plt.close(figure)
    assert "<table>" in package.BASIS._repr_html_() and package.BASIS == {
        "fields": ["f1", "f2"], "brackets": [["f1", "f2"]], "kappa": [1]}
    assert "\\cos" in g.load_model(str(ROOT / "models" / "unicycle_stabilize.yaml"))._repr_latex_()


def _nested(depth: int):
    expression = x1
    for _ in range(depth):
        expression = sp.sin(expression, evaluate=False)
    return expression


@pytest.mark.parametrize("potential, message", [
    (lambda: sp.Symbol("x1 + x2", real=True) ** 2, "the Symbol name 'x1 [+] x2' is not a name"),
    (lambda: sp.Integer(10) ** 5000 * x1 ** 2, "a number has more than 399 digits"),
    (lambda: sp.Rational(1, 10 ** 600) * x1 ** 2, "a number has more than 399 digits"),
    (lambda: _nested(150), "nested"),
    (lambda: _nested(900), "nested"),
    (lambda: 10 ** 5000, "a number has more than 399 digits"),
    (lambda: -10 ** 5000, "a number has more than 399 digits"),
    (lambda: sp.Add(*sp.symbols("y0:20001", real=True)) + x1 ** 2,
     "more than 20000 subexpressions"),
], ids=["symbol-name-is-text", "10**5000", "1/10**600", "150-deep", "900-deep",
        "python-int-10**5000", "python-int--10**5000", "20000-terms"])
def test_hostile_sympy_objects_are_model_errors_naming_the_field(potential, message):
    with pytest.raises(g.ModelError, match=message) as caught:
        unicycle(potential=potential())
    assert caught.value.field == "potential"


@pytest.mark.parametrize("where", ["potential", "controller", "simulation", "vector_fields"])
def test_a_python_int_of_5000_digits_in_a_dict_is_a_model_error(where):
    data = {"name": "big", "states": ["x1", "x2", "x3"],
            "vector_fields": {"f1": ["cos(x3)", "sin(x3)", 0], "f2": [0, 0, 1]},
            "potential": "x1**2 + x2**2 + x3**2"}
    huge = 10 ** 5000
    if where == "potential":
        data["potential"] = huge
    elif where == "controller":
        data["controller"] = {"gamma": huge, "epsilon": 0.1}
    elif where == "simulation":
        data["simulation"] = {"x0": [huge, 0, 0], "t0": 0, "t_final": 1}
    else:
        data["vector_fields"]["f2"] = [0, 0, huge]
    with pytest.raises(g.ModelError, match="more than 399 digits"):
        g.model_from_dict(data)


def test_check_and_report_take_a_model_or_its_file():
    path = ROOT / "models" / "unicycle_stabilize.yaml"
    text = g.check(path)
    assert "n = 3 states, m = 2 inputs" in text and "rank condition: holds" in text
    assert g.check(g.load_model(str(path))) == text
    markdown = g.report(str(path))
    assert "## Lie brackets" in markdown and "\\nabla_x P" in markdown
    with pytest.raises(g.ModelError, match="expected a Model or a model file's path"):
        g.report(42)
