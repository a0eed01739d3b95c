"""The model file's ``basis`` section: S1 field names, the bracket entries (pairs, degree-3
``[f_i, [f_i, f_j]]`` and degree-4 ``[f_i, [f_i, [f_i, f_j]]]``) and their frequencies, read
and checked with field paths."""

from __future__ import annotations

from dataclasses import dataclass

from . import schema
from .expressions import describe
from .reader import Reader
from .yamlsafe import FieldPath

_BASIS_KEYS = schema.keys("basis")


@dataclass(frozen=True, order=True)
class Bracket:
    """A bracket entry of the basis, by its fields from the outside in (control names or
    indices into the controls; the innermost pair last): ``(a, b)`` is [f_a, f_b] (degree 2),
    ``(i, a, b)`` is [f_i, [f_a, f_b]] (degree 3) and ``(i, i, a, b)`` is
    [f_i, [f_i, [f_a, f_b]]] (degree 4), with i one of a, b."""

    fields: tuple

    @property
    def degree(self) -> int:
        return len(self.fields)

    @property
    def pair(self) -> tuple:
        """The innermost pair (a, b)."""
        return self.fields[-2:]

    def inputs(self) -> tuple:
        """(first input, second input, sign) of its dithers: for [f_j1, f_j2] the cosine goes
        to j1 and the sine to j2 (sign 1); for the higher degrees the cos(W t) to the outer
        field i and the second waveform to the other field j, with sign -1 when the innermost
        pair is [f_j, f_i] (the bracket is minus [f_i, ... [f_i, f_j]])."""
        if self.degree == 2:
            return self.fields[0], self.fields[1], 1
        first, (a, b) = self.fields[0], self.pair
        return (first, b, 1) if a == first else (first, a, -1)

    def renamed(self, rename) -> Bracket:
        """The same bracket with each field replaced by ``rename(field)`` (names <-> indices)."""
        return Bracket(tuple(rename(field) for field in self.fields))

    def negated(self) -> Bracket:
        """The same bracket with its sign flipped: the innermost pair swapped."""
        return Bracket(self.fields[:-2] + (self.pair[1], self.pair[0]))

    def nested(self) -> list:
        """As the model file writes it: ``[a, b]``, ``[i, [a, b]]``, ``[i, [i, [a, b]]]``."""
        value = list(self.pair)
        for outer in reversed(self.fields[:-2]):
            value = [outer, value]
        return value

    def label(self, controls: tuple | None = None) -> str:
        """``[a, b]``, ``[i, [a, b]]`` or ``[i, [i, [a, b]]]`` (by name: ``controls`` names
        the indices)."""
        named = self if controls is None else self.renamed(controls.__getitem__)
        text = f"[{named.pair[0]}, {named.pair[1]}]"
        for outer in reversed(named.fields[:-2]):
            text = f"[{outer}, {text}]"
        return text


@dataclass(frozen=True)
class BasisSpec:
    """The basis as the model file gives it: S1 field names, the bracket entries (by control
    name), one frequency each."""

    fields: tuple[str, ...]
    brackets: tuple[Bracket, ...]
    kappa: tuple[int, ...] | None


class BasisReader(Reader):
    """Reads the ``basis`` section (a mixin of the model's builder)."""

    def control_name(self, item: object, path: FieldPath, controls: tuple[str, ...]) -> str:
        if not isinstance(item, str) or item not in controls:
            raise self.fail(path, f"expected one of the controls {list(controls)}, got "
                                  f"{describe(item)}")
        return item

    def basis(self, value: object, controls: tuple[str, ...]) -> BasisSpec:
        data = self.mapping(value, ("basis",), _BASIS_KEYS)
        for key in ("fields", "brackets"):
            if key not in data:
                raise self.fail(("basis",), f"missing key {key!r} (use [] for none)")

        fields = tuple(self.control_name(item, ("basis", "fields", index), controls) for index, item in
                       enumerate(self.sequence(data["fields"], ("basis", "fields"),
                                               what="control names")))
        if len(set(fields)) != len(fields):
            raise self.fail(("basis", "fields"), f"a field is listed twice: {list(fields)}")
        brackets = []
        for index, entry in enumerate(self.sequence(data["brackets"], ("basis", "brackets"),
                                                    what="brackets [f_j1, f_j2], "
                                                         "[f_i, [f_i, f_j]] or "
                                                         "[f_i, [f_i, [f_i, f_j]]]")):
            path = ("basis", "brackets", index)
            bracket = self.bracket(entry, path, controls)
            if bracket in brackets or bracket.negated() in brackets:
                raise self.fail(path, f"the bracket {bracket.label()} is listed twice (up to "
                                      "sign)")
            brackets.append(bracket)
        kappa = None
        if "kappa" in data:
            items = self.sequence(data["kappa"], ("basis", "kappa"), len(brackets),
                                  "naturals (one frequency number per bracket entry)")
            for index, item in enumerate(items):
                if isinstance(item, bool) or not isinstance(item, int) or item < 1:
                    raise self.fail(("basis", "kappa", index),
                                    f"expected a natural number >= 1, got {describe(item)}")
                if item > 10_000:
                    raise self.fail(("basis", "kappa", index),
                                    f"kappa = {item} is unreasonably large (limit 10000)")
            if len(set(items)) != len(items):
                raise self.fail(("basis", "kappa"), f"kappa must be pairwise distinct, got "
                                                    f"{items}")
            kappa = tuple(items)
        return BasisSpec(fields, tuple(brackets), kappa)

    def bracket(self, entry: object, path: FieldPath, controls: tuple[str, ...]) -> Bracket:
        """An S2 pair ``[a, b]`` -> Bracket((a, b)), a degree-3 entry ``[i, [a, b]]`` ->
        Bracket((i, a, b)) or a degree-4 entry ``[i, [i, [a, b]]]`` -> Bracket((i, i, a, b)),
        with i one of a, b."""
        shape = ("a pair [f_j1, f_j2] of control names, [f_i, [f_i, f_j]] (degree 3) or "
                 "[f_i, [f_i, [f_i, f_j]]] (degree 4)")
        if not isinstance(entry, list) or len(entry) != 2:
            raise self.fail(path, f"expected {shape}, got {describe(entry)}")
        outer, inner = entry
        if isinstance(outer, list):
            raise self.fail(path + (0,), f"expected a control name first ({shape}); "
                                         "[[f1, f2], f3] is not a bracket the method uses")
        outer = self.control_name(outer, path + (0,), controls)
        if not isinstance(inner, list):
            inner = self.control_name(inner, path + (1,), controls)
            if outer == inner:
                raise self.fail(path, f"[{outer}, {inner}] is identically zero: a bracket "
                                      "needs two different fields")
            return Bracket((outer, inner))
        depth, pair, pair_path = 3, inner, path + (1,)
        if (len(inner) == 2 and not isinstance(inner[0], list) and isinstance(inner[1], list)):
            middle = self.control_name(inner[0], path + (1, 0), controls)
            if middle != outer:
                raise self.fail(path, f"[{outer}, [{middle}, ...]] changes the outer field: "
                                      "only [f_i, [f_i, [f_i, f_j]]] has a known averaging law "
                                      "at degree 4")
            depth, pair, pair_path = 4, inner[1], path + (1, 1)
        if len(pair) != 2 or any(isinstance(item, list) for item in pair):
            raise self.fail(pair_path, f"expected the inner pair [f_i, f_j] of {shape}; degree "
                                       f"{depth + 1} and more have no averaging law here, got "
                                       f"{describe(pair)}")
        a, b = (self.control_name(item, pair_path + (k,), controls) for k, item in enumerate(pair))
        if a == b:
            raise self.fail(pair_path, f"[{a}, {b}] is identically zero: a bracket needs "
                                       "two different fields")
        if outer not in (a, b):
            raise self.fail(path, f"the bracket of {outer} with [{a}, {b}] brackets three "
                                  "different fields: only [f_i, [f_i, f_j]] and [f_i, [f_i, "
                                  "[f_i, f_j]]] (the outer field one of the inner pair) have a "
                                  "known averaging law; words of three fields would need "
                                  "dithers of three inputs at once")
        return Bracket((outer, a, b) if depth == 3 else (outer, outer, a, b))
