"""Derive stage: Model -> Derivation, exact in sympy (paper section 3; docs/method.md).

Brackets in the paper's convention, grad_x P, F in basis order, and the coefficients
a = -gamma F^{-1} grad_x P (eq. (5)) with the controls u^eps (eqs. (4), (6)). F^{-1} is
formed symbolically only while it stays small (n <= 4 and few operations); otherwise the
derivation keeps F and the generated code solves F a = -gamma grad P at evaluation time.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy

from ..budget import stage
from ..frontend.model import Model
from ..runtime.constants import SECOND_WAVEFORMS, default_substeps
from .basis import Basis, resolve_basis

#: Largest n for which a symbolic inverse (and determinant) is attempted.
MAX_SYMBOLIC_INVERSE_N = 4
#: Largest operation count of a symbolic inverse (or determinant) that is kept.
MAX_SYMBOLIC_OPS = 400
MAX_SYMBOLIC_DET_N = 6
#: Largest potential (in expression-tree nodes) whose gradient is formed in sympy.
MAX_SYMBOLIC_GRADIENT_NODES = 1000

GAMMA = sympy.Symbol("_gamma", positive=True)
EPSILON = sympy.Symbol("_epsilon", positive=True)
#: The dithers' clock: time since the sampling instant (pi_eps) or absolute time (classical).
PHASE = sympy.Symbol("_tau", real=True)


@dataclass(frozen=True)
class Derivation:
    """Everything the later stages need, as exact sympy matrices."""

    model: Model
    basis: Basis
    x: sympy.Matrix                       # (n, 1) state symbols
    t: sympy.Symbol
    p: sympy.Matrix                       # (number of parameters, 1)
    fields: sympy.Matrix                  # (n, m), column k is f_k
    brackets: sympy.Matrix                # (n, number of bracket entries) in basis order
    F: sympy.Matrix                       # (n, n)
    gradient: sympy.Matrix | None         # (n, 1) symbolically, when P is small (report)
    determinant: sympy.Expr | None        # simplified det F, when small enough
    F_inverse: sympy.Matrix | None        # simplified F^-1, when small enough
    coefficients: sympy.Matrix | None     # a = -gamma F^-1 grad P, when both are kept
    a: sympy.Matrix                       # (n, 1) symbols standing for a in the control law
    control_law: sympy.Matrix             # (m, 1) u^eps(a, t) in the symbols ``a`` and PHASE
    feedforward: sympy.Matrix             # (m, 1)

    def potential_matrix(self) -> sympy.Matrix:
        """P as a 1 x 1 matrix (the shape the build stage translates)."""
        return sympy.Matrix([[self.model.objective.potential]])

    @property
    def fully_actuated(self) -> bool:
        return not self.basis.brackets

    @property
    def substeps(self) -> int:
        """RK4 steps per interval: the model's, else enough for the fastest dither tone."""
        degrees = [entry.degree for entry in self.basis.brackets]
        return self.model.simulation.substeps or default_substeps(degrees, self.basis.kappa)

    def controls(self) -> sympy.Matrix | None:
        """The classical feedback u^eps(a(x, t), t) (dithers on absolute time), when a is
        kept symbolically."""
        if self.coefficients is None:
            return None
        return self.control_law.subs({**dict(zip(self.a, self.coefficients)), PHASE: self.t})


def derive(model: Model) -> Derivation:
    """The exact derivation of a model's controller."""
    x = sympy.Matrix(model.state_symbols)
    t = model.time_symbol
    p = sympy.Matrix(model.parameter_symbols) if model.plant.parameters else sympy.zeros(0, 1)
    fields = sympy.Matrix.hstack(*[sympy.Matrix(column) for column in model.plant.vector_fields])
    with stage("the basis (brackets and the rank condition)"):
        basis, brackets = resolve_basis(model, fields, x)
    F = sympy.Matrix.hstack(*[fields[:, i] for i in basis.fields], brackets)
    with stage("the symbolic gradient"):
        gradient = symbolic_gradient(model.objective.potential, x)
    with stage("det F and F^-1"):
        determinant = _small_determinant(F)
        F_inverse = _small_inverse(F, determinant)
    coefficients = None if F_inverse is None or gradient is None \
        else -GAMMA * F_inverse * gradient
    a = sympy.Matrix(sympy.symbols(f"_a0:{model.n}", real=True))
    return Derivation(
        model=model, basis=basis, x=x, t=t, p=p, fields=fields, brackets=brackets, F=F,
        gradient=gradient, determinant=determinant, F_inverse=F_inverse,
        coefficients=coefficients, a=a, control_law=control_law(model, basis, a),
        feedforward=sympy.Matrix(model.controller.feedforward))


def control_law(model: Model, basis: Basis, a: sympy.Matrix) -> sympy.Matrix:
    """u^eps_k(a, t) of eq. (4) with the dithers (6), plus the feedforward (a function of t).

    ``a`` holds one entry per column of F, in F's order (S1 then S2). With brackets of
    degree 2 only the dithers run on the model's time t, as in the paper (absolute-time
    phase); with brackets of degree 3 or 4 all of them run on the clock :data:`PHASE`: the
    time since the sampling instant t_j in a pi_eps-solution (the frequency screen's
    averaging holds for the family started together at phase 0), absolute time in the
    classical feedback (docs/method.md, the nominal clock).

    This expression is the law's formula for the report and the tests' independent
    reference; the numbers every package computes come from its C law (``freeze`` and
    ``dithers`` in runtime/c/gradflow_law.c), which tests/test_limits.py holds to it at
    degrees 2, 3 and 4.
    """
    u = [sympy.Integer(0)] * model.m
    for position, field in enumerate(basis.fields):
        u[field] += a[position]
    offset = len(basis.fields)
    for position, (entry, kappa) in enumerate(zip(basis.brackets, basis.kappa)):
        coefficient = a[offset + position]
        first, second, sign = entry.inputs()
        clock = model.time_symbol if basis.degree == 2 else PHASE
        phase = 2 * sympy.pi * kappa * clock / EPSILON
        degree = entry.degree
        second_wave = waveform(SECOND_WAVEFORMS[degree], phase)
        if degree == 2:
            amplitude = sympy.sqrt(sympy.Abs(coefficient)) / sympy.sqrt(EPSILON) \
                * 2 * sympy.sqrt(sympy.pi * kappa)
            u[first] += amplitude * sympy.sign(coefficient) * sympy.cos(phase)
            u[second] += amplitude * second_wave
            continue
        if degree == 3:  # c = (32 pi^2 k^2 |a|)^(1/3), amplitudes c eps^(-2/3)
            amplitude = sympy.cbrt(32 * sympy.pi**2 * kappa**2 * sympy.Abs(coefficient)) \
                / EPSILON ** sympy.Rational(2, 3)
        else:  # degree 4: c = (384 pi^3 k^3 |a|)^(1/4), amplitudes c eps^(-3/4)
            amplitude = (384 * sympy.pi**3 * kappa**3 * sympy.Abs(coefficient)) \
                ** sympy.Rational(1, 4) / EPSILON ** sympy.Rational(3, 4)
        u[first] += amplitude * sympy.cos(phase)
        u[second] += -sympy.sign(sign * coefficient) * amplitude * second_wave
    return sympy.Matrix(u) + sympy.Matrix(model.controller.feedforward)


def waveform(shape: tuple, phase: sympy.Expr) -> sympy.Expr:
    """A dither waveform of :data:`~gradflow_codegen.runtime.constants.SECOND_WAVEFORMS`."""
    kind, harmonics = shape
    function = sympy.sin if kind == "sin" else sympy.cos
    return sum((c * function(h * phase) for h, c in harmonics), sympy.Integer(0))


def symbolic_gradient(potential: sympy.Expr, x: sympy.Matrix) -> sympy.Matrix | None:
    """grad_x P in sympy for the report, when P has at most :data:`MAX_SYMBOLIC_GRADIENT_NODES`
    nodes. The generated functions never use it: they differentiate P algorithmically
    (:mod:`.functions`), which stays linear in P's size."""
    if _larger_than(potential, MAX_SYMBOLIC_GRADIENT_NODES):
        return None
    return sympy.Matrix([sympy.diff(potential, xi) for xi in x])


def _larger_than(expr: sympy.Expr, nodes: int) -> bool:
    for count, _ in enumerate(sympy.preorder_traversal(expr)):
        if count >= nodes:
            return True
    return False


def _small_determinant(F: sympy.Matrix) -> sympy.Expr | None:
    if F.shape[0] > MAX_SYMBOLIC_DET_N or sympy.count_ops(F) > 4 * MAX_SYMBOLIC_OPS:
        return None
    determinant = F.det(method="berkowitz")
    if sympy.count_ops(determinant) > 4 * MAX_SYMBOLIC_OPS:
        return None
    simplified = sympy.simplify(determinant)
    return simplified if sympy.count_ops(simplified) <= MAX_SYMBOLIC_OPS else determinant


def _small_inverse(F: sympy.Matrix, determinant: sympy.Expr | None) -> sympy.Matrix | None:
    if determinant is None or F.shape[0] > MAX_SYMBOLIC_INVERSE_N or determinant == 0:
        return None
    inverse = (F.adjugate() / determinant).applyfunc(sympy.simplify)
    if sympy.count_ops(inverse) > MAX_SYMBOLIC_OPS or inverse.has(sympy.zoo, sympy.nan):
        return None
    return inverse
