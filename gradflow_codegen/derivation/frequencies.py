"""The bracket entries' dither frequencies: which choices resonate, and the defaults
(docs/method.md, degree 3).

An entry is ``(j1, j2)`` for [f_j1, f_j2] or ``(i, (a, b))`` for [f_i, [f_a, f_b]] (indices
into the controls), as in :mod:`.basis`.
"""

from __future__ import annotations

import itertools


def entry_degree(entry) -> int:
    return 3 if isinstance(entry[1], tuple) else 2


def entry_inputs(entry) -> tuple[int, int, int]:
    """(first input, second input, sign) of an entry's dithers: for [f_j1, f_j2] the cosine
    goes to j1 and the sine to j2 (sign 1); for [f_i, [f_a, f_b]] the cos(W t) to i and the
    cos(2 W t) to the other field j, with sign -1 when the entry is [f_i, [f_j, f_i]] =
    -[f_i, [f_i, f_j]]."""
    first, second = entry
    if not isinstance(second, tuple):
        return first, second, 1
    a, b = second
    return (first, b, 1) if a == first else (first, a, -1)


def _components(entries, kappa):
    """Per dither component: (entry index, input, kind, frequency): degree 2 gives a cos
    and a sin at kappa, degree 3 a cos at k and a cos at 2k."""
    components = []
    for index, (entry, k) in enumerate(zip(entries, kappa)):
        first, second, _ = entry_inputs(entry)
        if entry_degree(entry) == 2:
            components += [(index, first, "cos", k), (index, second, "sin", k)]
        else:
            components += [(index, first, "cos", k), (index, second, "cos", 2 * k)]
    return components


def resonance(entries, kappa) -> tuple[int, int, str] | None:
    """The first pair of entries whose frequencies resonate, as (i, j, why), or None.

    Rules: degree-2 frequencies pairwise distinct; a degree-2 kappa differs from the k of
    every degree-3 entry that shares an input with it; no cos and sin at one frequency on
    two different inputs from two entries (a Levy area of order eps^(5/6)); among degree-3
    entries no two frequencies sum to a third (their third-order products are as large as
    the wanted effect), except an entry's own k + k = 2k.
    """
    degree = [entry_degree(entry) for entry in entries]
    inputs = [set(entry_inputs(entry)[:2]) for entry in entries]
    for i, j in itertools.combinations(range(len(entries)), 2):
        if degree[i] == degree[j] == 2 and kappa[i] == kappa[j]:
            return i, j, f"both use kappa = {kappa[i]}"
        if {degree[i], degree[j]} == {2, 3} and kappa[i] == kappa[j] and inputs[i] & inputs[j]:
            return i, j, (f"a degree-2 kappa equal to the k of a degree-3 entry sharing an "
                          f"input (both {kappa[i]})")
    components = _components(entries, kappa)
    for (i, p, kind, w), (j, q, other, v) in itertools.combinations(components, 2):
        if i != j and p != q and w == v and kind != other:
            return min(i, j), max(i, j), (f"a cosine and a sine at frequency {w} on two inputs "
                                          "(a Levy area that does not average out)")
    cubic = [(i, w) for i, _, _, w in components if degree[i] == 3]
    for (i, a), (j, b) in itertools.combinations_with_replacement(cubic, 2):
        for k, c in cubic:
            if a + b == c and not (i == j == k and a == b):
                others = sorted({i, j, k})
                return others[0], others[-1], (f"the degree-3 frequencies {a} + {b} = {c} "
                                               "resonate")
    return None


def default_frequencies(entries) -> tuple[int, ...]:
    """Degree-2 entries 1, 2, 3, ...; each degree-3 entry the smallest k that resonates with
    nothing before it (the degree-3 rule: kappa 1 and k = 2 for the car)."""
    kappa: list[int] = []
    chosen: list = []
    next_kappa = 1
    for entry in sorted(entries, key=entry_degree):
        if entry_degree(entry) == 2:
            value = next_kappa
            next_kappa += 1
        else:
            value = 1
            while resonance(chosen + [entry], kappa + [value]) is not None:
                value += 1
        chosen.append(entry)
        kappa.append(value)
    by_entry = dict(zip(chosen, kappa))
    return tuple(by_entry[entry] for entry in entries)
