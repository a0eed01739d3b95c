"""Build stage: Derivation -> CasADi functions (SX, one common-subexpression pass each).

Every function takes the state ``x`` (n), the time ``t`` and the parameter vector ``p``
(model order) as run-time inputs; gamma and eps are inputs too, never baked-in constants.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from .derive import EPSILON, GAMMA, Derivation
from .errors import ModelError
from .translate import TranslationError, matrix_to_casadi

#: The functions every generated package has, in the order they are emitted.
FUNCTION_NAMES = (
    "vector_fields", "brackets", "F", "potential", "gradient", "sampling", "coefficients",
    "control", "control_law", "feedforward", "field_action",
    "rhs_pi", "rhs_classical", "rhs_gradient", "step_pi", "step_gradient",
)


@dataclass(frozen=True)
class Functions:
    """The CasADi functions of one model, by their short names (see :data:`FUNCTION_NAMES`)."""

    prefix: str
    by_name: dict[str, ca.Function]

    def __getitem__(self, name: str) -> ca.Function:
        return self.by_name[name]


def _rk4_steps(x, t, p, u, gamma, action, gradient_flow):
    """One whole RK4 step as straight-line code, for the compiled loop's two modes whose
    stages need no linear solve: pi_eps (the controls u1, u2, u4 at t, t + h/2 and t + h are
    inputs: a is frozen) and the gradient flow. (inputs, outputs) of each."""
    h = ca.SX.sym("h")
    u1, u2, u4 = (ca.SX.sym(name, u.shape[0]) for name in ("u1", "u2", "u4"))
    act = ca.Function("act", [x, t, p, u], [action])
    flow = ca.Function("flow", [x, t, p, gamma], [gradient_flow])

    def rk4(rate):
        k1 = rate(x, t, 0)
        k2 = rate(x + h / 2 * k1, t + h / 2, 1)
        k3 = rate(x + h / 2 * k2, t + h / 2, 1)
        k4 = rate(x + h * k3, t + h, 2)
        return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)

    controls = (u1, u2, u4)
    pi = rk4(lambda state, time, k: act(state, time, p, controls[k]))
    gradient = rk4(lambda state, time, _: flow(state, time, p, gamma))
    return ([x, t, h, p, u1, u2, u4], [pi]), ([x, t, h, p, gamma], [gradient])


def build_functions(derivation: Derivation, *, cse: bool = True) -> Functions:
    """All CasADi functions of a derivation (``cse=False`` only to measure what CSE buys)."""
    model = derivation.model
    n, m, nb = model.n, model.m, len(derivation.basis.brackets)
    x = ca.SX.sym("x", n)
    t = ca.SX.sym("t")
    p = ca.SX.sym("p", len(model.parameters))
    gamma = ca.SX.sym("gamma")
    eps = ca.SX.sym("eps")
    a = ca.SX.sym("a", n)
    u = ca.SX.sym("u", m)

    symbols = {derivation.t: t, GAMMA: gamma, EPSILON: eps}
    symbols.update({symbol: x[i] for i, symbol in enumerate(derivation.x)})
    symbols.update({symbol: p[i] for i, symbol in enumerate(derivation.p)})
    symbols.update({symbol: a[i] for i, symbol in enumerate(derivation.a)})
    memo: dict = {}

    def translate(matrix, field: str):
        try:
            return matrix_to_casadi(matrix, symbols, memo)
        except TranslationError as error:
            raise error.located(file=model.file, field=field) from None

    fields = translate(derivation.fields, "vector_fields")
    brackets = translate(derivation.brackets, "basis.brackets") if nb else ca.SX(n, 0)
    F = translate(derivation.F, "basis")
    potential = translate(derivation.potential_matrix(), "potential")
    gradient = translate(derivation.gradient, "potential")
    if derivation.coefficients is not None:
        coefficients = translate(derivation.coefficients, "potential")
    else:
        coefficients = ca.solve(F, -gamma * gradient)
    law = translate(derivation.control_law, "controller")
    feedforward = translate(derivation.feedforward, "controller.feedforward")
    control = ca.substitute(law, a, coefficients)
    action = ca.mtimes(fields, u)
    xdot_pi = ca.mtimes(fields, law)
    xdot_classical = ca.mtimes(fields, control)

    step_pi, step_gradient = _rk4_steps(x, t, p, u, gamma, action, -gamma * gradient)
    input_names = {id(x): "x", id(t): "t", id(p): "p", id(gamma): "gamma", id(eps): "eps",
                   id(a): "a", id(u): "u"}
    input_names.update(zip(map(id, step_pi[0]), ("x", "t", "h", "p", "u1", "u2", "u4")))

    def function(name, inputs, outputs):
        try:
            return ca.Function(f"{model.name}_{name}", inputs, outputs,
                               [input_names[id(v)] for v in inputs],
                               [f"o{k}" for k in range(len(outputs))], {"cse": cse})
        except RuntimeError as error:  # CasADi refuses, e.g., free variables
            raise ModelError(f"CasADi could not build {name}: {error}",
                             file=model.file) from None
    by_name = {
        "vector_fields": function("vector_fields", [x, t, p], [fields]),
        "brackets": function("brackets", [x, t, p], [brackets]),
        "F": function("F", [x, t, p], [F]),
        "potential": function("potential", [x, t, p], [potential]),
        "gradient": function("gradient", [x, t, p], [gradient]),
        "sampling": function("sampling", [x, t, p], [F, gradient]),
        "coefficients": function("coefficients", [x, t, p, gamma], [coefficients]),
        "control": function("control", [x, t, p, gamma, eps], [control]),
        "control_law": function("control_law", [a, t, p, eps], [law]),
        "feedforward": function("feedforward", [t, p], [feedforward]),
        "field_action": function("field_action", [x, t, p, u], [action]),
        "rhs_pi": function("rhs_pi", [x, t, p, a, eps], [xdot_pi]),
        "rhs_classical": function("rhs_classical", [x, t, p, gamma, eps], [xdot_classical]),
        "rhs_gradient": function("rhs_gradient", [x, t, p, gamma], [-gamma * gradient]),
        "step_pi": function("step_pi", *step_pi),
        "step_gradient": function("step_gradient", *step_gradient),
    }
    return Functions(prefix=model.name, by_name=by_name)
