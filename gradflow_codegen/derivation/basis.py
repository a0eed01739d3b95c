"""The basis of F: S1 (fields), S2 (ordered bracket pairs, paper Assumption 2, eq. (4)),
S3 (degree-3 brackets [f_i, [f_i, f_j]]) and S4 (degree-4 brackets [f_i, [f_i, [f_i, f_j]]],
docs/method.md).

A bracket entry is ``(j1, j2)`` for [f_j1, f_j2], ``(i, (a, b))`` for [f_i, [f_a, f_b]] and
``(i, (i, (a, b)))`` for [f_i, [f_i, [f_a, f_b]]], with i one of a, b (indices into the
controls). A given basis is checked: sizes, that F is not singular at x0 nor at every sample
point (with the column that is zero or dependent named), and that its frequencies pass the
screen (:mod:`.screen`). Without one, the tool chooses: all fields in S1 as the paper does
(m < n), then the n - m brackets whose F is nonsingular at every sample point and best
conditioned, scored by the worst ratio sigma_min / sigma_max of F over the samples
(:func:`sample_points`): degree 2 first, degree-3 brackets only when no degree-2 choice
works, degree 4 only when degree 3 does not either, as few as possible. Fields are dropped from S1 only when no choice with all of
them is nonsingular. When that search would score more than MAX_CANDIDATES bases, a greedy
rank-increasing choice comes first (polynomial: fields, then degree-2, then degree-3
and degree-4 brackets, one column at a time, each the best conditioned). "Singular" is the runtime's one test (:func:`.runtime.linalg.is_singular`), the
same as the generated code's.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
import sympy

from ..errors import BasisError
from ..frontend.basis_entries import Bracket
from ..frontend.model import Model
from ..runtime.constants import SINGULAR_TOL
from .frequencies import MAX_DEFAULT_CANDIDATES, default_frequencies, resonance
from ..runtime.linalg import is_singular

#: Most candidate bases scored when choosing.
MAX_CANDIDATES = 5_000
#: How many (x, t) points the basis choice and ``check`` sample, and from which seed.
SAMPLES = 24
SAMPLE_SEED = 20240607


@dataclass(frozen=True)
class Basis:
    """Indices into the model's controls: S1, the bracket entries (S2, S3 and S4 entries,
    in F's column order), one frequency number each, and how it was made."""

    fields: tuple[int, ...]
    brackets: tuple[Bracket, ...]
    kappa: tuple[int, ...]
    chosen: bool                 # True when the tool chose it (no basis in the model)
    score: float                 # worst sigma_min / sigma_max of F over the samples

    def names(self, controls: tuple[str, ...]) -> dict:
        """The basis with control names, as the generated package's ``BASIS``."""
        return {"fields": [controls[i] for i in self.fields],
                "brackets": [entry.renamed(controls.__getitem__).nested()
                             for entry in self.brackets],
                "kappa": list(self.kappa)}

    def summary(self, controls: tuple[str, ...]) -> str:
        """``S1 = [...], S2 = [...], kappa = [...]`` (``S3``, ``S4`` and the degree when used)."""
        return names_summary(self.names(controls))

    @property
    def degree(self) -> int:
        """The highest bracket degree used (1: fully actuated)."""
        return max((entry.degree for entry in self.brackets), default=1)


def names_summary(names: dict) -> str:
    """A basis by control names (``Basis.names``, a package's ``BASIS``) as one line:
    ``S1 = [...], S2 = [...], kappa = [...]``, with ``S3``, ``S4`` and the degree when used."""
    def degree(entry) -> int:
        return 1 + (degree(entry[1]) if isinstance(entry[1], list) else 1)

    text = f"S1 = {names['fields']}"
    highest = max((degree(entry) for entry in names["brackets"]), default=2)
    for level in range(2, max(highest, 2) + 1):
        text += f", S{level} = {[e for e in names['brackets'] if degree(e) == level]}"
    return text + f", kappa = {names['kappa']}" + (f" (degree {highest})" if highest > 2 else "")


def lie_bracket(f: sympy.Matrix, g: sympy.Matrix, x: sympy.Matrix) -> sympy.Matrix:
    """[f, g](x) = (dg/dx) f - (df/dx) g, derivatives in x at fixed t (the paper's convention).

    Examples
    --------
    The unicycle's bracket:

    >>> x = sympy.Matrix(sympy.symbols("x1 x2 x3", real=True))
    >>> f1 = sympy.Matrix([sympy.cos(x[2]), sympy.sin(x[2]), 0])
    >>> lie_bracket(f1, sympy.Matrix([0, 0, 1]), x).T
    Matrix([[sin(x3), -cos(x3), 0]])
    """
    return g.jacobian(x) * f - f.jacobian(x) * g


def entry_field(entry: Bracket, fields: sympy.Matrix, x: sympy.Matrix,
                inner: dict) -> sympy.Matrix:
    """The vector field of a bracket entry (``inner`` caches the degree-2 brackets)."""
    a, b = entry.pair
    if entry.pair not in inner:
        inner[entry.pair] = lie_bracket(fields[:, a], fields[:, b], x)
    field = inner[entry.pair]
    for outer in reversed(entry.fields[:-2]):
        field = lie_bracket(fields[:, outer], field, x)
    return field


def sample_points(model: Model) -> list[tuple]:
    """The (x, t, params) sample points of a model, the same every time: x0 at t0 first, then
    points around x0 and around a minimiser estimate of P(., t0), at random times."""
    rng = np.random.default_rng(SAMPLE_SEED)
    nominal = model.simulation
    x0 = np.asarray(nominal.x0, dtype=float)
    params = np.asarray([value for _, value in model.plant.parameters], dtype=float)
    times = np.concatenate([[nominal.t0], rng.uniform(nominal.t0, nominal.t_final, SAMPLES - 1)])
    minimiser = _minimiser_estimate(model, x0, params)
    points = []
    for index, time in enumerate(times):
        centre = x0 if index % 2 == 0 else minimiser
        spread = 0.0 if index < 2 else 1.0
        points.append((centre + spread * rng.standard_normal(len(x0)), float(time), params))
    return points


def _minimiser_estimate(model: Model, x0: np.ndarray, params: np.ndarray) -> np.ndarray:
    """A few hundred normalised gradient steps on P(., t0) from x0 (no scipy at run time)."""
    from .numeric import potential_and_gradient

    point, step = x0.copy(), 0.5
    with np.errstate(all="ignore"):
        for _ in range(200):
            g = potential_and_gradient(model, point, model.simulation.t0, params)[1]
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
    samples = sample_points(model)
    inner: dict = {}

    def evaluated(entries):
        """The entries' bracket fields, and (fields, brackets) at every sample point."""
        columns = {entry: entry_field(entry, fields, x, inner) for entry in entries}
        columns_of = _column_evaluator(model, fields, columns, x)
        return columns, [columns_of(*sample) for sample in samples]

    if model.controller.basis is not None:
        basis, brackets = _given_basis(model, evaluated, samples)
    else:
        basis, brackets = _chosen_basis(model, evaluated, samples)
    matrix = sympy.Matrix.hstack(*[brackets[entry] for entry in basis.brackets]) \
        if basis.brackets else sympy.zeros(model.n, 0)
    return basis, matrix


def _matrices_over(values):
    """matrices(s1, s2): F at every sample point for the candidate (S1, S2)."""
    def matrices(s1, s2):
        return [np.column_stack([f[:, i] for i in s1] + [b[entry] for entry in s2])
                for f, b in values]
    return matrices


def _given_basis(model: Model, evaluated, samples) -> tuple[Basis, dict]:
    """The model's own basis, checked: sizes, resonances, F nonsingular along the path."""
    index = {name: k for k, name in enumerate(model.plant.controls)}
    s1 = tuple(index[name] for name in model.controller.basis.fields)
    s2 = tuple(entry.renamed(index.__getitem__) for entry in model.controller.basis.brackets)
    if len(s1) + len(s2) != model.n:
        sizes = [sum(entry.degree == degree for entry in s2) for degree in (2, 3, 4)]
        raise BasisError(f"|S1| + |S2| + |S3| + |S4| = {len(s1)} + {' + '.join(map(str, sizes))}"
                         f" = {len(s1) + len(s2)}, expected n = {model.n}", file=model.file,
                         field="basis")
    kappa = model.controller.basis.kappa or default_frequencies(s2)
    if kappa is None:
        raise BasisError("none of the first "
                         f"{MAX_DEFAULT_CANDIDATES} frequency families the default search "
                         "tries passes the screen for these brackets: give kappa (the screen "
                         "checks it and names the term that resonates)",
                         file=model.file, field="basis.brackets")
    clash = resonance(s2, kappa)
    if clash is not None:
        labels = [entry.label(model.plant.controls) for entry in s2]
        culprit = max(letter.entry for letter in clash.letters)
        raise BasisError("these frequencies resonate: "
                         f"{clash.describe(labels, kappa, model.plant.controls)}"
                         "; choose another kappa, or leave kappa out for the screen's own "
                         "choice", file=model.file, field=f"basis.kappa[{culprit}]")
    brackets, values = evaluated(s2)
    matrices = _matrices_over(values)
    singular = singular_samples(matrices(s1, s2))
    if singular and (singular[0] == 0 or len(singular) == len(samples)):
        raise BasisError(_singular_reason(model, s1, s2, brackets, values, samples,
                                          singular), file=model.file, field="basis")
    return Basis(s1, s2, tuple(kappa), chosen=False, score=conditioning(matrices(s1, s2))), \
        brackets


def _chosen_basis(model: Model, evaluated, samples) -> tuple[Basis, dict]:
    """The best-conditioned basis of degree 2, else with as few degree-3 brackets as needed,
    else with degree-4 ones."""
    m = model.m
    pairs = [Bracket((i, j)) for i in range(m) for j in range(i + 1, m)]
    triples = [Bracket((i, i, j)) for i in range(m) for j in range(m) if i != j]
    quads = [Bracket((i, i, i, j)) for i in range(m) for j in range(m) if i != j]
    stages = ([], triples, triples + quads)
    greedy = _exhaustive_size(model, pairs) > MAX_CANDIDATES  # too many to score them all
    scored, capped = 0, False
    for higher in stages:
        brackets, values = evaluated(pairs + higher)
        if greedy:
            basis = _greedy(model, pairs, higher, _matrices_over(values))
        else:
            basis, more, cut = _choose(model, pairs, higher, _matrices_over(values))
            scored, capped = scored + more, capped or cut
        if basis is not None:
            return basis, brackets
    if greedy:  # the greedy choice found nothing: score what the cap allows
        for higher in stages:
            basis, more, cut = _choose(model, pairs, higher, _matrices_over(values))
            scored, capped = scored + more, capped or cut
            if basis is not None:
                return basis, brackets
    diagnosis = _why_no_basis(model, pairs, triples + quads, values, samples)
    if diagnosis is not None:
        raise BasisError(diagnosis, file=model.file, field="simulation.x0"
                         if diagnosis.startswith("F is singular at x0") else "vector_fields")
    searched = (f"the search was capped at {MAX_CANDIDATES} candidates per size, "
                f"{scored} scored" if capped else f"none of the {scored} choices")
    raise BasisError(
        f"the system is not bracket-generating of degree 2, 3 or 4 at the sample points: "
        f"{searched} of fields, of the {len(pairs)} brackets [f_i, f_j], the "
        f"{len(triples)} brackets [f_i, [f_i, f_j]] and the {len(quads)} brackets "
        f"[f_i, [f_i, [f_i, f_j]]] gives an F that is nonsingular at all {SAMPLES} sample "
        "points (the method needs them to span R^n along the path; words of three fields "
        "and degree 5 have no law here; give 'basis' to choose one yourself)",
        file=model.file, field="vector_fields")


def _choose(model: Model, pairs, higher, matrices):
    """(basis, how many candidates were scored, whether a cap cut the search): the best
    conditioned candidate that is nonsingular at every sample point and has resonance-free
    frequencies, with the most fields, then the fewest entries from ``higher`` (degree 3 or
    4), at least one of its highest degree (the lower ones were tried first); None when
    there is none."""
    m, n = model.m, model.n
    top = max((entry.degree for entry in higher), default=2)
    scored, capped = 0, False
    for size in range(min(m, n), -1, -1):
        needed = n - size
        for count in range(0, min(needed, len(higher)) + 1):
            if (higher and count == 0) or needed - count > len(pairs):
                continue  # the degree-2 choices were tried on their own first
            best, seen = None, 0
            for s1, square, cube in _candidates(m, size, pairs, needed - count, higher, count):
                if higher and all(entry.degree < top for entry in cube):
                    continue
                seen += 1
                if seen > MAX_CANDIDATES:
                    capped = True
                    break
                scored += 1
                s2 = square + cube
                score = conditioning(matrices(s1, s2))
                if score > 0 and (best is None or score > best[0]) and \
                        default_frequencies(s2) is not None:
                    best = (score, s1, s2)
            if best is not None:
                score, s1, s2 = best
                return (Basis(s1, s2, default_frequencies(s2), chosen=True, score=score),
                        scored, capped)
    return None, scored, capped


def _exhaustive_size(model: Model, pairs) -> int:
    """How many candidates the exhaustive search scores with every field in S1."""
    import math

    needed = model.n - min(model.m, model.n)
    return math.comb(len(pairs), needed) if needed <= len(pairs) else 0


#: The greedy choice adds a column only when it leaves the partial F at least this well
#: conditioned at every sample point (the runtime's singularity test, on the partial matrix).
GREEDY_TOL = SINGULAR_TOL


def _greedy(model: Model, pairs, higher, matrices) -> Basis | None:
    """A polynomial choice: fields, then degree-2 brackets, then the ``higher`` ones, each step
    adding the column that leaves the partial F best conditioned (worst sigma_min /
    sigma_max over the samples), and only columns that raise its rank at every sample
    point. None when that does not reach n columns."""
    n = model.n
    s1: list = []
    s2: list = []

    def score(fields, entries) -> float:
        worst = 1.0
        for matrix in matrices(fields, entries):
            if not np.all(np.isfinite(matrix)):
                return 0.0
            sigma = np.linalg.svd(matrix, compute_uv=False)
            if not sigma[0] > 0:
                return 0.0
            worst = min(worst, sigma[-1] / sigma[0])
        return worst

    for pool, is_field in ((list(range(model.m)), True), (pairs, False), (higher, False)):
        while len(s1) + len(s2) < n:
            best, best_score = None, GREEDY_TOL
            for column in pool:
                if column in s1 or column in s2:
                    continue
                trial_fields = s1 + [column] if is_field else s1
                trial_entries = s2 if is_field else s2 + [column]
                if not is_field and column.degree > 2 and \
                        default_frequencies(tuple(trial_entries)) is None:
                    continue
                value = score(tuple(trial_fields), tuple(trial_entries))
                if value > best_score:
                    best, best_score = column, value
            if best is None:
                break
            (s1 if is_field else s2).append(best)
    if len(s1) + len(s2) < n:
        return None
    order = list(pairs) + list(higher)
    s1_sorted, s2_tuple = tuple(sorted(s1)), tuple(sorted(s2, key=order.index))
    final = conditioning(matrices(s1_sorted, s2_tuple))
    if final <= 0:
        return None
    return Basis(s1_sorted, s2_tuple, default_frequencies(s2_tuple), chosen=True, score=final)


def _candidates(m: int, size: int, pairs, square: int, higher, count: int):
    """Every (S1, degree-2 entries, higher-degree entries) of these sizes, generated lazily
    (itertools.product would first materialize each combination list)."""
    for s1 in itertools.combinations(range(m), size):
        for chosen_pairs in itertools.combinations(pairs, square):
            for chosen_higher in itertools.combinations(higher, count):
                yield s1, chosen_pairs, chosen_higher


def _why_no_basis(model: Model, pairs, higher, values, samples) -> str | None:
    """When no basis works at all the sample points, whether that is because the fields are
    not finite at some of them (outside their domain: sqrt(x1), log(x1)) or because F is
    singular only at x0; None when the system really is not bracket-generating there."""
    finite = [index for index, (f, b) in enumerate(values)
              if np.all(np.isfinite(f)) and all(np.all(np.isfinite(v)) for v in b.values())]
    if len(finite) < len(values):
        bad = next(index for index in range(len(values)) if index not in finite)
        point, time, _ = samples[bad]
        where = "x0" if bad == 0 else "x = " + np.array2string(point, precision=4)
        return (f"the fields or their brackets are not finite at {len(values) - len(finite)} "
                f"of {len(values)} sample points (e.g. at {where}, t = {time:.4g}): the "
                "sample points spread around x0 and the potential's minimiser, so fields "
                "defined only on part of the space (sqrt, log) must be finite there, or give "
                "'basis' to choose one yourself")
    if len(values) > 1:
        def matrices(s1, s2):
            return [np.column_stack([f[:, i] for i in s1] + [b[entry] for entry in s2])
                    for f, b in values[1:]]
        found = next((basis for basis in (_choose(model, pairs, pool, matrices)[0] for pool in
                      ([], [e for e in higher if e.degree == 3], higher))
                      if basis is not None), None)
        if found is not None:
            return ("F is singular at x0 for every choice of basis (it is nonsingular at the "
                    f"other {len(values) - 1} sample points with "
                    f"{found.summary(model.plant.controls)}):"
                    " start the simulation off the singular set")
    return None


def _singular_reason(model: Model, s1, s2, brackets, values, samples, singular) -> str:
    """What is wrong with a given basis that is singular at x0 or at every sample point."""
    names = model.plant.controls
    labels = [names[i] for i in s1] + [entry.label(names) for entry in s2]
    shown = "{" + ", ".join(labels) + "}"
    everywhere = len(singular) == len(samples)
    if everywhere:
        for pair in s2:
            if all(np.allclose(b[pair], 0.0) for _, b in values) and \
                    all(sympy.simplify(entry) == 0 for entry in brackets[pair]):
                return (f"F is singular everywhere for the basis {shown}: the bracket "
                        f"{pair.label(names)} is identically zero")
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
    from .numeric import matrix_evaluator  # CasADi: loaded when a basis is chosen, not on import

    pairs = list(brackets)
    stacked = sympy.Matrix.hstack(fields, *[brackets[pair] for pair in pairs])
    evaluate = matrix_evaluator(stacked, list(x), model.time_symbol, model.parameter_symbols)
    m = model.m

    def columns(point, time, params):
        value = evaluate(point, time, params)
        return value[:, :m], {pair: value[:, m + k] for k, pair in enumerate(pairs)}

    return columns
