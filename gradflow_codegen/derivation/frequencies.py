"""The bracket entries' dither frequencies: which choices resonate (the screen of
:mod:`.screen`) and the defaults (docs/method.md, the frequency screen)."""

from __future__ import annotations

import functools

from ..runtime.constants import fastest_tone
from .screen import screen


#: The default search tries frequency numbers whose fastest tone is at most this, and at
#: most MAX_DEFAULT_CANDIDATES families (the car with a trailer passes at the 48th).
MAX_DEFAULT_TONE = 200
MAX_DEFAULT_CANDIDATES = 400


def resonance(entries, kappa):
    """The screen's first resonating term of these frequencies (a :class:`.screen.Resonance`),
    or None."""
    return screen(tuple(entries), tuple(kappa))


def default_frequencies(entries) -> tuple[int, ...] | None:
    """The smallest resonance-free frequencies the screen finds: degree-2 entries 1, 2, 3, ...
    in order, the others the choice with the slowest fastest tone (then the smallest sum,
    then the first in order) that passes; None when none of the first
    :data:`MAX_DEFAULT_CANDIDATES` does."""
    return _default_frequencies(_canonical(entries))


def _canonical(entries):
    """The entries with their inputs renumbered by first appearance (the screen depends
    only on this shape)."""
    numbers: dict = {}
    return tuple(entry.renamed(lambda field: numbers.setdefault(field, len(numbers)))
                 for entry in entries)


@functools.lru_cache(maxsize=256)
def _default_frequencies(entries) -> tuple[int, ...] | None:
    kappa = [0] * len(entries)
    higher = []
    square = 0
    for index, entry in enumerate(entries):
        if entry.degree == 2:
            square += 1
            kappa[index] = square
        else:
            higher.append(index)
    if not higher:
        return tuple(kappa)
    factors = [fastest_tone([entries[index].degree], [1]) for index in higher]
    for ks in search_order(factors):
        for index, k in zip(higher, ks):
            kappa[index] = k
        if resonance(entries, kappa) is None:
            return tuple(kappa)
    return None



def search_order(factors) -> list[tuple[int, ...]]:
    """The default search's first :data:`MAX_DEFAULT_CANDIDATES` frequency numbers of the
    entries whose fastest tone is ``factors[i] k_i``: ordered by the fastest tone max_i
    f_i k_i (at most MAX_DEFAULT_TONE), then the sum, then the numbers; generated in that
    order, level by level, never the whole product of the ranges (10^8 tuples for four
    degree-3 entries)."""
    found: list[tuple[int, ...]] = []
    for tone in range(1, MAX_DEFAULT_TONE + 1):
        tops = [tone // factor for factor in factors]
        if min(tops) < 1:
            continue
        for total in range(len(factors), sum(tops) + 1):
            for ks in _level(factors, tops, tone, total):
                found.append(ks)
                if len(found) == MAX_DEFAULT_CANDIDATES:
                    return found
    return found


def _level(factors, tops, tone, total):
    """The numbers 1 <= k_i <= tops[i] with sum ``total`` and some f_i k_i equal to ``tone``,
    in lexicographic order."""
    rest = [sum(tops[i + 1:]) for i in range(len(tops))]  # the most the later ones add

    def walk(i: int, left: int, hit: bool):
        if i == len(tops):
            if left == 0 and hit:
                yield ()
            return
        later = len(tops) - i - 1  # the least the later ones add: 1 each
        for k in range(max(1, left - rest[i]), min(tops[i], left - later) + 1):
            for tail in walk(i + 1, left - k, hit or factors[i] * k == tone):
                yield (k, *tail)

    return walk(0, total, False)
