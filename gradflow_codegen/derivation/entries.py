"""The shape of a bracket entry of the basis, as the derivation and the screen read it.

An entry is ``(j1, j2)`` for [f_j1, f_j2], ``(i, (a, b))`` for [f_i, [f_a, f_b]] and
``(i, (i, (a, b)))`` for [f_i, [f_i, [f_a, f_b]]] (indices into the controls), as in
:mod:`.basis`.
"""

from __future__ import annotations


def entry_degree(entry) -> int:
    """2 for [f_j1, f_j2], 3 for [f_i, [f_a, f_b]], 4 for [f_i, [f_i, [f_a, f_b]]]."""
    second = entry[1]
    return 1 + (entry_degree(second) if isinstance(second, tuple) else 1)


def innermost(entry) -> tuple[int, int]:
    """The innermost pair (a, b) of an entry."""
    return entry if not isinstance(entry[1], tuple) else innermost(entry[1])


def entry_inputs(entry) -> tuple[int, int, int]:
    """(first input, second input, sign) of an entry's dithers: for [f_j1, f_j2] the cosine
    goes to j1 and the sine to j2 (sign 1); for [f_i, [f_a, f_b]] and [f_i, [f_i, [f_a, f_b]]]
    the cos(W t) to i and the second waveform to the other field j, with sign -1 when the
    innermost pair is [f_j, f_i] (the bracket is minus [f_i, ... [f_i, f_j]])."""
    first, second = entry
    if not isinstance(second, tuple):
        return first, second, 1
    a, b = innermost(entry)
    return (first, b, 1) if a == first else (first, a, -1)
