"""The bracket entries' dither frequencies: which choices resonate (the screen of
:mod:`.screen`) and the defaults (docs/method.md, the frequency screen)."""

from __future__ import annotations

import functools
import itertools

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
    degrees = [entries[index].degree for index in higher]
    ranges = [range(1, MAX_DEFAULT_TONE // fastest_tone([d], [1]) + 1) for d in degrees]
    candidates = sorted(itertools.product(*ranges), key=lambda ks: (
        fastest_tone(degrees, ks), sum(ks), ks))
    for ks in candidates[:MAX_DEFAULT_CANDIDATES]:
        for index, k in zip(higher, ks):
            kappa[index] = k
        if resonance(entries, kappa) is None:
            return tuple(kappa)
    return None

