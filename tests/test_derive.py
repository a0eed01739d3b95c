"""The exact derivation against finite differences, CasADi AD and the paper's closed forms."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
import sympy

from gradflow_codegen.derivation.derive import GAMMA
from gradflow_codegen.translate import matrix_to_casadi

from .conftest import MODEL_IDS, MODELS, ROOT, assert_close, relative_error

POINTS = 200
#: Points for a degree-4 basis: its finite differences nest three deep, (4 n)^3 field
#: evaluations per bracket and point (a minute per model at 200 points; the random points
#: cover the horizon and the states around x0 at 25 as at 200).
DEGREE_4_POINTS = 25


def numeric(derivation, matrix):
    args = [list(derivation.x), derivation.t, list(derivation.p), GAMMA]
    function = sympy.lambdify(args, matrix, modules="numpy", dummify=True)
    shape = matrix.shape
    return lambda x, t, p, gamma=1.0: np.broadcast_to(
        np.asarray(function(x, t, p, gamma), dtype=float), shape)


def generated_gradient(derivation):
    """The generated functions' grad P (algorithmic differentiation), as x, t, p -> (n,)."""
    from gradflow_codegen.codegen.functions import build_functions

    function = build_functions(derivation)["gradient"]
    return lambda x, t, p: np.asarray(function(x, t, p), dtype=float).reshape(-1)


def central_jacobian(function, x, step=1e-4):
    """d function / dx by the fourth-order central difference, step scaled to |x|:
    (-f(x + 2h) + 8 f(x + h) - 8 f(x - h) + f(x - 2h)) / 12h."""
    columns = []
    for i in range(len(x)):
        h = step * max(1.0, abs(x[i]))

        def at(offset):
            shifted = x.copy()
            shifted[i] += offset
            return np.asarray(function(shifted), dtype=float)

        columns.append((-at(2 * h) + 8 * at(h) - 8 * at(-h) + at(-2 * h)) / (12 * h))
    return np.stack(columns, axis=-1)


def fd_bracket(entry, fields):
    """The bracket entry's field y -> [f, g](y) by central differences (nested for a
    degree-3 entry), from the numeric fields y -> (n, m)."""
    if isinstance(entry, int):
        return lambda y: fields(y)[:, entry]
    f, g = fd_bracket(entry[0], fields), fd_bracket(entry[1], fields)
    step = 1e-4 if all(isinstance(e, int) for e in entry) else 1e-3

    def bracket(y):
        return central_jacobian(g, y, step) @ f(y) - central_jacobian(f, y, step) @ g(y)

    return bracket


def sample(model, rng, count=POINTS):
    """Random (x, t, params) around x0 over the horizon, more than ``count`` of them so that
    points outside the domain of P (inside an obstacle, say) can be skipped."""
    params = np.array([value for _, value in model.plant.parameters])
    for _ in range(10 * count):
        x = np.asarray(model.simulation.x0) + rng.standard_normal(model.n)
        t = rng.uniform(model.simulation.t0, model.simulation.t_final)
        yield x, t, params


def _distinct_plants(paths):
    """The model files whose states, fields, parameter names, basis and potential no earlier
    file repeats (truck_trailer is car_trailer_park's plant and objective with MuJoCo's robot:
    its derivation is the same, checked once)."""
    import yaml

    seen, kept = set(), []
    for path in paths:
        data = yaml.safe_load(path.read_text())
        key = repr([data.get(field) for field in ("states", "vector_fields", "basis",
                                                  "potential", "time", "obstacles",
                                                  "definitions")]
                   + [sorted(data.get("parameters") or {})])  # their names: symbols here
        if key not in seen:
            seen.add(key)
            kept.append(path)
    return kept


DISTINCT = _distinct_plants(MODELS)


@pytest.mark.parametrize("path", DISTINCT, ids=[path.stem for path in DISTINCT])
def test_brackets_gradient_F_and_a_match_finite_differences(path, derived, rng):
    d = derived(path)
    model, basis = d.model, d.basis
    fields = numeric(d, d.fields)
    potential = numeric(d, d.potential_matrix())
    brackets, F = numeric(d, d.brackets), numeric(d, d.F)
    gradient = generated_gradient(d)  # what the package evaluates: CasADi's reverse mode
    symbolic_gradient = None if d.gradient is None else numeric(d, d.gradient)
    symbolic_a = None if d.coefficients is None else numeric(d, d.coefficients)
    checked = skipped = 0
    wanted = DEGREE_4_POINTS if basis.degree == 4 else POINTS
    for x, t, p in sample(model, rng):
        if checked == wanted:
            break
        with np.errstate(all="ignore"):
            if not np.all(np.isfinite(gradient(x, t, p))) or not np.isfinite(potential(x, t, p)):
                continue  # outside the domain of P
        f = fields(x, t, p)
        fd_brackets = [fd_bracket(entry.nested(), lambda y: fields(y, t, p))(x)
                       for entry in basis.brackets]
        fd_F = np.column_stack([f[:, i] for i in basis.fields] + fd_brackets)
        fd_gradient = central_jacobian(lambda y: potential(y, t, p)[0, 0], x)
        coarse = central_jacobian(lambda y: potential(y, t, p)[0, 0], x, step=2e-4)
        if (np.linalg.cond(fd_F) > 1e8 or not np.all(np.isfinite(fd_gradient))
                or relative_error(coarse, fd_gradient) > 1e-8):
            # near the singular set of F, or where P is so rough (next to an obstacle's
            # boundary) that the differences at h and 2h disagree: no reference there
            skipped += 1
            continue
        if basis.brackets:  # degree 3 nests one difference in another: 1e-5 there
            assert_close(brackets(x, t, p), np.column_stack(fd_brackets),
                         1e-6 if basis.degree == 2 else 1e-5, "brackets")
        assert_close(F(x, t, p), fd_F, 1e-6 if basis.degree <= 2 else 1e-5, "F")
        assert_close(gradient(x, t, p).reshape(-1), fd_gradient, 1e-6, "grad P")
        if symbolic_gradient is not None:
            assert_close(symbolic_gradient(x, t, p).reshape(-1), fd_gradient, 1e-6,
                         "sympy's grad P")
        gamma = 0.7
        exact_a = np.linalg.solve(F(x, t, p), -gamma * gradient(x, t, p).reshape(-1))
        fd_a = np.linalg.solve(fd_F, -gamma * fd_gradient)
        tolerance = 1e-6 if basis.degree <= 2 else 1e-5
        assert_close(exact_a, fd_a, tolerance, "a")
        if symbolic_a is not None:
            assert_close(symbolic_a(x, t, p, gamma).reshape(-1), fd_a, tolerance, "symbolic a")
        checked += 1
    assert checked == wanted, f"only {checked} of {wanted} points were usable"
    assert skipped <= wanted / 4, f"{skipped} points had no converged finite difference"


@pytest.mark.parametrize("path", MODELS, ids=MODEL_IDS)
def test_brackets_match_casadi_automatic_differentiation(path, derived, rng):
    d = derived(path)
    x, t, p = ca.SX.sym("x", d.model.n), ca.SX.sym("t"), ca.SX.sym("p", d.p.shape[0])
    symbols = {s: x[i] for i, s in enumerate(d.x)}
    symbols.update({s: p[i] for i, s in enumerate(d.p)})
    symbols[d.t] = t
    fields = matrix_to_casadi(d.fields, symbols)

    def field(entry):  # a control index, a pair [a, b] or a triple [i, [a, b]], by AD
        if isinstance(entry, int):
            return fields[:, entry]
        f, g = field(entry[0]), field(entry[1])
        return ca.mtimes(ca.jacobian(g, x), f) - ca.mtimes(ca.jacobian(f, x), g)

    columns = [field(entry.nested()) for entry in d.basis.brackets]
    if not columns:
        pytest.skip("fully actuated: no brackets")
    ad = ca.Function("ad", [x, t, p], [ca.horzcat(*columns)])
    exact = numeric(d, d.brackets)
    for point, time, params in list(sample(d.model, rng, 50))[:50]:
        assert_close(np.array(ad(point, time, params)), exact(point, time, params), 1e-12,
                     "AD brackets")


def test_unicycle_matches_the_paper_closed_forms(derived):
    d = derived(ROOT / "models" / "unicycle_stabilize.yaml")
    x1, x2, x3 = d.x
    c, s = sympy.cos(x3), sympy.sin(x3)
    assert sympy.simplify(d.brackets - sympy.Matrix([s, -c, 0])) == sympy.zeros(3, 1)
    paper_inverse = sympy.Matrix([[c, s, 0], [0, 0, 1], [s, -c, 0]])   # eq. (F1_uni)
    assert sympy.simplify(d.F_inverse - paper_inverse) == sympy.zeros(3, 3)
    P1, P2, P3 = d.gradient
    paper_a = sympy.Matrix([-GAMMA * (P1 * c + P2 * s), -GAMMA * P3, -GAMMA * (P1 * s - P2 * c)])
    assert sympy.simplify(d.coefficients - paper_a) == sympy.zeros(3, 1)
    assert d.determinant == 1 or sympy.simplify(d.determinant**2 - 1) == 0
