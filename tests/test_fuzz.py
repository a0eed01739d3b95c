"""Fuzzing the loader and the expression parser: valid and mangled model files either load or
raise the tool's own ModelError, never anything else. ``make fuzz`` runs many more examples
(GRADFLOW_FUZZ_EXAMPLES)."""

from __future__ import annotations

import os

import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gradflow_codegen.errors import ModelError
from gradflow_codegen.frontend.model import build_model
from gradflow_codegen.frontend.yamlsafe import parse_document

EXAMPLES = int(os.environ.get("GRADFLOW_FUZZ_EXAMPLES", "250"))
FUZZ = settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=list(HealthCheck),
                derandomize=True)

NAMES = st.sampled_from(["x1", "x2", "x3", "y", "theta", "a", "b", "t", "pi", "sin", "_x",
                         "import", "x-1", "", "1x"])
ATOMS = st.one_of(st.sampled_from(["x1", "x2", "x3", "a", "t", "pi", "E"]),
                  st.integers(-5, 5).map(str), st.floats(-10, 10, allow_nan=False).map(repr))


def expressions(depth: int = 3):
    if depth == 0:
        return ATOMS
    inner = expressions(depth - 1)
    return st.one_of(
        ATOMS,
        st.tuples(inner, st.sampled_from(["+", "-", "*", "/", "**"]), inner).map(
            lambda p: f"({p[0]} {p[1]} {p[2]})"),
        st.tuples(st.sampled_from(["sin", "cos", "exp", "sqrt", "abs", "sign", "atan"]), inner)
        .map(lambda p: f"{p[0]}({p[1]})"),
        st.tuples(inner, inner, inner).map(lambda p: f"where({p[0]} > {p[1]}, {p[1]}, {p[2]})"),
    )


@st.composite
def valid_models(draw):
    n = draw(st.integers(1, 4))
    states = [f"x{i}" for i in range(1, n + 1)][:3] + [f"z{i}" for i in range(3, n)]
    fields = {f"f{k}": [draw(expressions(2)) for _ in states]
              for k in range(1, draw(st.integers(1, 3)) + 1)}
    model = {"name": draw(st.sampled_from(["m", "model_a", "robot"])), "states": states,
             "parameters": {"a": draw(st.sampled_from([1, 0.5, "pi/2", -2]))},
             "vector_fields": fields, "potential": draw(expressions(3))}
    if draw(st.booleans()):
        model["controller"] = {"gamma": draw(st.floats(0.1, 5)),
                               "epsilon": draw(st.floats(0.01, 1))}
    if draw(st.booleans()):
        model["simulation"] = {"x0": [0] * len(states), "t0": 0, "t_final": 1,
                               "substeps": draw(st.integers(1, 60))}
    return model


YAML_VALUES = st.recursive(
    st.one_of(st.none(), st.booleans(), st.integers(), st.floats(), st.text(max_size=20),
              expressions(2)),
    lambda children: st.one_of(st.lists(children, max_size=4),
                               st.dictionaries(st.text(max_size=8), children, max_size=4)),
    max_leaves=8)


@st.composite
def mangled_models(draw):
    model = draw(valid_models())
    for _ in range(draw(st.integers(1, 4))):
        path, target = [], model
        while isinstance(target, (dict, list)) and target and draw(st.booleans()):
            key = draw(st.sampled_from(sorted(target) if isinstance(target, dict)
                                       else list(range(len(target)))))
            path.append(key)
            if not isinstance(target[key], (dict, list)):
                break
            target = target[key]
        action = draw(st.sampled_from(["replace", "delete", "add"]))
        if not isinstance(target, (dict, list)) or not target:
            continue
        key = draw(st.sampled_from(sorted(target) if isinstance(target, dict)
                                   else list(range(len(target)))))
        if action == "delete":
            del target[key]
        elif action == "add" and isinstance(target, dict):
            target[draw(st.text(max_size=10))] = draw(YAML_VALUES)
        else:
            target[key] = draw(YAML_VALUES)
    return model


def load_text(text: str) -> None:
    try:
        build_model(parse_document(text, "fuzz.yaml"))
    except ModelError as error:
        assert "fuzz.yaml" in str(error)


@FUZZ
@given(valid_models())
def test_valid_models_load_or_are_refused_by_the_tool(model):
    load_text(yaml.safe_dump(model, sort_keys=False))


@FUZZ
@given(mangled_models())
def test_mangled_models_are_refused_by_the_tool(model):
    load_text(yaml.safe_dump(model, sort_keys=False, allow_unicode=True))


@FUZZ
@given(valid_models(), st.lists(st.tuples(st.integers(0, 10_000), st.text(max_size=4)),
                                max_size=5))
def test_text_level_edits_are_refused_by_the_tool(model, edits):
    text = yaml.safe_dump(model, sort_keys=False)
    for position, insertion in edits:
        position %= len(text) + 1
        text = text[:position] + insertion + text[position + len(insertion):]
    load_text(text)


def test_a_generated_valid_model_really_loads():
    model = {"name": "m", "states": ["x1", "x2"], "vector_fields": {"f1": ["1", "0"],
                                                                    "f2": ["0", "x1"]},
             "potential": "x1**2 + x2**2"}
    loaded = build_model(parse_document(yaml.safe_dump(model), "ok.yaml"))
    assert loaded.n == 2 and loaded.m == 2
