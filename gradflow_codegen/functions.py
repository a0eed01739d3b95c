"""Build stage: Derivation -> CasADi functions (SX, one common-subexpression pass each).

Every function takes the state ``x`` (n), the time ``t`` and the parameter vector ``p``
(model order) as run-time inputs; gamma and eps are inputs too, never baked-in constants.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from .derive import EPSILON, GAMMA, PHASE, Derivation
from .translate import TranslationError, matrix_to_casadi

#: The functions every generated package has, in the order they are emitted.
FUNCTION_NAMES = (
    "vector_fields", "brackets", "F", "potential", "gradient", "sampling", "coefficients",
    "control", "control_law", "feedforward", "field_action", "step_pi", "step_gradient",
)

#: The functions the sampled controller calls: they go into its own C file, the others into
#: the simulation library's.
CONTROLLER_FUNCTIONS = ("sampling", "feedforward")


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


@dataclass(frozen=True)
class _Inputs:
    """The run-time inputs of the functions, as CasADi symbols."""

    x: ca.SX
    t: ca.SX
    p: ca.SX
    gamma: ca.SX
    eps: ca.SX
    tau: ca.SX
    a: ca.SX
    u: ca.SX

    @classmethod
    def of(cls, derivation: Derivation) -> "_Inputs":
        model = derivation.model
        return cls(ca.SX.sym("x", model.n), ca.SX.sym("t"),
                   ca.SX.sym("p", len(model.parameters)), ca.SX.sym("gamma"),
                   ca.SX.sym("eps"), ca.SX.sym("tau"), ca.SX.sym("a", model.n),
                   ca.SX.sym("u", model.m))

    def symbols(self, derivation: Derivation) -> dict:
        """The sympy symbols of the derivation -> these CasADi symbols."""
        symbols = {derivation.t: self.t, GAMMA: self.gamma, EPSILON: self.eps,
                   PHASE: self.tau}
        symbols.update({symbol: self.x[i] for i, symbol in enumerate(derivation.x)})
        symbols.update({symbol: self.p[i] for i, symbol in enumerate(derivation.p)})
        symbols.update({symbol: self.a[i] for i, symbol in enumerate(derivation.a)})
        return symbols


def _expressions(derivation: Derivation, inputs: _Inputs) -> dict[str, ca.SX]:
    """The derivation's matrices in CasADi, translated once with one shared memo."""
    model = derivation.model
    symbols, memo = inputs.symbols(derivation), {}

    def translate(matrix, field: str):
        try:
            return matrix_to_casadi(matrix, symbols, memo)
        except TranslationError as error:
            raise error.located(file=model.file, field=field) from None

    e = {"fields": translate(derivation.fields, "vector_fields"),
         "brackets": translate(derivation.brackets, "basis.brackets")
         if derivation.basis.brackets else ca.SX(model.n, 0),
         "F": translate(derivation.F, "basis"),
         "potential": translate(derivation.potential_matrix(), "potential"),
         "gradient": translate(derivation.gradient, "potential"),
         "law": translate(derivation.control_law, "controller"),
         "feedforward": translate(derivation.feedforward, "controller.feedforward")}
    e["coefficients"] = translate(derivation.coefficients, "potential") \
        if derivation.coefficients is not None \
        else ca.solve(e["F"], -inputs.gamma * e["gradient"])
    # The classical feedback: a = a(x, t), the dithers on absolute time.
    e["control"] = ca.substitute(ca.substitute(e["law"], inputs.a, e["coefficients"]),
                                 inputs.tau, inputs.t)
    e["action"] = ca.mtimes(e["fields"], inputs.u)
    e["flow"] = -inputs.gamma * e["gradient"]
    return e


def build_functions(derivation: Derivation, *, cse: bool = True) -> Functions:
    """All CasADi functions of a derivation (``cse=False`` only to measure what CSE buys)."""
    model = derivation.model
    i = _Inputs.of(derivation)
    x, t, p, gamma, eps, tau, a, u = i.x, i.t, i.p, i.gamma, i.eps, i.tau, i.a, i.u
    e = _expressions(derivation, i)
    step_pi, step_gradient = _rk4_steps(x, t, p, u, gamma, e["action"], e["flow"])
    input_names = {id(x): "x", id(t): "t", id(p): "p", id(gamma): "gamma", id(eps): "eps",
                   id(tau): "tau", id(a): "a", id(u): "u"}
    input_names.update(zip(map(id, step_pi[0]), ("x", "t", "h", "p", "u1", "u2", "u4")))

    def function(name, inputs, outputs):
        # A CasADi failure here (e.g. a free variable) is a bug of the translation, not of
        # the model: it propagates as an internal error.
        return ca.Function(f"{model.name}_{name}", inputs, outputs,
                           [input_names[id(v)] for v in inputs],
                           [f"o{k}" for k in range(len(outputs))], {"cse": cse})

    by_name = {
        "vector_fields": function("vector_fields", [x, t, p], [e["fields"]]),
        "brackets": function("brackets", [x, t, p], [e["brackets"]]),
        "F": function("F", [x, t, p], [e["F"]]),
        "potential": function("potential", [x, t, p], [e["potential"]]),
        "gradient": function("gradient", [x, t, p], [e["gradient"]]),
        "sampling": function("sampling", [x, t, p], [e["F"], e["gradient"]]),
        "coefficients": function("coefficients", [x, t, p, gamma], [e["coefficients"]]),
        "control": function("control", [x, t, p, gamma, eps], [e["control"]]),
        "control_law": function("control_law", [a, t, tau, p, eps], [e["law"]]),
        "feedforward": function("feedforward", [t, p], [e["feedforward"]]),
        "field_action": function("field_action", [x, t, p, u], [e["action"]]),
        "step_pi": function("step_pi", *step_pi),
        "step_gradient": function("step_gradient", *step_gradient),
    }
    return Functions(prefix=model.name, by_name=by_name)
