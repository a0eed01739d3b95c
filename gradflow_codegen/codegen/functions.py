"""Build stage: Derivation -> CasADi functions (SX, one common-subexpression pass each).

Every function takes the state ``x`` (n), the time ``t`` and the parameter vector ``p``
(model order) as run-time inputs; gamma and eps are inputs too, never baked-in constants.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import sympy

from ..derivation.derive import EPSILON, GAMMA, PHASE, Derivation
from ..frontend.obstacles import signed_distances
from ..translate import TranslationError, matrix_to_casadi

#: The functions every generated package has, in the order they are emitted.
FUNCTION_NAMES = (
    "vector_fields", "brackets", "F", "potential", "gradient", "sampling", "feedforward", "target", "actuator_map", "safety", "field_action", "step_pi",
    "step_gradient", "log_potential", "predict_step",
)

#: The functions the sampled controller calls: they go into its own C file, the others into
#: the simulation library's. Adaptive sampling predicts with ``predict_step`` (``step_pi``
#: under the controller's own name) and ``log_potential``.
CONTROLLER_FUNCTIONS = ("sampling", "feedforward", "target", "actuator_map", "safety",
                        "log_potential", "predict_step")
#: The functions the package's Python side calls (from the library, or serialized where
#: there is no compiler): the model's own functions. The control law is C's (the loop
#: library's ``control_law``): its amplitudes and waveforms exist once.
PYTHON_FUNCTIONS = ("vector_fields", "brackets", "F", "potential", "gradient", "target",
                    "actuator_map")
#: The functions of the simulation library's own C file (<name>_casadi.c): what Python binds
#: by name and what the loop steps with. The controller's file keeps its own copies of
#: target and actuator_map, internal to it.
LIBRARY_FUNCTIONS = PYTHON_FUNCTIONS + ("field_action", "step_pi", "step_gradient")


@dataclass(frozen=True)
class Functions:
    """The CasADi functions of one model, by their short names (see :data:`FUNCTION_NAMES`)."""

    prefix: str
    by_name: dict[str, ca.Function]

    def __getitem__(self, name: str) -> ca.Function:
        return self.by_name[name]


def _rk4(x, t, h, rate):
    """One classical RK4 step of xdot = rate(x, t, stage) (stage 0, 1, 1, 2: t, t + h/2 twice,
    t + h)."""
    k1 = rate(x, t, 0)
    k2 = rate(x + h / 2 * k1, t + h / 2, 1)
    k3 = rate(x + h / 2 * k2, t + h / 2, 1)
    k4 = rate(x + h * k3, t + h, 2)
    return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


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
                   ca.SX.sym("p", len(model.plant.parameters)), ca.SX.sym("gamma"),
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
    actuators = model.robot.actuators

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
         "feedforward": translate(derivation.feedforward, "controller.feedforward"),
         "target": translate(sympy.Matrix(model.objective.target), "target")
         if model.objective.target else ca.SX(model.n, 1) + float("nan"),
         "actuators": translate(sympy.Matrix(len(actuators), model.m, [
             c for actuator in actuators for c in actuator.coefficients]), "actuators")
         if actuators else ca.SX(0, model.m)}
    # grad P by reverse-mode algorithmic differentiation: its size and cost are a small
    # multiple of P's, where sympy's derivative of a product of N obstacle functions has N
    # products of N - 1 factors. Exact either way (no finite differences).
    e["gradient"] = ca.densify(ca.gradient(e["potential"], inputs.x))
    e["action"] = ca.mtimes(e["fields"], inputs.u)
    e["log_potential"] = _log_potential(model, e, translate)
    if model.objective.flow == "normalized":
        e["descent"] = _normalized_descent(model, inputs, e, translate)
    e["x"] = inputs.x
    e["safety"] = _safety(model, derivation, e, translate)
    return e


def _safety(model, derivation: Derivation, e: dict, translate) -> list[ca.SX]:
    """What safe sampling needs at (x, t): the signed distances to the obstacles (the
    workspace first, when there is one), their gradients in the position coordinates (the
    directions in which each distance grows), and the position rows of F and of the fields.
    Empty for a model without obstacles."""
    obstacles = model.objective.obstacles
    if obstacles is None:
        return [ca.SX(0, 1), ca.SX(0, 0), ca.SX(0, model.n), ca.SX(0, model.m)]
    x = e["x"]
    distances = translate(sympy.Matrix(signed_distances(obstacles, list(derivation.x))),
                          "obstacles")
    rows = list(obstacles.coordinates)
    normals = ca.densify(ca.jacobian(distances, x)[:, rows])
    return [distances, normals, e["F"][rows, :], e["fields"][rows, :]]


#: Added to |g| when normalizing: g / |g| stays finite (0) where the gradient vanishes.
_NORM_FLOOR = 1e-300


def _log_potential(model, e: dict, translate) -> ca.SX:
    """log P: the exponent itself where P is exp of it (a navigation function evaluated in
    log space stays finite for any number of obstacles), else log of P."""
    potential = model.objective.potential
    if potential.func is sympy.exp:
        return translate(sympy.Matrix([[potential.args[0]]]), "potential")
    return ca.log(e["potential"])


def _normalized_descent(model, inputs: _Inputs, e: dict, translate) -> ca.SX:
    """g of the normalized flow xdot = -gamma g: min(1, d / rho) grad log P / |grad log P|,
    d = |x - x*| (docs/method.md, obstacles). A navigation function evaluated in log space
    (P = exp(log P)) gives grad log P directly; any other P gives grad P, whose direction is
    the same wherever P > 0."""
    potential = model.objective.potential
    if potential.func is sympy.exp:
        g = ca.densify(ca.gradient(e["log_potential"], inputs.x))
    else:
        g = e["gradient"]
    distance = ca.norm_2(inputs.x - e["target"])
    return ca.fmin(1, distance / model.objective.rho) * g / (ca.norm_2(g) + _NORM_FLOOR)


def build_functions(derivation: Derivation, *, cse: bool = True) -> Functions:
    """All CasADi functions of a derivation (``cse=False`` only to measure what CSE buys).

    Parameters
    ----------
    derivation : Derivation
        What :func:`~gradflow_codegen.derivation.derive.derive` made of a model.
    cse : bool
        One common-subexpression pass per SX function (the default).

    Returns
    -------
    Functions
        The CasADi functions by short name (``fields``, ``F``, ``gradient``, ``control_law``,
        ``step_pi`` ...), ready for :func:`~gradflow_codegen.codegen.emit.emit_package`.

    Raises
    ------
    TranslationError
        An expression with no CasADi counterpart, naming its field.

    The functions of the model's expressions are SX (straight-line code, one common-
    subexpression pass each). Those that need grad P besides (``sampling``,
    ``step_gradient``) are MX compositions that call the ``gradient`` function, so that P's
    derivative appears once in the C code (one RK4 step of the gradient flow would
    otherwise inline it four times): the code's size stays linear in the size of P
    (benchmarks/obstacles.py). The coefficients a = -gamma F^-1 grad P are solved by the
    generated C controller (with its singularity test), not by CasADi.
    """
    model = derivation.model
    inputs = _Inputs.of(derivation)
    x, t, p, u = inputs.x, inputs.t, inputs.p, inputs.u
    expressions = _expressions(derivation, inputs)
    names = {"x": x, "t": t, "p": p, "gamma": inputs.gamma, "eps": inputs.eps,
             "tau": inputs.tau, "a": inputs.a, "u": u}

    def function(name, arguments: str, outputs, kind=ca.SX):
        # A CasADi failure here (e.g. a free variable) is a bug of the translation, not of
        # the model: it propagates as an internal error.
        symbols = [names[v] if kind is ca.SX else mx[v] for v in arguments.split()]
        options = {"cse": cse} if kind is ca.SX else {}
        return ca.Function(f"{model.name}_{name}", symbols, outputs, arguments.split(),
                           [f"o{k}" for k in range(len(outputs))], options)

    by_name = {
        "vector_fields": function("vector_fields", "x t p", [expressions["fields"]]),
        "brackets": function("brackets", "x t p", [expressions["brackets"]]),
        "F": function("F", "x t p", [expressions["F"]]),
        "potential": function("potential", "x t p", [expressions["potential"]]),
        "gradient": function("gradient", "x t p", [expressions["gradient"]]),
        "feedforward": function("feedforward", "t p", [expressions["feedforward"]]),
        "target": function("target", "t p", [expressions["target"]]),
        "actuator_map": function("actuator_map", "p", [expressions["actuators"]]),
        "safety": function("safety", "x t p", expressions["safety"]),
        "field_action": function("field_action", "x t p u", [expressions["action"]]),
        "log_potential": function("log_potential", "x t p", [expressions["log_potential"]]),
    }

    # pi_eps: the controls at t, t + h/2 and t + h are inputs (a is frozen); no P at all.
    h = ca.SX.sym("h")
    controls = [ca.SX.sym(name, model.m) for name in ("u1", "u2", "u4")]
    names.update(h=h, **dict(zip(("u1", "u2", "u4"), controls)))
    action = by_name["field_action"]
    step = _rk4(x, t, h, lambda state, time, stage: action(state, time, p, controls[stage]))
    by_name["step_pi"] = function("step_pi", "x t h p u1 u2 u4", [step])
    # the same step in the controller (its own name: the library's unit holds both)
    by_name["predict_step"] = function("predict_step", "x t h p u1 u2 u4", [step])

    mx = {name: ca.MX.sym(name, *symbol.shape) for name, symbol in names.items()}
    # the reference flow xdot = -gamma g: g = grad P, or the normalized flow's direction
    descent = by_name["gradient"] if "descent" not in expressions else \
        function("descent", "x t p", [expressions["descent"]])
    by_name["sampling"] = function("sampling", "x t p", [
        by_name["F"](mx["x"], mx["t"], mx["p"]), descent(mx["x"], mx["t"], mx["p"])], ca.MX)
    by_name["step_gradient"] = function("step_gradient", "x t h p gamma", [_rk4(
        mx["x"], mx["t"], mx["h"],
        lambda state, time, _: -mx["gamma"] * descent(state, time, mx["p"]))], ca.MX)
    return Functions(prefix=model.name, by_name={name: by_name[name]
                                                 for name in FUNCTION_NAMES})
