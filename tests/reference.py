"""An independent closed loop from the sympy derivation (lambdify + scipy), for the tests."""

from __future__ import annotations

import numpy as np
import sympy
from scipy.integrate import solve_ivp

from gradflow_codegen.derivation.derive import EPSILON, PHASE


class Reference:
    """Numeric f(x, t), F, grad P and u^eps(a, t) straight from a Derivation."""

    def __init__(self, derivation):
        d = derivation
        args = [list(d.x), d.t, list(d.p)]
        self.n, self.m = d.model.n, d.model.m
        self.params = np.array([value for _, value in d.model.plant.parameters])
        self._fields = sympy.lambdify(args, d.fields, modules="numpy", dummify=True)
        self._F = sympy.lambdify(args, d.F, modules="numpy", dummify=True)
        # sympy's own derivative (the package differentiates P algorithmically instead)
        gradient = sympy.Matrix([sympy.diff(d.model.objective.potential, xi) for xi in d.x])
        self._gradient = sympy.lambdify(args, gradient, modules="numpy", dummify=True)
        self._potential = sympy.lambdify(args, d.model.objective.potential, modules="numpy",
                                         dummify=True)
        self._law = sympy.lambdify([list(d.a), d.t, PHASE, list(d.p), EPSILON], d.control_law,
                                   modules="numpy", dummify=True)
        self._brackets = sympy.lambdify(args, d.brackets, modules="numpy", dummify=True)

    def fields(self, x, t, p=None):
        p = self.params if p is None else p
        return np.broadcast_to(np.asarray(self._fields(x, t, p), dtype=float), (self.n, self.m))

    def F(self, x, t, p=None):
        p = self.params if p is None else p
        return np.broadcast_to(np.asarray(self._F(x, t, p), dtype=float), (self.n, self.n))

    def brackets(self, x, t, p=None):
        p = self.params if p is None else p
        value = np.asarray(self._brackets(x, t, p), dtype=float)
        return value.reshape(self.n, -1)

    def gradient(self, x, t, p=None):
        p = self.params if p is None else p
        return np.asarray(self._gradient(x, t, p), dtype=float).reshape(self.n)

    def potential(self, x, t, p=None):
        return float(self._potential(x, t, self.params if p is None else p))

    def coefficients(self, x, t, gamma, p=None):
        return np.linalg.solve(self.F(x, t, p), -gamma * self.gradient(x, t, p))

    def law(self, a, t, epsilon, p=None):
        """u^eps(a, t) of the paper: the dithers in absolute time (cos(2 pi kappa t / eps))."""
        p = self.params if p is None else p
        return np.asarray(self._law(a, t, t, p, epsilon), dtype=float).reshape(self.m)

    def sampled_law(self, a, t, t_sample, epsilon, p=None):
        """u^eps(a, t) with a frozen at t_sample, as derived: the clock PHASE is t - t_sample
        (it drives the dithers at degrees 3 and 4; degree 2 runs on t)."""
        p = self.params if p is None else p
        return np.asarray(self._law(a, t, t - t_sample, p, epsilon), dtype=float).reshape(self.m)

    def pi_samples(self, x0, t0, intervals, epsilon, gamma, rtol=1e-10, atol=1e-12):
        """x(t_j) of the pi_eps-solution, integrated by DOP853 interval by interval."""
        x = np.asarray(x0, dtype=float)
        samples = [x]
        for j in range(intervals):
            tj = t0 + j * epsilon
            a = self.coefficients(x, tj, gamma)
            solution = solve_ivp(lambda t, y: self.fields(y, t) @ self.law(a, t, epsilon),
                                 (tj, tj + epsilon), x, method="DOP853", rtol=rtol, atol=atol)
            x = solution.y[:, -1]
            samples.append(x)
        return np.array(samples)

    def classical(self, x0, t0, t_final, epsilon, gamma, rtol=1e-12, atol=1e-13):
        def rhs(t, y):
            return self.fields(y, t) @ self.law(self.coefficients(y, t, gamma), t, epsilon)
        return solve_ivp(rhs, (t0, t_final), x0, method="DOP853", rtol=rtol, atol=atol).y[:, -1]

    def gradient_flow(self, x0, t0, t_final, gamma, rtol=1e-12, atol=1e-13):
        return solve_ivp(lambda t, y: -gamma * self.gradient(y, t), (t0, t_final), x0,
                         method="DOP853", rtol=rtol, atol=atol).y[:, -1]
