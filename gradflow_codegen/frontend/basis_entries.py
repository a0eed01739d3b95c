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


@dataclass(frozen=True)
class BasisSpec:
    """The basis as the model file gives it: S1 field names, the bracket entries (pairs
    ``(a, b)``, ``(i, (a, b))`` and ``(i, (i, (a, b)))`` with i one of a, b), one frequency
    each."""

    fields: tuple[str, ...]
    brackets: tuple[tuple, ...]
    kappa: tuple[int, ...] | None


def bracket_label(bracket) -> str:
    """``[a, b]``, ``[i, [a, b]]`` or ``[i, [i, [a, b]]]`` for a bracket of control names."""
    first, second = bracket
    inner = bracket_label(second) if isinstance(second, tuple) else second
    return f"[{first}, {inner}]"


def negated(bracket):
    """The same bracket with its sign flipped, as an entry: [b, a] for [a, b] (the innermost
    pair swapped)."""
    first, second = bracket
    if isinstance(second, tuple):
        return (first, negated(second))
    return (second, first)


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
            if bracket in brackets or negated(bracket) in brackets:
                raise self.fail(path, f"the bracket {bracket_label(bracket)} is listed twice (up to "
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

    def bracket(self, entry: object, path: FieldPath, controls: tuple[str, ...]):
        """An S2 pair ``[a, b]`` -> (a, b), a degree-3 entry ``[i, [a, b]]`` -> (i, (a, b)) or a
        degree-4 entry ``[i, [i, [a, b]]]`` -> (i, (i, (a, b))), with i one of a, b."""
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
            return (outer, inner)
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
        return (outer, (a, b)) if depth == 3 else (outer, (outer, (a, b)))
