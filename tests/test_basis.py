"""The basis: its choice when the model has none (the rule in the README) and its checks."""

from __future__ import annotations

import numpy as np
import pytest

from gradflow_codegen.derivation.basis import SAMPLES, sample_points
from gradflow_codegen.derivation.derive import derive
from gradflow_codegen.errors import BasisError
from gradflow_codegen.frontend.model import build_model
from gradflow_codegen.frontend.yamlsafe import parse_document


def model(fields: dict, states=("x1", "x2", "x3", "x4"), basis: str = "",
          x0: list | None = None, potential: str = "x1**2 + x2**2"):
    lines = [f"name: probe", f"states: [{', '.join(states)}]", "vector_fields:"]
    lines += [f"  {name}: [{', '.join(components)}]" for name, components in fields.items()]
    lines += [f"potential: {potential}"]
    if basis:
        lines += [f"basis: {basis}"]
    if x0 is not None:
        lines += [f"simulation: {{x0: {x0}}}"]
    return build_model(parse_document("\n".join(lines) + "\n", "probe.yaml"))


def chosen(fields: dict, **options):
    m = model(fields, **options)
    basis = derive(m).basis
    names = basis.names(m.plant.controls)
    return names["fields"], names["brackets"], names["kappa"]


def test_the_paper_choice_all_fields_and_one_bracket():
    assert chosen({"f1": ["cos(x3)", "sin(x3)", "0"], "f2": ["0", "0", "1"]},
                  states=("x1", "x2", "x3")) == (["f1", "f2"], [["f1", "f2"]], [1])


@pytest.mark.parametrize("a, b, expected", [
    ("1/1000", "1", [["f1", "f3"]]),   # [f1, f2] spans, but [f1, f3] is better conditioned
    ("1", "1/1000", [["f1", "f2"]]),
    ("1", "1", [["f1", "f2"]]),        # a tie goes to the first candidate in model order
])
def test_the_best_conditioned_bracket_is_chosen(a, b, expected):
    # [f1, f2] = a e4, [f1, f3] = b e4, [f2, f3] = 0.
    fields = {"f1": ["1", "0", "0", "0"], "f2": ["0", "1", "0", f"{a}*x1"],
              "f3": ["0", "0", "1", f"{b}*x1"]}
    assert chosen(fields) == (["f1", "f2", "f3"], expected, [1])


def test_fields_are_dropped_only_when_all_of_them_cannot_make_f_nonsingular():
    # f3 = f1 + f2 everywhere: no F with all three fields is nonsingular.
    fields = {"f1": ["1", "0", "0"], "f2": ["0", "1", "x1"], "f3": ["1", "1", "x1"]}
    assert chosen(fields, states=("x1", "x2", "x3")) == (["f1", "f2"], [["f1", "f2"]], [1])


def test_a_system_that_is_not_bracket_generating_is_refused_honestly():
    with pytest.raises(BasisError, match=r"not bracket-generating of degree 2, 3 or 4 at the "
                                         r"sample points: none of the \d+ choices .* nonsingular at "
                                         rf"all {SAMPLES} sample points .* give 'basis'"):
        chosen({"f1": ["1", "0", "0"], "f2": ["0", "1", "0"]}, states=("x1", "x2", "x3"))


SINGULAR_AT_X1_ZERO = {"f1": ["x1", "0", "0"], "f2": ["0", "1", "x1"]}  # det F = x1^2
GIVEN = "{fields: [f1, f2], brackets: [[f1, f2]]}"


def test_a_given_basis_singular_at_x0_is_refused_naming_x0():
    # x0 and the minimiser estimate of P (the origin) lie on x1 = 0; the random points do not.
    with pytest.raises(BasisError, match=r"F is singular .* at 2 of 24 sample points for the "
                                         r"basis \{f1, f2, \[f1, f2\]\}, e\.g\. at "
                                         r"simulation\.x0, t = 0"):
        chosen(SINGULAR_AT_X1_ZERO, states=("x1", "x2", "x3"), basis=GIVEN, x0=[0, 0.5, 0])


def test_a_given_basis_singular_off_the_samples_is_kept():
    fields, brackets, _ = chosen(SINGULAR_AT_X1_ZERO, states=("x1", "x2", "x3"), basis=GIVEN,
                                 x0=[1, 0, 0])
    assert (fields, brackets) == (["f1", "f2"], [["f1", "f2"]])


def test_the_sampler_is_deterministic_and_starts_at_x0():
    m = model({"f1": ["1", "0", "0", "0"], "f2": ["0", "1", "0", "x1"]}, x0=[1, 2, 3, 4])
    first, second = sample_points(m), sample_points(m)
    assert len(first) == SAMPLES
    assert all(np.array_equal(p, q) and s == r for (p, s, _), (q, r, _) in zip(first, second))
    assert np.array_equal(first[0][0], [1, 2, 3, 4]) and first[0][1] == m.simulation.t0
    times = np.array([time for _, time, _ in first])
    assert np.all((m.simulation.t0 <= times) & (times <= m.simulation.t_final))
