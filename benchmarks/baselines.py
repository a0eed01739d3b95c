"""What a user would write instead of gradflow-codegen, for the unicycle pi_eps run.

All three integrate the same scheme as the generated code: t_j = t0 + j eps, a frozen at
(x(t_j), t_j), u^eps(a, t) of the paper's eq. (cont_uni), P = |x - x*|^2.
"""

from __future__ import annotations

import math

import numpy as np

TARGET = np.array([1.0, -1.0, math.pi])


def _numba_pieces():
    """The numba reference's pieces, inlined where they are called (one straight loop, as
    written by hand): the frozen law of an interval and one RK4 step of it, in place."""
    import numba

    @numba.njit(cache=False, inline="always")
    def rhs(x, t, a1, a2, amp_cos, amp_sin, eps, out):
        phase = 2.0 * math.pi * t / eps
        u1 = a1 + amp_cos * math.cos(phase)
        u2 = a2 + amp_sin * math.sin(phase)
        out[0] = u1 * math.cos(x[2])
        out[1] = u1 * math.sin(x[2])
        out[2] = u2

    @numba.njit(cache=False, inline="always")
    def law(x, gamma, eps, target):
        """a and the dither amplitudes frozen at the sampling instant."""
        g0, g1, g2 = 2 * (x[0] - target[0]), 2 * (x[1] - target[1]), 2 * (x[2] - target[2])
        c, s = math.cos(x[2]), math.sin(x[2])
        a1 = -gamma * (g0 * c + g1 * s)
        a2 = -gamma * g2
        a12 = -gamma * (g0 * s - g1 * c)
        amplitude = 2.0 * math.sqrt(math.pi * abs(a12) / eps)
        amp_cos = amplitude * (1.0 if a12 > 0 else (-1.0 if a12 < 0 else 0.0))
        return a1, a2, amp_cos, amplitude

    @numba.njit(cache=False, inline="always")
    def step(x, t, h, frozen, eps, k1, k2, k3, k4, stage):
        a1, a2, amp_cos, amplitude = frozen
        rhs(x, t, a1, a2, amp_cos, amplitude, eps, k1)
        for i in range(3):
            stage[i] = x[i] + 0.5 * h * k1[i]
        rhs(stage, t + 0.5 * h, a1, a2, amp_cos, amplitude, eps, k2)
        for i in range(3):
            stage[i] = x[i] + 0.5 * h * k2[i]
        rhs(stage, t + 0.5 * h, a1, a2, amp_cos, amplitude, eps, k3)
        for i in range(3):
            stage[i] = x[i] + h * k3[i]
        rhs(stage, t + h, a1, a2, amp_cos, amplitude, eps, k4)
        for i in range(3):
            x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])

    return law, step


def numba_pi_rk4():
    """A hand-written scalar numba RK4 of the pi_eps loop (states at every step returned)."""
    import numba

    law, step = _numba_pieces()

    @numba.njit(cache=False)
    def simulate(x0, t0, intervals, substeps, eps, gamma, target):
        h = eps / substeps
        rows = intervals * substeps + 1
        xs = np.empty((rows, 3))
        ts = np.empty(rows)
        x = x0.copy()
        k1, k2, k3, k4, stage = np.empty(3), np.empty(3), np.empty(3), np.empty(3), np.empty(3)
        row = 0
        for j in range(intervals):
            tj = t0 + j * eps
            frozen = law(x, gamma, eps, target)
            for s in range(substeps):
                t = tj + s * h
                ts[row] = t
                xs[row] = x
                row += 1
                step(x, t, h, frozen, eps, k1, k2, k3, k4, stage)
        ts[row] = t0 + intervals * eps
        xs[row] = x
        return ts, xs

    def run(x0, t0, t_final, eps, gamma, substeps):
        intervals = int(round((t_final - t0) / eps))
        return simulate(np.asarray(x0, dtype=np.float64), t0, intervals, substeps, eps,
                        gamma, TARGET)

    run(np.zeros(3), 0.0, 0.2, 0.1, 1.0, 4)  # compile outside the timings
    return run


def numba_pi_rk4_final():
    """The numba reference's loop keeping only the final state (a compiled function of
    (x0, t0, intervals, substeps, eps, gamma, target)): the batch baseline."""
    import numba

    law, step = _numba_pieces()

    @numba.njit(cache=False)
    def simulate(x0, t0, intervals, substeps, eps, gamma, target):
        h = eps / substeps
        x = x0.copy()
        k1, k2, k3, k4, stage = np.empty(3), np.empty(3), np.empty(3), np.empty(3), np.empty(3)
        for j in range(intervals):
            tj = t0 + j * eps
            frozen = law(x, gamma, eps, target)
            for s in range(substeps):
                step(x, tj + s * h, h, frozen, eps, k1, k2, k3, k4, stage)
        return x

    simulate(np.zeros(3), 0.0, 2, 4, 0.1, 1.0, TARGET)  # compile outside the timings
    return simulate


def _jax_law(jnp, gamma: float, eps: float):
    """The unicycle's pi_eps law in JAX, shared by the JAX and diffrax baselines: (frozen:
    x -> (a1, a2, cosine amplitude, sine amplitude) at a sampling instant, field: (y, t,
    frozen) -> ydot), the numba baselines' law in the same operations."""
    target = jnp.asarray(TARGET)

    def frozen(x):
        g = 2 * (x - target)
        c, s = jnp.cos(x[2]), jnp.sin(x[2])
        a1, a2 = -gamma * (g[0] * c + g[1] * s), -gamma * g[2]
        a12 = -gamma * (g[0] * s - g[1] * c)
        amplitude = 2.0 * jnp.sqrt(jnp.pi * jnp.abs(a12) / eps)
        return a1, a2, amplitude * jnp.sign(a12), amplitude

    def field(y, t, law):
        a1, a2, amp_cos, amplitude = law
        phase = 2.0 * jnp.pi * t / eps
        u1 = a1 + amp_cos * jnp.cos(phase)
        u2 = a2 + amplitude * jnp.sin(phase)
        return jnp.stack([u1 * jnp.cos(y[2]), u1 * jnp.sin(y[2]), u2])

    return frozen, field


def jax_pi_rk4(run: dict):
    """The same loop in JAX (float64, jit + lax.scan over intervals and steps; jax.vmap over
    members): (one run's final state from x0, the batch's from X0), or None without JAX."""
    try:
        import jax
    except ImportError:
        return None
    jax.config.update("jax_enable_x64", True)
    import jax.numpy as jnp

    eps, gamma, substeps = run["eps"], run["gamma"], run["substeps"]
    intervals = int(round((run["t_final"] - run["t0"]) / eps))
    h = eps / substeps
    frozen, field = _jax_law(jnp, gamma, eps)

    def final(x0):
        def interval(x, j):
            tj = run["t0"] + j * eps
            law = frozen(x)

            def rhs(y, t):
                return field(y, t, law)

            def step(y, k):
                t = tj + k * h
                k1 = rhs(y, t)
                k2 = rhs(y + 0.5 * h * k1, t + 0.5 * h)
                k3 = rhs(y + 0.5 * h * k2, t + 0.5 * h)
                k4 = rhs(y + h * k3, t + h)
                return y + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4), None

            return jax.lax.scan(step, x, jnp.arange(substeps))[0], None

        return jax.lax.scan(interval, x0, jnp.arange(intervals))[0]

    one, many = jax.jit(final), jax.jit(jax.vmap(final))
    one(jnp.zeros(3)).block_until_ready()
    many(jnp.zeros((2000, 3))).block_until_ready()
    return (lambda x0: np.asarray(one(jnp.asarray(x0)).block_until_ready()),
            lambda X0: np.asarray(many(jnp.asarray(X0)).block_until_ready()))


def diffrax_pi_rk4(run: dict):
    """The same loop with diffrax (float64): per interval a diffeqsolve of the classic RK4
    tableau on StepTo's grid of eps / substeps steps, a frozen; lax.scan over the
    intervals, jit-compiled. One run's final state from x0, or None without diffrax."""
    try:
        import diffrax
        import jax
    except ImportError:
        return None
    jax.config.update("jax_enable_x64", True)
    import jax.numpy as jnp

    class RK4(diffrax.AbstractERK):
        tableau = diffrax.ButcherTableau(
            c1=0.0, c=np.array([0.5, 0.5, 1.0]), b_sol=np.array([1 / 6, 1 / 3, 1 / 3, 1 / 6]),
            b_error=np.zeros(4),
            a_lower=(np.array([0.5]), np.array([0.0, 0.5]), np.array([0.0, 0.0, 1.0])))
        interpolation_cls = diffrax.ThirdOrderHermitePolynomialInterpolation.from_k

        def order(self, terms):
            return 4

    eps, gamma, substeps = run["eps"], run["gamma"], run["substeps"]
    intervals = int(round((run["t_final"] - run["t0"]) / eps))
    frozen, field = _jax_law(jnp, gamma, eps)
    term, solver = diffrax.ODETerm(lambda t, y, law: field(y, t, law)), RK4()

    def interval(x, j):
        tj = run["t0"] + j * eps
        grid = tj + jnp.arange(substeps + 1) * (eps / substeps)
        solution = diffrax.diffeqsolve(
            term, solver, tj, tj + eps, None, x, args=frozen(x),
            stepsize_controller=diffrax.StepTo(grid), saveat=diffrax.SaveAt(t1=True),
            max_steps=substeps)
        return solution.ys[-1], None

    final = jax.jit(lambda x0: jax.lax.scan(interval, x0, jnp.arange(intervals))[0])
    final(jnp.zeros(3)).block_until_ready()
    return lambda x0: np.asarray(final(jnp.asarray(x0)).block_until_ready())


def sympy_solve_ivp(matrix_form: bool = True):
    """sympy + lambdify + scipy's DOP853 per interval (the by-hand Python route).

    ``matrix_form``: the right-hand side written as the paper writes it, the fields matrix
    times the control vector, ``f(x) @ u(a, t)`` with numpy (what a user writes first);
    otherwise one lambdified function returning the list xdot (a tuned version).
    """
    import sympy
    from scipy.integrate import solve_ivp

    x1, x2, x3, t, eps, gamma = sympy.symbols("x1 x2 x3 t eps gamma", real=True)
    a = sympy.symbols("a1 a2 a12", real=True)
    x = sympy.Matrix([x1, x2, x3])
    f1, f2 = sympy.Matrix([sympy.cos(x3), sympy.sin(x3), 0]), sympy.Matrix([0, 0, 1])
    bracket = f2.jacobian(x) * f1 - f1.jacobian(x) * f2
    F = sympy.Matrix.hstack(f1, f2, bracket)
    P = sum((xi - ti) ** 2 for xi, ti in zip(x, TARGET))
    coefficients = sympy.simplify(-gamma * F.inv() * sympy.Matrix([P.diff(v) for v in x]))
    amplitude = 2 * sympy.sqrt(sympy.pi * sympy.Abs(a[2]) / eps)
    u = [a[0] + amplitude * sympy.sign(a[2]) * sympy.cos(2 * sympy.pi * t / eps),
         a[1] + amplitude * sympy.sin(2 * sympy.pi * t / eps)]
    xdot = f1 * u[0] + f2 * u[1]
    coefficient_function = sympy.lambdify([x1, x2, x3, gamma], list(coefficients))
    if matrix_form:
        fields = sympy.lambdify([x1, x2, x3], sympy.Matrix.hstack(f1, f2), modules="numpy")
        controls = sympy.lambdify([t, *a, eps], sympy.Matrix(u), modules="numpy")

        def rhs_function(time, y1, y2, y3, *rest):
            return (fields(y1, y2, y3) @ controls(time, *rest)).ravel()
    else:
        rhs_function = sympy.lambdify([t, x1, x2, x3, *a, eps], list(xdot))

    def run(x0, t0, t_final, eps_value, gamma_value, substeps):
        intervals = int(round((t_final - t0) / eps_value))
        state = np.asarray(x0, dtype=float)
        times, states = [], []
        for j in range(intervals):
            tj = t0 + j * eps_value
            frozen = coefficient_function(*state, gamma_value)
            grid = tj + eps_value / substeps * np.arange(substeps + 1)
            solution = solve_ivp(lambda time, y: rhs_function(time, *y, *frozen, eps_value),
                                 (tj, tj + eps_value), state, method="DOP853", rtol=1e-10,
                                 atol=1e-12, t_eval=grid)
            times.append(solution.t[:-1])
            states.append(solution.y[:, :-1].T)
            state = solution.y[:, -1]
        return (np.concatenate(times + [[t0 + intervals * eps_value]]),
                np.concatenate(states + [state[None, :]]))

    return run


def casadi_cvodes_per_interval(package):
    """CasADi's cvodes integrator over each interval with a as a parameter (a CasADi user's
    route), using the generated package's own right-hand side for the same dynamics."""
    import casadi

    x = casadi.SX.sym("x", 3)
    t, a, eps, p = casadi.SX.sym("t"), casadi.SX.sym("a", 3), casadi.SX.sym("eps"), \
        casadi.SX.sym("p", 3)
    tau = casadi.SX.sym("tau")  # time since t_j, in [0, eps]
    tj = casadi.SX.sym("tj")
    f1 = casadi.vertcat(casadi.cos(x[2]), casadi.sin(x[2]), 0)
    f2 = casadi.vertcat(0, 0, 1)
    time = tj + tau
    amplitude = 2 * casadi.sqrt(casadi.pi * casadi.fabs(a[2]) / eps)
    u1 = a[0] + amplitude * casadi.sign(a[2]) * casadi.cos(2 * casadi.pi * time / eps)
    u2 = a[1] + amplitude * casadi.sin(2 * casadi.pi * time / eps)
    dae = {"x": x, "t": tau, "p": casadi.vertcat(a, eps, tj), "ode": f1 * u1 + f2 * u2}
    del t, p

    def run(x0, t0, t_final, eps_value, gamma_value, substeps):
        intervals = int(round((t_final - t0) / eps_value))
        grid = list(eps_value / substeps * np.arange(1, substeps + 1))
        integrator = casadi.integrator("F", "cvodes", dae, 0.0, grid,
                                       {"abstol": 1e-12, "reltol": 1e-10})
        state = np.asarray(x0, dtype=float)
        states = [state]
        for j in range(intervals):
            tj_value = t0 + j * eps_value
            frozen = package.coefficients(state, tj_value, None, gamma_value)
            out = np.array(integrator(x0=state, p=np.concatenate([frozen, [eps_value, tj_value]]))["xf"])
            states.extend(out.T)
            state = out[:, -1]
        return None, np.array(states)

    return run


def casadi_mapaccum(package, substeps):
    """The same loop as a CasADi mapaccum over intervals: virtual machine, or JIT-compiled."""
    import casadi

    x, tj = casadi.SX.sym("x", 3), casadi.SX.sym("tj")
    eps, gamma = casadi.SX.sym("eps"), casadi.SX.sym("gamma")
    g = 2 * (x - TARGET)
    c, s = casadi.cos(x[2]), casadi.sin(x[2])
    a1, a2, a12 = -gamma * (g[0] * c + g[1] * s), -gamma * g[2], -gamma * (g[0] * s - g[1] * c)
    amplitude = 2 * casadi.sqrt(casadi.pi * casadi.fabs(a12) / eps)
    h = eps / substeps

    def rhs(state, time):
        u1 = a1 + amplitude * casadi.sign(a12) * casadi.cos(2 * casadi.pi * time / eps)
        u2 = a2 + amplitude * casadi.sin(2 * casadi.pi * time / eps)
        return casadi.vertcat(u1 * casadi.cos(state[2]), u1 * casadi.sin(state[2]), u2)

    state, states = x, []
    for step in range(substeps):
        time = tj + step * h
        k1 = rhs(state, time)
        k2 = rhs(state + h / 2 * k1, time + h / 2)
        k3 = rhs(state + h / 2 * k2, time + h / 2)
        k4 = rhs(state + h * k3, time + h)
        state = state + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        states.append(state)
    interval = casadi.Function("interval", [casadi.vertcat(x, tj), casadi.vertcat(eps, gamma)],
                               [casadi.vertcat(state, tj + eps), casadi.horzcat(*states)])
    del package

    def build(intervals, jit):
        options = {"jit": True, "compiler": "shell",
                   "jit_options": {"flags": ["-O3"], "verbose": False}} if jit else {}
        accumulated = interval.mapaccum("loop", intervals, [0], [0], options)
        return accumulated

    cache = {}

    def run(x0, t0, t_final, eps_value, gamma_value, substeps_value, jit=False):
        intervals = int(round((t_final - t0) / eps_value))
        key = (intervals, jit)
        if key not in cache:
            cache[key] = build(intervals, jit)
        _, states = cache[key](np.concatenate([x0, [t0]]), [eps_value, gamma_value])
        return None, np.vstack([np.asarray(x0, dtype=float), np.array(states).T])

    return run
