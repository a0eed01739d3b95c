"""The frequency screen: which dither frequencies leave only the intended brackets
(docs/method.md, "The frequency screen").

Over one sampling interval with a frozen, the flow of ``xdot = sum_k f_k(x) u_k(t)`` is the
exponential of the controls' log-signature, a Lie series in the fields. Treat every dither
component (an entry's first or second waveform) as a letter with its own amplitude: a term
whose letters are ``d_1 .. d_L`` has the size eps^s, ``s = sum 1 / degree(d_l)`` (a degree-d
dither has the amplitude eps^(1/d - 1) and the interval lasts eps). The intended terms have
s = 1: an entry's own letters, once per level of its bracket. The method's error is
eps^(3/2) per interval (order 1/2), so every other term with s < 3/2 must vanish: for
degree D those reach level D + 1. The dithers are trigonometric polynomials in
phi = 2 pi (t - t_j) / eps, so every iterated integral is exact: a polynomial in 2 pi with
Gaussian-rational coefficients (:class:`sympy.polys.domains.QQ_I`), and "vanishes" means
every coefficient is zero. A slow part (an S1 field's a, the feedforward) is a letter of
size eps: with a dither of degree >= 3 it is below eps^(3/2), and their area is the mean of
the dither's integral, which must be zero as well.

An entry is a :class:`~gradflow_codegen.frontend.basis_entries.Bracket` of control
indices: its degree and the inputs of its two dithers are all the screen reads.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from fractions import Fraction
from functools import lru_cache

from sympy.polys.domains import QQ_I

from ..runtime.constants import SECOND_WAVEFORMS

#: Terms this small or smaller are the method's own error (order 1/2): not screened.
ERROR_SIZE = Fraction(3, 2)

_ZERO = QQ_I(0, 0)
_ONE = QQ_I(1, 0)


def waveforms(degree: int) -> tuple[tuple, tuple]:
    """An entry's first and second dither waveforms of unit frequency number, as (kind,
    ((harmonic, coefficient), ...)): ``("cos", ((1, 1),))`` is cos(phi)."""
    return ("cos", ((1, 1),)), SECOND_WAVEFORMS[degree]


@dataclass(frozen=True)
class Letter:
    """One dither component: entry ``entry``'s first (part 0) or second (part 1) waveform,
    driving input ``input``, as {n: coefficient of e^(i n phi)}, phi in [0, 2 pi)."""

    entry: int
    part: int
    input: int
    size: Fraction
    tones: tuple[tuple[int, object], ...]

    def describe(self, labels, kappa) -> str:
        """``[f1, f2]'s sin(w)``: the entry's label and its waveform, w = 2 pi t / eps."""
        kind, harmonics = waveforms(self.size.denominator)[self.part]
        text = ""
        for harmonic, coefficient in harmonics:
            tone = harmonic * kappa[self.entry]
            sign = " - " if coefficient < 0 else " + " if text else ""
            size = "" if abs(coefficient) == 1 else f"{abs(coefficient)} "
            text += f"{sign}{size}{kind}({'' if tone == 1 else tone}w)"
        return f"{labels[self.entry]}'s {text}"


def letters(entries, kappa) -> list[Letter]:
    """Both dither components of every entry, with their tones."""
    result = []
    for index, (entry, k) in enumerate(zip(entries, kappa)):
        degree = entry.degree
        first_input, second_input, _ = entry.inputs()
        for part, (kind, harmonics) in enumerate(waveforms(degree)):
            tones: dict = {}
            for harmonic, coefficient in harmonics:
                n = harmonic * k
                if kind == "cos":   # cos = (e^(in) + e^(-in)) / 2
                    plus, minus = QQ_I(coefficient, 0) / 2, QQ_I(coefficient, 0) / 2
                else:               # sin = (e^(in) - e^(-in)) / 2i
                    plus, minus = QQ_I(0, -coefficient) / 2, QQ_I(0, coefficient) / 2
                tones[n] = tones.get(n, _ZERO) + plus
                tones[-n] = tones.get(-n, _ZERO) + minus
            result.append(Letter(index, part, (first_input, second_input)[part],
                                 Fraction(1, degree), tuple(sorted(tones.items()))))
    return result


@lru_cache(maxsize=None)
def _antiderivative(n: int, p: int) -> tuple:
    """int_0^phi s^p e^(i n s) ds as ((n, power, coefficient), ...)."""
    if n == 0:
        return ((0, p + 1, QQ_I(1, 0) / (p + 1)),)
    lam = QQ_I(0, n)
    terms, factor = [], _ONE
    for k in range(p + 1):   # sum_k (-1)^k p!/(p-k)! phi^(p-k) e^(i n phi) / lam^(k+1)
        factor = factor / lam
        falling = 1
        for j in range(k):
            falling *= p - j
        terms.append((n, p - k, factor * ((-1) ** k * falling)))
    terms.append((0, 0, -terms[-1][2]))  # the value at 0 (the power-0 term) subtracted
    return tuple(terms)


def _integrate(function: dict, letter: Letter) -> dict:
    """int_0^phi function(s) letter(s) ds, functions as {(n, power): coefficient}."""
    product: dict = {}
    for (n, p), c in function.items():
        for m, d in letter.tones:
            key = (n + m, p)
            product[key] = product.get(key, _ZERO) + c * d
    result: dict = {}
    for (n, p), c in product.items():
        if c == _ZERO:
            continue
        for frequency, power, coefficient in _antiderivative(n, p):
            key = (frequency, power)
            result[key] = result.get(key, _ZERO) + c * coefficient
    return {key: c for key, c in result.items() if c != _ZERO}


def _value(function: dict) -> dict:
    """A function's value at phi = 2 pi, as a polynomial {power of 2 pi: coefficient}."""
    value: dict = {}
    for (_, p), c in function.items():   # e^(i n 2 pi) = 1
        value[p] = value.get(p, _ZERO) + c
    return {p: c for p, c in value.items() if c != _ZERO}


def _times(x: dict, y: dict) -> dict:
    result: dict = {}
    for p, c in x.items():
        for q, d in y.items():
            result[p + q] = result.get(p + q, _ZERO) + c * d
    return {p: c for p, c in result.items() if c != _ZERO}


class Integrals:
    """The one-interval iterated integrals of words of letters (tuples of indices into the
    alphabet), computed on demand and shared by prefix, as polynomials {power of 2 pi:
    coefficient}. (The common factor (2 pi)^-level of the time change is left out: terms
    are compared within one monomial, whose words have one level.)"""

    def __init__(self, alphabet: list[Letter]):
        self.alphabet = alphabet
        self._functions: dict = {(): {(0, 0): _ONE}}
        self._values: dict = {}

    def function(self, word: tuple) -> dict:
        if word not in self._functions:
            self._functions[word] = _integrate(self.function(word[:-1]), self.alphabet[word[-1]])
        return self._functions[word]

    def value(self, word: tuple) -> dict:
        if word not in self._values:
            self._values[word] = _value(self.function(word))
        return self._values[word]

    def logarithm(self, word: tuple) -> dict:
        """The coefficient of ``word`` in the log of the signature: the sum over splittings
        into k nonempty factors w_1 ... w_k of (-1)^(k+1) / k prod S(w_i)."""
        total: dict = {}
        for cuts in itertools.product((False, True), repeat=len(word) - 1):
            pieces, start = [], 0
            for position, cut in enumerate(cuts, start=1):
                if cut:
                    pieces.append(word[start:position])
                    start = position
            pieces.append(word[start:])
            product = {0: _ONE}
            for piece in pieces:
                product = _times(product, self.value(piece))
                if not product:
                    break
            weight = QQ_I((-1) ** (len(pieces) + 1), 0) / len(pieces)
            for p, c in product.items():
                total[p] = total.get(p, _ZERO) + c * weight
        return {p: c for p, c in total.items() if c != _ZERO}


@dataclass(frozen=True)
class Resonance:
    """A term the screen found that does not vanish: the letters (dither components) of its
    monomial, the input word it drives, and its size exponent (eps^size per interval)."""

    letters: tuple[Letter, ...]
    word: tuple[int, ...]
    size: Fraction
    mean: bool = False     # True: a dither's integral with a nonzero mean

    def describe(self, labels, kappa, controls) -> str:
        """One line: the term, the dithers it comes from and its size."""
        parts = [letter.describe(labels, kappa) for letter in self.letters]
        parts = ", ".join(parts[:-1]) + " and " + parts[-1] if len(parts) > 1 else parts[0]
        size = f"eps^{self.size}" if self.size.denominator == 1 else f"eps^({self.size})"
        if self.mean:
            return (f"the integral of {parts} (w = 2 pi t / eps) has a nonzero mean over the "
                    f"interval: with the slow part a term of size {size} per interval, larger "
                    "than the method's own error eps^(3/2)")
        word = " ".join(controls[k] for k in self.word)
        return (f"the word ({word}) of {parts} (w = 2 pi t / eps) does not average out: a "
                f"term of size {size} per interval, larger than the method's own error "
                "eps^(3/2)")


@lru_cache(maxsize=1024)
def _screen(entries: tuple, kappa: tuple) -> Resonance | None:
    return screen(entries, kappa, cached=False)


def screen(entries, kappa, cached: bool = True) -> Resonance | None:
    """The largest term of one interval above the method's own eps^(3/2) (exponent below
    3/2) that is not an intended bracket's and does not vanish, or None when the family is
    resonance-free. (An intended monomial, an entry's own letters, spans a one-dimensional
    space of Lie elements at its level: all of it is that entry's bracket.)"""
    if cached:
        return _screen(tuple(entries), tuple(kappa))
    alphabet = letters(entries, kappa)
    if not alphabet:
        return None
    for letter in alphabet:
        if 1 + letter.size < ERROR_SIZE and _integral_mean(letter):
            return Resonance((letter,), (), 1 + letter.size, mean=True)
    integrals = Integrals(alphabet)
    intended = {_intended(alphabet, entry) for entry in range(len(entries))}
    for monomial in _monomials(alphabet):
        if monomial in intended or len({alphabet[i].input for i in monomial}) == 1 < len(monomial):
            continue  # one input's path is one-dimensional: nothing beyond level 1
        totals: dict = {}
        for word in sorted(set(itertools.permutations(monomial))):
            inputs = tuple(alphabet[i].input for i in word)
            total = totals.setdefault(inputs, {})
            for p, c in integrals.logarithm(word).items():
                total[p] = total.get(p, _ZERO) + c
        for inputs, total in totals.items():
            if any(c != _ZERO for c in total.values()):
                return Resonance(tuple(alphabet[i] for i in monomial), inputs,
                                 _size(alphabet, monomial))
    return None


def summary(entries, kappa, controls, labels) -> str:
    """One line for ``check`` and ``report``: the screen's verdict and what it covered."""
    alphabet = letters(entries, kappa)
    if not alphabet:
        return "frequency screen: no dithers (fully actuated)"
    clash = screen(entries, kappa)
    monomials = _monomials(alphabet)
    covered = (f"{len(monomials)} products of the {len(alphabet)} dither components up to "
               f"level {max(len(monomial) for monomial in monomials)}, integrated exactly")
    if clash is not None:
        return f"frequency screen: FAILS ({covered}): {clash.describe(labels, kappa, controls)}"
    return (f"frequency screen: kappa = {list(kappa)} passes: every term of one interval "
            f"larger than eps^(3/2), the method's own error, is an intended bracket's "
            f"({covered})")


def _integral_mean(letter: Letter) -> bool:
    """Whether the integral of a letter has a nonzero mean over the interval."""
    constant = Letter(-1, 0, -1, Fraction(0), ((0, _ONE),))
    return bool(_value(_integrate(_integrate({(0, 0): _ONE}, letter), constant)))


def _monomials(alphabet: list[Letter]) -> list[tuple[int, ...]]:
    """Every multiset of letters of size below eps^(3/2), smallest size first."""
    return _monomials_of(tuple(letter.size for letter in alphabet))


@lru_cache(maxsize=64)
def _monomials_of(sizes: tuple[Fraction, ...]) -> list[tuple[int, ...]]:
    """(The multisets depend only on the letters' sizes: shared by every kappa.)"""
    longest = int((ERROR_SIZE - Fraction(1, 10**9)) / min(sizes))
    found = [monomial for length in range(1, longest + 1)
             for monomial in itertools.combinations_with_replacement(range(len(sizes)), length)
             if sum((sizes[i] for i in monomial), Fraction(0)) < ERROR_SIZE]
    return sorted(found, key=lambda monomial: (sum((sizes[i] for i in monomial), Fraction(0)),
                                               monomial))


def _intended(alphabet: list[Letter], entry: int) -> tuple[int, ...]:
    """The monomial of an entry's own bracket: its first letter degree - 1 times and its
    second once."""
    first, second = (index for index, letter in enumerate(alphabet) if letter.entry == entry)
    degree = alphabet[first].size.denominator
    return tuple(sorted((first,) * (degree - 1) + (second,)))


def _size(alphabet, monomial) -> Fraction:
    return sum((alphabet[i].size for i in monomial), Fraction(0))
