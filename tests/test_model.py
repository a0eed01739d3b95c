"""Bad model files: each one exits 2 with one line naming the file and the field, quickly,
writing nothing. Plus the loader's normal behaviour."""

from __future__ import annotations

import copy
import re
import subprocess
import time

import pytest
import yaml

from gradflow_codegen.cli import main
from gradflow_codegen.errors import ModelError
from gradflow_codegen.frontend.model import load_model

from .conftest import PYTHON, ROOT, clean_env

BASE = {
    "name": "bad_model",
    "states": ["x1", "x2", "x3"],
    "parameters": {"xs1": 1, "xs2": -1, "xs3": "pi"},
    "definitions": {"e2": "(x1 - xs1)**2 + (x2 - xs2)**2 + (x3 - xs3)**2"},
    "vector_fields": {"f1": ["cos(x3)", "sin(x3)", 0], "f2": [0, 0, 1]},
    "potential": "e2",
    "basis": {"fields": ["f1", "f2"], "brackets": [["f1", "f2"]], "kappa": [1]},
    "controller": {"gamma": 1.0, "epsilon": 0.1},
    "simulation": {"x0": [0, 0, 0], "t0": 0, "t_final": 1, "substeps": 20},
}


def variant(*edits):
    """BASE with edits applied: (path tuple, value) sets, (path tuple, DELETE) removes."""
    data = copy.deepcopy(BASE)
    for path, value in edits:
        target = data
        for key in path[:-1]:
            target = target[key]
        if value is DELETE:
            del target[path[-1]]
        else:
            target[path[-1]] = value
    return yaml.safe_dump(data, sort_keys=False)


DELETE = object()
FIELD = ("vector_fields", "f1")

# (case id, model text, field the message must name, what the message must say)
BAD_MODELS = [
    ("undeclared-name", variant((FIELD, ["cos(y)", "sin(x3)", 0])),
     r"vector_fields\.f1\[0\]", "undeclared name 'y'"),
    ("wrong-length", variant((FIELD, ["cos(x3)", "sin(x3)"])),
     r"vector_fields\.f1", "expected 3 expressions"),
    ("duplicate-state", variant((("states",), ["x1", "x1", "x3"])),
     r"states\[1\]", "declared twice"),
    ("state-is-time", variant((("states",), ["x1", "x2", "t"])), r"states\[2\]", "time name"),
    ("parameter-clashes-with-state", variant((("parameters", "x1"), 3)),
     r"parameters\.x1", "declared twice"),
    ("definition-clashes", variant((("definitions", "xs1"), "x1")),
     r"definitions\.xs1", "declared twice"),
    ("underscore-name", variant((("states",), ["_x", "x2", "x3"])), r"states\[0\]", "reserved"),
    ("reserved-function-name", variant((("states",), ["sin", "x2", "x3"])),
     r"states\[0\]", "function or constant"),
    ("bad-type-states", variant((("states",), "x1 x2 x3")), r"states", "expected a list"),
    ("boolean-for-number", variant((("controller", "gamma"), True)),
     r"controller\.gamma", "boolean"),
    ("null-for-expression", variant((FIELD, [None, "sin(x3)", 0])),
     r"vector_fields\.f1\[0\]", "null"),
    ("list-for-expression", variant((FIELD, [[1, 2], "sin(x3)", 0])),
     r"vector_fields\.f1\[0\]", "a list"),
    ("unknown-top-key", variant((("solver",), "rk4")), r"solver", "unknown key"),
    ("unknown-nested-key", variant((("simulation", "dt"), 0.1)),
     r"simulation\.dt", "unknown key"),
    ("missing-required", variant((("potential",), DELETE)), r"<model>|bad", "missing required key"),
    ("yaml-python-tag", "name: !!python/object/apply:os.system ['touch MARKER']\n",
     r"name", "YAML tag"),
    ("yaml-python-name-tag", variant() + "x: !!python/name:os.system\n", r"x", "YAML tag"),
    ("attribute-access", variant((FIELD, ["x3.real", "sin(x3)", 0])),
     r"vector_fields\.f1\[0\]", "attribute access"),
    ("dunder-import", variant((FIELD, ["__import__('os').system('touch MARKER')", 0, 0])),
     r"vector_fields\.f1\[0\]", "only calls of the language"),
    ("lambda", variant((FIELD, ["(lambda: 1)()", 0, 0])), r"vector_fields\.f1\[0\]",
     "only calls|lambda"),
    ("subscript", variant((FIELD, ["x3[0]", 0, 0])), r"vector_fields\.f1\[0\]", "subscripting"),
    ("string-literal", variant((FIELD, ["'abc'", 0, 0])), r"vector_fields\.f1\[0\]",
     "not a number"),
    ("comprehension", variant((("potential",), "[x for x in x1]")), r"potential",
     "comprehension"),
    ("undeclared-function", variant((FIELD, ["gamma(x3)", 0, 0])),
     r"vector_fields\.f1\[0\]", "unknown function 'gamma'"),
    ("power-bomb", variant((("potential",), "9**9**9**9")), r"potential", "finite double"),
    ("division-by-zero", variant((("potential",), "e2 + 1/0")), r"potential",
     "division by zero"),
    ("very-long-expression", variant((("potential",), "+".join(["x1"] * 8000))),
     r"potential", "characters long"),
    ("deep-nesting", variant((("potential",), "-(" * 120 + "x1" + ")" * 120)),
     r"potential", "nested deeper than 100"),
    ("too-many-parentheses", variant((("potential",), "(" * 300 + "x1" + ")" * 300)),
     r"potential", "too many nested parentheses"),
    ("path-like-name", variant((("name",), "../evil")), r"name", "not a valid model name"),
    ("absolute-path-name", variant((("name",), "/tmp/evil")), r"name", "not a valid"),
    ("keyword-name", variant((("name",), "class")), r"name", "keyword"),
    ("module-name", variant((("name",), "numpy")), r"name", "module"),
    ("stdlib-module-name", variant((("name",), "os")), r"name", "module"),
    ("singular-basis", variant((("basis", "fields"), ["f1"]),
                               (("basis", "brackets"), [["f1", "f2"], ["f2", "f1"]]),
                               (("basis", "kappa"), [1, 2])),
     r"basis\.brackets\[1\]", "listed twice"),
    ("zero-bracket", variant((("vector_fields", "f2"), ["cos(x3)", "sin(x3)", 1]),
                             (("vector_fields", "f3"), [0, 0, 1]),
                             (("basis",), {"fields": ["f1", "f2", "f3"], "brackets": []}),
                             ),
     r"basis", "singular everywhere"),
    ("not-bracket-generating", variant((("vector_fields",), {"f1": [1, 0, 0], "f2": [0, 1, 0]}),
                                       (("basis",), DELETE)),
     r"vector_fields", "not bracket-generating"),
    ("repeated-kappa", variant((("vector_fields", "f3"), ["x2", 0, 0]),
                               (("basis",), {"fields": ["f1"], "brackets": [["f1", "f2"],
                                                                            ["f1", "f3"]],
                                             "kappa": [2, 2]})),
     r"basis\.kappa", "pairwise distinct"),
    ("kappa-zero", variant((("basis", "kappa"), [0])), r"basis\.kappa\[0\]", "natural"),
    ("basis-size", variant((("basis", "brackets"), []), (("basis", "kappa"), DELETE)), r"basis",
     r"\|S1\| \+ \|S2\|"),
    ("basis-unknown-field", variant((("basis", "fields"), ["f1", "g"])),
     r"basis\.fields\[1\]", "one of the controls"),
    ("epsilon-zero", variant((("controller", "epsilon"), 0)), r"controller\.epsilon",
     "positive"),
    ("epsilon-negative", variant((("controller", "epsilon"), -0.1)), r"controller\.epsilon",
     "positive"),
    ("gamma-negative", variant((("controller", "gamma"), -1)), r"controller\.gamma", "positive"),
    ("substeps-zero", variant((("simulation", "substeps"), 0)), r"simulation\.substeps",
     ">= 1"),
    ("t-final-before-t0", variant((("simulation", "t_final"), -1)), r"simulation\.t_final",
     "t_final > t0"),
    ("x0-wrong-length", variant((("simulation", "x0"), [0, 0])), r"simulation\.x0",
     "expected 3 numbers"),
    ("feedforward-uses-state", variant((("controller", "feedforward"), ["x1", 0])),
     r"controller\.feedforward\[0\]", "time and parameters only"),
    ("parameter-not-constant", variant((("parameters", "xs1"), "x2")), r"parameters\.xs1",
     "undeclared name"),
    ("duplicate-key", variant() + "states: [a, b, c]\n", r"states", "duplicate key"),
    ("alias-bomb", "a: &a [x, x, x, x, x, x, x, x, x, x]\nb: &b [*a, *a, *a, *a, *a, *a, *a, *a, *a, *a]\n"
                   "c: &c [*b, *b, *b, *b, *b, *b, *b, *b, *b, *b]\nd: &d [*c, *c, *c, *c, *c, *c, *c, *c, *c, *c]\n"
                   "e: &e [*d, *d, *d, *d, *d, *d, *d, *d, *d, *d]\nf: [*e, *e, *e, *e, *e, *e, *e, *e, *e, *e]\n",
     r"bad\.yaml", "expands to more than"),
    ("not-yaml", "name: [unclosed\n", r"bad\.yaml", "not valid YAML"),
    ("empty-file", "", r"bad\.yaml", "empty"),
    ("top-level-list", "- 1\n- 2\n", r"bad\.yaml", "expected a mapping"),
    ("condition-as-value", variant((("potential",), "x1 < 2")), r"potential", "condition"),
    ("where-arity", variant((("potential",), "where(x1 > 0, x1)")), r"potential",
     "3 arguments"),
    ("keyword-argument", variant((("potential",), "sin(x=x1)")), r"potential",
     "keyword arguments"),
    ("negative-limit", variant((("controller", "limits"), {"f1": -1})),
     r"controller\.limits\.f1", "positive"),
    ("limit-of-unknown-control", variant((("controller", "limits"), {"f9": 1})),
     r"controller\.limits\.f9", "one of the controls"),
    ("angle-not-a-state", variant((("angles",), ["xs1"])), r"angles\[0\]", "one of the states"),
    ("target-too-short", variant((("target",), [1, 2])), r"target", "expected 3 expressions"),
    ("target-depends-on-a-state", variant((("target",), [1, 2, "x1"])), r"target\[2\]",
     "not on the states"),
    ("plot-one-coordinate", variant((("plot",), {"position": ["x1"]})), r"plot\.position",
     "expected 2 state names"),
    ("plot-heading-unknown", variant((("plot",), {"position": ["x1", "x2"], "heading": "q"})),
     r"plot\.heading", "one of the states"),
    ("sampling-unknown", variant((("controller", "sampling"), "sometimes")),
     r"controller\.sampling", "one of \\['fixed', 'adaptive'\\]"),
    ("sampling-not-text", variant((("controller", "sampling"), [1])),
     r"controller\.sampling", "one of"),
    ("sampling-max-below-epsilon",
     variant((("controller", "sampling"), {"mode": "adaptive", "max_epsilon": 0.05})),
     r"controller\.sampling\.max_epsilon", "at least controller.epsilon = 0.1"),
    ("sampling-max-infinite",
     variant((("controller", "sampling"), {"mode": "adaptive", "max_epsilon": float("inf")})),
     r"controller\.sampling\.max_epsilon", ""),
    ("sampling-max-nan",
     variant((("controller", "sampling"), {"mode": "adaptive", "max_epsilon": float("nan")})),
     r"controller\.sampling\.max_epsilon", ""),
    ("sampling-max-with-fixed",
     variant((("controller", "sampling"), {"mode": "fixed", "max_epsilon": 1})),
     r"controller\.sampling\.max_epsilon", "give mode: adaptive"),
    ("sampling-unknown-key",
     variant((("controller", "sampling"), {"mode": "adaptive", "longest": 1})),
     r"controller\.sampling\.longest", "unknown key"),
    ("sampling-no-mode", variant((("controller", "sampling"), {"max_epsilon": 1})),
     r"controller\.sampling", "missing key 'mode'"),
]


@pytest.mark.parametrize("case, text, field, message", BAD_MODELS,
                         ids=[case[0] for case in BAD_MODELS])
def test_bad_model_exits_2_naming_file_and_field(case, text, field, message, tmp_path,
                                                 capsys, monkeypatch):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    monkeypatch.chdir(tmp_path)
    before = sorted(p.name for p in tmp_path.iterdir())
    start = time.process_time()
    status = main([str(path), "-o", str(tmp_path / "out")])
    cpu_seconds = time.process_time() - start
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert status == 2, captured.err
    assert len(lines) == 1, captured.err
    assert "bad.yaml" in lines[0]
    assert re.search(field, lines[0]), lines[0]
    assert re.search(message, lines[0]), lines[0]
    assert "Traceback" not in captured.err
    assert cpu_seconds < 5.0, f"{case} took {cpu_seconds:.2f} s of CPU time"
    assert sorted(p.name for p in tmp_path.iterdir()) == before, "a bad model wrote a file"
    assert not (tmp_path / "MARKER").exists()


def test_bad_model_from_a_real_process_has_no_traceback(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text(variant((FIELD, ["cos(y)", "sin(x3)", 0])))
    result = subprocess.run([PYTHON, "-m", "gradflow_codegen.cli", "check", str(path)],
                            capture_output=True, text=True, env=clean_env(), cwd=ROOT)
    assert result.returncode == 2
    assert result.stderr.count("\n") == 1 and "Traceback" not in result.stderr
    assert "bad.yaml:" in result.stderr and "vector_fields.f1[0]" in result.stderr


def test_errors_carry_the_yaml_line(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text(variant((FIELD, ["cos(x3)", "oops(x3)", 0])))
    with pytest.raises(ModelError, match=r"bad\.yaml:\d+: vector_fields\.f1\[1\]") as info:
        load_model(str(path))
    line = path.read_text().splitlines()[info.value.line - 1]
    assert "oops" in line


def test_defaults_and_constant_expressions(tmp_path):
    text = variant((("controller",), DELETE), (("simulation",), {"x0": [0, 0, "pi/2"]}))
    path = tmp_path / "ok.yaml"
    path.write_text(text)
    model = load_model(str(path))
    assert model.controller.gamma == 1.0 and model.controller.epsilon == 0.1
    assert model.simulation.substeps is None
    assert model.simulation.x0[2] == pytest.approx(1.5707963267948966)
    assert dict(model.plant.parameters)["xs3"] == pytest.approx(3.141592653589793)
    assert model.simulation.t_final == 10.0 and model.plant.time == "t"


def test_definitions_are_substituted_in_order(tmp_path):
    path = tmp_path / "ok.yaml"
    path.write_text(variant((("definitions",), {"d1": "x1 + 1", "d2": "d1**2"}),
                            (("potential",), "d2")))
    model = load_model(str(path))
    x1 = model.state_symbols[0]
    assert model.objective.potential.equals((x1 + 1) ** 2)


def test_shipped_models_load():
    for path in sorted((ROOT / "models").glob("*.yaml")):
        model = load_model(str(path))
        assert model.name == path.stem


def test_the_load_budget_cannot_be_swallowed(tmp_path, capsys, monkeypatch):
    from gradflow_codegen.errors import BudgetExceeded

    # ordinary handlers (except Exception, except ValueError) cannot catch it
    assert not issubclass(BudgetExceeded, Exception)
    monkeypatch.setenv("GRADFLOW_LOAD_SECONDS", "0.000001")
    status = main([str(ROOT / "models" / "unicycle_track_kitty_feasible.yaml"), "-o",
                   str(tmp_path / "out")])
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2 and len(err) == 1 and "loading took longer than" in err[0], err
    assert not (tmp_path / "out").exists()


def test_definitions_that_reuse_the_one_before_load_in_linear_time(tmp_path):
    """d_k = sin(d_{k-1}) + cos(d_{k-1}): a DAG of 3k nodes whose tree has 2^k (the issue's
    chain ran sympy for minutes). Bounded by CPU time, not wall-clock."""
    import resource

    lines = ["name: chain", "states: [x1, x2, x3]", "definitions:", "  d0: x1 + x2"]
    lines += [f"  d{k}: sin(d{k - 1}) + cos(d{k - 1})" for k in range(1, 25)]
    lines += ["vector_fields:", "  f1: [cos(x3), sin(x3), 0]", "  f2: [0, 0, 1]",
              "potential: d24**2 + x3**2"]
    path = tmp_path / "chain.yaml"
    path.write_text("\n".join(lines) + "\n")
    before = resource.getrusage(resource.RUSAGE_SELF).ru_utime
    model = load_model(str(path))
    assert resource.getrusage(resource.RUSAGE_SELF).ru_utime - before < 5.0
    assert model.n == 3


@pytest.mark.parametrize("text, message", [
    ("potentail: x1**2\n", r"unknown key 'potentail' \(did you mean 'potential'\?"),
    ("potential: x1^2 + x2\n", r"the operator \^ is not allowed; use \*\* for powers"),
    ("potential: x1**2 + w\n", r"undeclared name 'w' in 'x1\*\*2 \+ w'"),
    ("potential: x1**2 + x_1\n", r"undeclared name 'x_1' \(did you mean 'x1'\?\)"),
    ("potential: sin(x1 % 2)\n", r"the operator % is not allowed .* in 'x1 % 2' of "
                                 r"'sin\(x1 % 2\)'"),
    ("  potential: x1**2\n", r"indentation \(column 3\) does not match the lines above"),
    ("potential: [x1\n", r"a \[ list \] is not closed"),
], ids=["did-you-mean-key", "caret", "undeclared-in-expression", "did-you-mean-name",
        "piece-of-expression", "indentation", "unclosed-list"])
def test_messages_say_what_to_do(text, message):
    from gradflow_codegen import load_model_text

    base = "name: m\nstates: [x1, x2, x3]\nvector_fields: {f1: [cos(x3), sin(x3), 0], f2: [0, 0, 1]}\n"
    with pytest.raises(ModelError, match=message):
        load_model_text(base + text)
