"""The basis S1 (fields) and S2 (ordered bracket pairs) of F (paper Assumption 2, eq. (4)).

A given basis is checked: sizes, and that F is not singular at x0 nor at every sample point
(with the column that is zero or dependent named). Without one, the tool chooses: all
fields in S1 as the paper does (m < n), then the n - m brackets [f_i, f_j], i < j, whose F
is nonsingular at every sample point and best conditioned, scored by the worst ratio
sigma_min / sigma_max of F over the samples (:func:`sample_points`). Fields are dropped from
S1 only when no choice with all of them is nonsingular. "Singular" is the runtime's one
test (:func:`.runtime.is_singular`), the same as the generated code's.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
import sympy

from .errors import BasisError
from .model import Model
from .runtime import SINGULAR_TOL, is_singular

#: Most candidate bases scored when choosing.
MAX_CANDIDATES = 5_000
#: How many (x, t) points the basis choice and ``check`` sample, and from which seed.
SAMPLES = 24
SAMPLE_SEED = 20240607


@dataclass(frozen=True)
class Basis:
    """Indices into the model's controls: S1, S2 (ordered pairs), kappa, and how it was made."""

    fields: tuple[int, ...]
    brackets: tuple[tuple[int, int], ...]
    kappa: tuple[int, ...]
    chosen: bool                 # True when the tool chose it (no basis in the model)
    score: float                 # worst sigma_min / sigma_max of F over the samples

    def names(self, controls: tuple[str, ...]) -> dict:
        """The basis with control names, as the generated package's ``BASIS``."""
        return {"fields": [controls[i] for i in self.fields],
                "brackets": [[controls[i], controls[j]] for i, j in self.brackets],
                "kappa": list(self.kappa)}


def lie_bracket(f: sympy.Matrix, g: sympy.Matrix, x: sympy.Matrix) -> sympy.Matrix:
    """[f, g](x) = (dg/dx) f - (df/dx) g, derivatives in x at fixed t (the paper's convention)."""
    return g.jacobian(x) * f - f.jacobian(x) * g


def sample_points(model: Model) -> list[tuple]:
    """The (x, t, params) sample points of a model, the same every time: x0 at t0 first, then
    points around x0 and around a minimiser estimate of P(., t0), at random times."""
    rng = np.random.default_rng(SAMPLE_SEED)
    x0 = np.asarray(model.x0, dtype=float)
    params = np.asarray([value for _, value in model.parameters], dtype=float)
    times = np.concatenate([[model.t0], rng.uniform(model.t0, model.t_final, SAMPLES - 1)])
    minimiser = _minimiser_estimate(model, x0, params)
    points = []
    for index, time in enumerate(times):
        centre = x0 if index % 2 == 0 else minimiser
        spread = 0.0 if index < 2 else 1.0
        points.append((centre + spread * rng.standard_normal(len(x0)), float(time), params))
    return points


def _minimiser_estimate(model: Model, x0: np.ndarray, params: np.ndarray) -> np.ndarray:
    """A few hundred normalised gradient steps on P(., t0) from x0 (no scipy at run time)."""
    x, t, p = model.state_symbols, model.time_symbol, model.parameter_symbols
    gradient = [sympy.diff(model.potential, xi) for xi in x]
    evaluate = sympy.lambdify([x, t, p], gradient, modules="numpy", dummify=True)
    point, step = x0.copy(), 0.5
    with np.errstate(all="ignore"):
        for _ in range(200):
            g = np.asarray(evaluate(point, model.t0, params), dtype=float).reshape(-1)
            norm = np.linalg.norm(g)
            if not np.isfinite(norm) or norm < 1e-9:
                break
            point = point - step * g / norm
            step *= 0.97
    return point if np.all(np.isfinite(point)) else x0


def conditioning(matrices: list[np.ndarray]) -> float:
    """Worst sigma_min / sigma_max over the matrices; 0 when one of them is singular."""
    worst = np.inf
    for matrix in matrices:
        if is_singular(matrix):
            return 0.0
        sigma = np.linalg.svd(matrix, compute_uv=False)
        worst = min(worst, sigma[-1] / sigma[0])
    return float(worst)


def singular_samples(matrices: list[np.ndarray]) -> list[int]:
    """The indices of the sample points where F is singular."""
    return [index for index, matrix in enumerate(matrices) if is_singular(matrix)]


def resolve_basis(model: Model, fields: sympy.Matrix, x: sympy.Matrix) -> tuple[Basis, sympy.Matrix]:
    """Check the model's basis or choose one; returns it and the matrix of its brackets."""
    m, n = model.m, model.n
    pairs = [(i, j) for i in range(m) for j in range(i + 1, m)]
    if model.basis is not None:
        index = {name: k for k, name in enumerate(model.controls)}
        s1 = tuple(index[name] for name in model.basis.fields)
        s2 = tuple((index[a], index[b]) for a, b in model.basis.brackets)
        pairs = list(s2)
    brackets = {pair: lie_bracket(fields[:, pair[0]], fields[:, pair[1]], x) for pair in pairs}

    columns_of = _column_evaluator(model, fields, brackets, x)
    samples = sample_points(model)
    values = [columns_of(*sample) for sample in samples]  # each: (fields (n,m), {pair: (n,)})

    def matrices(s1, s2):
        return [np.column_stack([f[:, i] for i in s1] + [b[pair] for pair in s2])
                for f, b in values]

    if model.basis is not None:
        kappa = model.basis.kappa or tuple(range(1, len(s2) + 1))
        if len(s1) + len(s2) != n:
            raise BasisError(f"|S1| + |S2| = {len(s1)} + {len(s2)} = {len(s1) + len(s2)}, "
                             f"expected n = {n}", file=model.file, field="basis")
        singular = singular_samples(matrices(s1, s2))
        if singular and (singular[0] == 0 or len(singular) == len(samples)):
            raise BasisError(_singular_reason(model, s1, s2, brackets, values, samples,
                                              singular), file=model.file, field="basis")
        basis = Basis(s1, s2, tuple(kappa), chosen=False, score=conditioning(matrices(s1, s2)))
    else:
        basis = _choose(model, pairs, matrices)
    matrix = sympy.Matrix.hstack(*[brackets[pair] for pair in basis.brackets]) \
        if basis.brackets else sympy.zeros(n, 0)
    return basis, matrix


def _choose(model: Model, pairs, matrices) -> Basis:
    """The best conditioned candidate that is nonsingular at every sample point."""
    m, n = model.m, model.n
    best, scored = None, 0
    for size in range(min(m, n), -1, -1):
        needed = n - size
        if needed > len(pairs):
            break
        candidates = itertools.islice(
            itertools.product(itertools.combinations(range(m), size),
                              itertools.combinations(pairs, needed)), MAX_CANDIDATES)
        for s1, s2 in candidates:
            scored += 1
            score = conditioning(matrices(s1, s2))
            if score > 0 and (best is None or score > best[0]):
                best = (score, s1, s2)
        if best is not None:
            score, s1, s2 = best
            return Basis(s1, s2, tuple(range(1, len(s2) + 1)), chosen=True, score=score)
    raise BasisError(
        f"the system is not bracket-generating of degree 2 at the sample points: none of the "
        f"{scored} choices of fields and of the {len(pairs)} brackets [f_i, f_j] gives an F "
        f"that is nonsingular at all {SAMPLES} sample points (the method needs "
        "span{f_i, [f_j1, f_j2]} = R^n along the path; give 'basis' to choose one yourself)",
        file=model.file, field="vector_fields")


def _singular_reason(model: Model, s1, s2, brackets, values, samples, singular) -> str:
    """What is wrong with a given basis that is singular at x0 or at every sample point."""
    names = model.controls
    labels = [names[i] for i in s1] + [f"[{names[a]}, {names[b]}]" for a, b in s2]
    shown = "{" + ", ".join(labels) + "}"
    everywhere = len(singular) == len(samples)
    if everywhere:
        for pair in s2:
            if all(np.allclose(b[pair], 0.0) for _, b in values) and \
                    all(sympy.simplify(entry) == 0 for entry in brackets[pair]):
                return (f"F is singular everywhere for the basis {shown}: the bracket "
                        f"[{names[pair[0]]}, {names[pair[1]]}] is identically zero")
        dependent = _first_dependent_column(list(s1) + list(s2), values)
        if dependent is not None:
            return (f"F is singular everywhere for the basis {shown}: {labels[dependent]} "
                    f"depends on {', '.join(labels[:dependent]) or 'nothing'} "
                    "(it is zero or a combination of the columns before it)")
    point, time, _ = samples[singular[0]]
    where = "simulation.x0" if singular[0] == 0 else "x = " + np.array2string(point, precision=4)
    return (f"F is singular (a pivot below {SINGULAR_TOL:g} of its largest entry, or not "
            f"finite) at {len(singular)} of {len(samples)} sample points for the basis "
            f"{shown}, e.g. at {where}, t = {time:.4g}")


def _first_dependent_column(columns, values) -> int | None:
    """The first column of F that is singular together with the ones before it at every
    sample point, or None."""
    for count in range(1, len(columns) + 1):
        blocks = [np.column_stack([f[:, c] if isinstance(c, int) else b[c]
                                   for c in columns[:count]]) for f, b in values]
        if all(is_singular(block) for block in blocks):
            return count - 1
    return None


def _column_evaluator(model: Model, fields, brackets, x):
    """A numeric function (x, t, params) -> (fields array (n, m), {pair: bracket (n,)})."""
    t, p = model.time_symbol, model.parameter_symbols
    pairs = list(brackets)
    stacked = sympy.Matrix.hstack(fields, *[brackets[pair] for pair in pairs])
    evaluate = sympy.lambdify([list(x), t, list(p)], stacked, modules="numpy", dummify=True)
    m = model.m

    def columns(point, time, params):
        with np.errstate(all="ignore"):
            value = np.asarray(evaluate(point, time, params), dtype=float)
        value = np.broadcast_to(value, stacked.shape) if value.shape != stacked.shape else value
        return value[:, :m], {pair: value[:, m + k] for k, pair in enumerate(pairs)}

    return columns
